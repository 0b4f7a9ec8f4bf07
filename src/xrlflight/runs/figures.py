"""Figures of a training run, drawn from its metrics file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xrlflight.common.plotting import TOTAL_COLOUR, pyplot, save_figure


def read_metrics(path: str | Path) -> dict[str, np.ndarray]:
    import csv

    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [r for r in reader if r]
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return {h: data[:, i] for i, h in enumerate(header)}


def learning_curve(metrics_csv: str | Path, path: str | Path, title: str = "") -> Path:
    """Per-episode total reward and its moving average (thesis Fig. 2): the whole run, and
    the same zoomed on the reward range of the second half (early episodes dwarf it)."""
    plt = pyplot()
    m = read_metrics(metrics_csv)
    ep, total, ma = m["episode"], m["return_total"], m["return_total_ma"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    for ax in axes:
        ax.plot(ep, total, color="#56B4E9", lw=0.5, alpha=0.7, label="episode reward")
        ax.plot(ep, ma, color=TOTAL_COLOUR, lw=1.5, label="moving average")
        ax.set_xlabel("episode")
        ax.set_ylabel("total reward per episode [-]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
    late = total[len(total) // 2 :]
    if late.size > 1:
        lo, hi = np.percentile(late, [1, 100])
        pad = 0.1 * max(hi - lo, 1e-6)
        axes[1].set_ylim(lo - pad, hi + pad)
        axes[1].set_title("zoomed on the second half's range", fontsize=10)
    axes[0].set_title(title or "Learning curve")
    fig.tight_layout()
    return save_figure(fig, path)
