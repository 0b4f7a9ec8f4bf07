"""A study's figures: learning and loss curves averaged over runs, with sigma bands (thesis
Fig. 18 for a study of methods, Figs. 5.1-5.12 for a sweep), drawn from the aggregates."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xrlflight.common.plotting import TOTAL_COLOUR, pyplot, save_figure
from xrlflight.envs.spec import EnvSpec
from xrlflight.runs.run_folder import slug
from xrlflight.studies.plan import Plan, safe_name, train_config

FIGURES_DIR = "figures"
METHOD_LABELS = {"drdqn": "drDQN", "dqn": "DQN", "drdsarsa": "drDSARSA", "dsarsa": "DSARSA"}
GROUP_COLOURS = ("#D55E00", "#0072B2", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")


def _pretty(col: str) -> str:
    name = col.removeprefix("return_").removeprefix("loss_").removesuffix("_ma")
    return name.replace("_", " ")


def _band_panels(
    plt, series: list[tuple[str, dict]], col: str, ylabel: str, title: str, zoom_fraction: float
):
    """Two panels: the whole run and the last part, y zoomed to the bands there."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for idx, ax in enumerate(axes):
        lo_y, hi_y = np.inf, -np.inf
        for i, (label, agg) in enumerate(series):
            if f"{col}_mean" not in agg:
                continue
            ep = agg["episode"]
            colour = GROUP_COLOURS[i % len(GROUP_COLOURS)]
            sel = slice(None)
            if idx == 1:
                start = ep[0] + (1 - zoom_fraction) * (ep[-1] - ep[0])
                sel = ep >= start
            n = int(agg["runs"][0])
            ax.plot(
                ep[sel],
                agg[f"{col}_mean"][sel],
                color=colour,
                lw=1.4,
                label=f"{label}: $\\mu$ ({n} run{'s' if n != 1 else ''})",
            )
            ax.fill_between(
                ep[sel],
                agg[f"{col}_lo"][sel],
                agg[f"{col}_hi"][sel],
                color=colour,
                alpha=0.2,
                lw=0,
                label=f"{label}: $\\sigma$ band",
            )
            lo_y = min(lo_y, float(np.min(agg[f"{col}_lo"][sel])))
            hi_y = max(hi_y, float(np.max(agg[f"{col}_hi"][sel])))
        if idx == 1 and np.isfinite(lo_y) and hi_y > lo_y:
            pad = 0.05 * (hi_y - lo_y)
            ax.set_ylim(lo_y - pad, hi_y + pad)
        ax.set_xlabel("episode")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.set_title(
            "total plot" if idx == 0 else f"zoomed in: last {zoom_fraction:.0%} of the episodes"
        )
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return fig


def figure_comparison(
    series: list[tuple[str, dict]],
    col: str,
    path: Path,
    *,
    ylabel: str,
    title: str,
    zoom_fraction: float = 1 / 3,
) -> Path:
    plt = pyplot()
    return save_figure(_band_panels(plt, series, col, ylabel, title, zoom_fraction), path)


def figure_types(
    series: list[tuple[str, dict]], prefix: str, path: Path, *, ylabel: str, title: str
) -> Path | None:
    """One panel per reward type (or loss type): the groups' mean curves with sigma bands."""
    cols = []
    for _, agg in series:
        for k in agg:
            if (
                k.startswith(prefix)
                and k.endswith("_ma_mean")
                and "total" not in k
                and "sum" not in k
            ):
                c = k.removesuffix("_mean")
                if c not in cols:
                    cols.append(c)
    if not cols:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(1, len(cols), figsize=(4.6 * len(cols), 4), squeeze=False)
    for ax, c in zip(axes[0], cols, strict=True):
        for i, (label, agg) in enumerate(series):
            if f"{c}_mean" not in agg:
                continue
            colour = GROUP_COLOURS[i % len(GROUP_COLOURS)]
            ax.plot(agg["episode"], agg[f"{c}_mean"], color=colour, lw=1.2, label=label)
            ax.fill_between(
                agg["episode"], agg[f"{c}_lo"], agg[f"{c}_hi"], color=colour, alpha=0.2, lw=0
            )
        ax.set_title(_pretty(c))
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)


def figure_loss_types(
    label: str, agg: dict, path: Path, spec: EnvSpec, zoom_fraction: float = 1 / 3
):
    """A decomposed group's loss per network, in its reward type's colour from the spec."""
    colour_of = {f"loss_{slug(r.name)}_ma": r.colour for r in spec.reward_types}
    cols = [
        k.removesuffix("_mean")
        for k in agg
        if k.startswith("loss_") and k.endswith("_ma_mean") and "sum" not in k
    ]
    if len(cols) < 2:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for idx, ax in enumerate(axes):
        ep = agg["episode"]
        sel = slice(None) if idx == 0 else ep >= ep[0] + (1 - zoom_fraction) * (ep[-1] - ep[0])
        for c in cols:
            colour = colour_of.get(c, TOTAL_COLOUR)
            ax.plot(ep[sel], agg[f"{c}_mean"][sel], color=colour, lw=1.2, label=_pretty(c))
            ax.fill_between(
                ep[sel], agg[f"{c}_lo"][sel], agg[f"{c}_hi"][sel], color=colour, alpha=0.2, lw=0
            )
        ax.set_xlabel("episode")
        ax.set_ylabel("loss (moving average) [-]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(f"{label}: loss per network, averaged over {int(agg['runs'][0])} runs")
    return save_figure(fig, path)


def draw_figures(plan: Plan, study_dir: Path, aggs: dict[str, dict]) -> list[Path]:
    fig_dir = study_dir / FIGURES_DIR
    out: list[Path] = []
    present = [
        (METHOD_LABELS.get(g.label, g.label), aggs[g.label])
        for g in plan.groups
        if aggs.get(g.label)
    ]
    if not present:
        return out
    if plan.kind == "study":
        names = " and ".join(label for label, _ in present)
        out.append(
            figure_comparison(
                present,
                "return_total_ma",
                fig_dir / "learning_curves.png",
                ylabel="total reward per episode, moving average [-]",
                title=f"{names} learning curves averaged over runs (thesis Fig. 18)",
            )
        )
        out.append(
            figure_comparison(
                present,
                "loss_sum_ma",
                fig_dir / "loss_curves.png",
                ylabel="loss (sum over networks), moving average [-]",
                title=f"{names} loss curves averaged over runs",
            )
        )
        p = figure_types(
            present,
            "return_",
            fig_dir / "reward_types.png",
            ylabel="reward per episode, moving average [-]",
            title="reward per type, averaged over runs",
        )
        if p:
            out.append(p)
        for g in plan.groups:
            if aggs.get(g.label):
                label = METHOD_LABELS.get(g.label, g.label)
                path = fig_dir / f"loss_types_{_file(g.label)}.png"
                spec = train_config(g.config or plan.base).spec
                p = figure_loss_types(label, aggs[g.label], path, spec)
                if p:
                    out.append(p)
    else:
        for name, _values in plan.params:
            series = [
                (g.value, aggs[g.label])
                for g in plan.groups
                if g.param == name and aggs.get(g.label)
            ]
            if not series:
                continue
            leaf = _file(name)
            out.append(
                figure_comparison(
                    series,
                    "return_total_ma",
                    fig_dir / f"sweep_{leaf}_learning.png",
                    ylabel="total reward per episode, moving average [-]",
                    title=f"learning curves averaged over runs, {name} (thesis Figs. 5.1-5.12)",
                )
            )
            out.append(
                figure_comparison(
                    series,
                    "loss_sum_ma",
                    fig_dir / f"sweep_{leaf}_loss.png",
                    ylabel="loss (sum over networks), moving average [-]",
                    title=f"loss curves averaged over runs, {name}",
                )
            )
    return out


def _file(label: str) -> str:
    return safe_name(label).replace("=", "_")
