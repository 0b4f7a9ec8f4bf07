"""A study's runs, averaged: per-episode mean and sigma over the finished runs of each group.

Everything here reads the run folders on disk (never numbers typed in) and writes atomically,
so it can be redone at any time (`xrlflight study --out DIR --summary-only`).

aggregate/<group>.csv, one row per episode:
    episode, runs, then for every metric M: M_mean, M_std, M_lo (mean - std), M_hi (mean + std)
with M every per-episode column of the runs' metrics.csv that is a return or a loss, plus
derived ones: <return or loss>_ma, the trailing moving average of the run's own window
(return_total_ma is the logged one), and loss_sum (the sum of a run's per-network losses,
DQN's single loss_total, so that methods compare) with loss_sum_ma. sigma is the sample
standard deviation over runs (the thesis's "sigma band": mean - sigma to mean + sigma); 0
where a group has one finished run.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from xrlflight.common import config_io
from xrlflight.common.files import write_text_atomic
from xrlflight.runs.figures import read_metrics
from xrlflight.studies.plan import Plan
from xrlflight.studies.state import run_state

AGGREGATE_DIR = "aggregate"


def finished_runs(plan: Plan, study_dir: Path) -> dict[str, list[Path]]:
    """The finished run folders of each group, in seed order."""
    out: dict[str, list[Path]] = {}
    for spec in plan.pairs():
        run_dir = study_dir / spec.run_dir
        ok = False
        if spec.config is not None:
            try:
                ok = run_state(run_dir, spec.config) == "done"
            except Exception:
                ok = False
        out.setdefault(spec.group, [])
        if ok:
            out[spec.group].append(run_dir)
    return out


def trailing_mean(x: np.ndarray, window: int) -> np.ndarray:
    """y[i] = mean(x[max(0, i - window + 1) : i + 1]) (the training log's moving average)."""
    c = np.concatenate([[0.0], np.cumsum(x, dtype=float)])
    i = np.arange(1, len(x) + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def run_series(run_dir: Path) -> dict[str, np.ndarray]:
    """A run's per-episode returns and losses, with the derived columns (module doc)."""
    m = read_metrics(run_dir / "metrics.csv")
    cfg = config_io.read_file(run_dir / "config.toml")
    window = int(cfg.get("moving_average_episodes", 100))
    out = {"episode": m["episode"]}
    for k, v in m.items():
        if k.startswith("return_") or k.startswith("loss_"):
            out[k] = v
    losses = [k for k in m if k.startswith("loss_")]
    n = len(m["episode"])
    out["loss_sum"] = np.sum([m[k] for k in losses], axis=0) if losses else np.zeros(n)
    for k in list(out):
        if k != "episode" and not k.endswith("_ma"):
            out.setdefault(f"{k}_ma", trailing_mean(out[k], window))
    return out


def aggregate(run_dirs: Sequence[Path]) -> dict[str, np.ndarray]:
    """Mean and sigma over runs per episode (up to the shortest run)."""
    series = [run_series(d) for d in run_dirs]
    if not series:
        return {}
    n_ep = min(len(s["episode"]) for s in series)
    keys = [k for k in series[0] if k != "episode" and all(k in s for s in series)]
    out = {"episode": series[0]["episode"][:n_ep], "runs": np.full(n_ep, len(series), float)}
    for k in keys:
        x = np.stack([s[k][:n_ep] for s in series])
        mean = x.mean(axis=0)
        std = x.std(axis=0, ddof=1) if len(series) > 1 else np.zeros(n_ep)
        out[f"{k}_mean"], out[f"{k}_std"] = mean, std
        out[f"{k}_lo"], out[f"{k}_hi"] = mean - std, mean + std
    return out


def write_aggregate(agg: dict[str, np.ndarray], path: Path) -> Path:
    cols = list(agg)
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    for i in range(len(agg["episode"])):
        row = []
        for c in cols:
            v = float(agg[c][i])
            row.append(str(int(v)) if c in ("episode", "runs") else f"{v:.7g}")
        buf.write(",".join(row) + "\n")
    return write_text_atomic(path, buf.getvalue())
