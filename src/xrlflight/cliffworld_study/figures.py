"""The study's figures: our versions of thesis figures 3.4-3.30 (training score, loss,
evaluation score, the policy grid, and Q-value bars, RDX and MSX at the four states).
docs/cliffworld-study.md maps them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xrlflight.cliffworld_study.analysis import consensus_policy, greedy_policy, moving_average
from xrlflight.cliffworld_study.protocol import (
    ACTIONS,
    DOWN,
    LEFT,
    METHOD_COLOURS,
    METHOD_LABELS,
    RIGHT,
    STATES,
    TYPES,
    UP,
    state_key,
)
from xrlflight.cliffworld_study.training import MethodResult
from xrlflight.common.plotting import pyplot
from xrlflight.envs import cliffworld as cw

# One colour per reward type, from the environment's spec.
REWARD_COLOURS = cw.make_spec().reward_colours

ALARM_COLOUR = "#D55E00"
LOSS_SMOOTHING = 25  # episodes averaged in the per-network loss curves

GREY_LABELS = {
    (0, 4): "coin\n+4",
    (1, 4): "monster\n-20",
    (2, 1): "cliff\n-10",
    (2, 2): "cliff -10\ngold +10",
    (2, 3): "cliff\n-10",
    (2, 4): "treasure\n+15",
}


def write_figures(results: dict[str, MethodResult], summary: dict, out: Path) -> list[Path]:
    """Our versions of figures 3.4-3.30 into out (docs/cliffworld-study.md maps them)."""
    out = Path(out)
    paths = []
    window = summary["protocol"]["moving_average"]
    numbers = {"drdqn": ("3_4", "3_6"), "drdsarsa": ("3_5", "3_7")}
    for m, res in results.items():
        score_no, loss_no = numbers[m]
        paths.append(
            plot_training_score(res, window, out / f"fig{score_no}_{m}_training_score.png")
        )
        paths.append(plot_loss(res, out / f"fig{loss_no}_{m}_loss.png"))
    paths.append(plot_evaluation(results, summary, out / "fig3_8_evaluation_score.png"))
    for m, res in results.items():
        policy = consensus_policy([greedy_policy(q) for q in res.q_final])
        agree = np.mean([greedy_policy(q) == policy for q in res.q_final], axis=0)
        title = f"{METHOD_LABELS[m]}: greedy policy after {res.eval_episode[-1]} episodes"
        paths.append(plot_policy(policy, out / f"fig3_9_policy_{m}.png", title, agree))
    m = "drdqn" if "drdqn" in results else next(iter(results))
    expl = summary["methods"][m]["explanations"]
    label = METHOD_LABELS[m]
    for s in STATES:
        key = state_key(s)
        paths.append(
            plot_state(
                expl["trained"][key],
                s,
                out / f"explain_{m}_{_slug(s)}.png",
                f"{label} after {results[m].eval_episode[-1]} episodes (run 0, seed "
                f"{expl['seed']})",
            )
        )
        under = expl["undertrained"]
        paths.append(
            plot_state(
                under["states"][key],
                s,
                out / f"explain_{m}_undertrained_{_slug(s)}.png",
                f"under-trained {label}: episode {under['episode']} (run 0, seed {expl['seed']})",
            )
        )
    return paths


def plot_training_score(res: MethodResult, window: int, path: Path) -> Path:
    """Figures 3.4 / 3.5: run-averaged total reward per episode and its moving average."""
    from xrlflight.common.plotting import TOTAL_COLOUR, save_figure

    plt = pyplot()
    totals = res.train_return.sum(-1)  # [R, E]
    ep = np.arange(1, totals.shape[1] + 1)
    ma_runs = moving_average(totals, window)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(
        ep,
        totals.mean(0),
        color="#56B4E9",
        lw=0.5,
        alpha=0.8,
        label=f"training score (mean of {len(totals)} runs)",
    )
    ax.fill_between(
        ep,
        ma_runs.min(0),
        ma_runs.max(0),
        color="#999999",
        alpha=0.3,
        lw=0,
        label="moving average, range over runs",
    )
    ax.plot(
        ep,
        ma_runs.mean(0),
        color=TOTAL_COLOUR,
        lw=1.6,
        label=f"moving average over {window} episodes",
    )
    ax.set_xlabel("training episode")
    ax.set_ylabel("total reward per episode [-]")
    ax.set_title(f"{METHOD_LABELS[res.method]}: training score")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return save_figure(fig, path)


def plot_loss(res: MethodResult, path: Path) -> Path:
    """Figures 3.6 / 3.7: run-averaged loss per episode, per Q-network and summed (log)."""
    from xrlflight.common.plotting import TOTAL_COLOUR, save_figure

    plt = pyplot()
    loss = res.loss.mean(0)  # [E, C]
    ep = np.arange(1, loss.shape[0] + 1)
    fig, ax = plt.subplots(figsize=(8, 4))
    total = loss.sum(-1)
    ax.plot(
        ep,
        np.where(total > 0, total, np.nan),
        color="#999999",
        lw=0.5,
        label="sum of the 6 networks, per episode",
    )
    ax.plot(
        ep,
        _positive(moving_average(total, LOSS_SMOOTHING)),
        color=TOTAL_COLOUR,
        lw=1.3,
        label=f"sum, mean over {LOSS_SMOOTHING} episodes",
    )
    for c, name in enumerate(TYPES):
        y = _positive(moving_average(loss[:, c], LOSS_SMOOTHING))
        ax.plot(
            ep,
            y,
            color=REWARD_COLOURS[c],
            lw=0.9,
            label=f"{name} network (mean over {LOSS_SMOOTHING})",
        )
    ax.set_yscale("log")
    ax.set_xlabel("training episode")
    ax.set_ylabel("SmoothL1 loss (mean per update) [-]")
    ax.set_title(f"{METHOD_LABELS[res.method]}: loss (mean of {len(res.loss)} runs)")
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7)
    return save_figure(fig, path)


def plot_evaluation(results: dict[str, MethodResult], summary: dict, path: Path) -> Path:
    """Figure 3.8: run-averaged evaluation score, (a) complete and (b) zoomed near the optimum."""
    from xrlflight.common.plotting import save_figure

    plt = pyplot()
    opt = summary["evaluation"]["optimum"]
    n_eval = summary["protocol"]["eval_episodes"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for ax, zoom in zip(axes, (False, True), strict=True):
        for m, res in results.items():
            colour = METHOD_COLOURS[m]
            mean = res.eval_score.mean(0)
            ax.fill_between(
                res.eval_episode,
                res.eval_score.min(0),
                res.eval_score.max(0),
                color=colour,
                alpha=0.12,
                lw=0,
            )
            ax.plot(
                res.eval_episode,
                mean,
                color=colour,
                lw=1.3,
                marker="o",
                ms=2.5,
                label=f"{METHOD_LABELS[m]} (mean of {len(res.eval_score)} runs; band: range)",
            )
            conv = summary["methods"][m]["convergence_episode"]
            if conv is not None:
                ax.axvline(
                    conv,
                    color=colour,
                    ls=":",
                    lw=1.2,
                    label=f"{METHOD_LABELS[m]} converged: episode {conv}",
                )
        ax.axhline(opt, color="#009E73", ls="--", lw=1.1, label=f"optimum {opt:+.2f}")
        if zoom:
            tol = summary["protocol"]["convergence_tol"]
            ax.axhspan(
                opt - tol,
                opt + tol,
                color="#009E73",
                alpha=0.15,
                lw=0,
                label=f"optimum $\\pm$ {tol:g}",
            )
            ax.set_ylim(opt - 2.0, opt + 0.5)
            ax.set_title("(b) zoomed near the optimum")
        else:
            ax.set_title("(a) complete")
        ax.set_xlabel("training episode")
        ax.set_ylabel(f"mean total reward of {n_eval} greedy episodes [-]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7)
    fig.suptitle(
        "Evaluation score (epsilon = 0, fixed start cells), every "
        f"{summary['protocol']['eval_every']} training episodes"
    )
    fig.tight_layout()
    return save_figure(fig, path)


_ARROWS = {UP: (0.0, 0.32), DOWN: (0.0, -0.32), LEFT: (-0.32, 0.0), RIGHT: (0.32, 0.0)}


def plot_policy(policy: np.ndarray, path: Path, title: str, agreement=None) -> Path:
    """Figure 3.9: the greedy policy as arrows on the grid; grey cells labelled.

    agreement: optional [4, 5] share of runs that chose the drawn action (shown when < 1).
    """
    from xrlflight.common.plotting import save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5.6))
    for r in range(cw.NUM_ROWS):
        for c in range(cw.NUM_COLS):
            y = cw.NUM_ROWS - 1 - r
            grey = (r, c) in GREY_LABELS
            ax.add_patch(
                plt.Rectangle((c, y), 1, 1, fc="#BBBBBB" if grey else "white", ec="#333333", lw=1.0)
            )
            if grey:
                ax.text(c + 0.5, y + 0.5, GREY_LABELS[(r, c)], ha="center", va="center", fontsize=9)
                continue
            a = int(policy[r, c])
            dx, dy = _ARROWS[a]
            ax.annotate(
                "",
                xy=(c + 0.5 + dx, y + 0.5 + dy),
                xytext=(c + 0.5 - dx, y + 0.5 - dy),
                arrowprops=dict(arrowstyle="-|>", lw=2.0, color="#0072B2"),
            )
            ax.text(c + 0.05, y + 0.07, ACTIONS[a], fontsize=7, color="#333333")
            if agreement is not None and agreement[r, c] < 1:
                ax.text(
                    c + 0.95,
                    y + 0.9,
                    f"{100 * agreement[r, c]:.0f}% of runs",
                    fontsize=6.5,
                    ha="right",
                    va="top",
                    color=ALARM_COLOUR,
                )
    ax.set_xlim(0, cw.NUM_COLS)
    ax.set_ylim(0, cw.NUM_ROWS)
    ax.set_xticks(np.arange(cw.NUM_COLS) + 0.5)
    ax.set_xticklabels([f"col {c}" for c in range(cw.NUM_COLS)])
    ax.set_yticks(np.arange(cw.NUM_ROWS) + 0.5)
    ax.set_yticklabels([f"row {r}" for r in reversed(range(cw.NUM_ROWS))])
    ax.set_aspect("equal")
    ax.tick_params(length=0)
    ax.set_title(title, fontsize=10)
    return save_figure(fig, path)


def _bar_labels(ax, x, values):
    for xi, v in zip(x, values, strict=True):
        ax.annotate(
            f"{v:+.2f}",
            (xi, v),
            xytext=(0, 2 if v >= 0 else -2),
            textcoords="offset points",
            ha="center",
            va="bottom" if v >= 0 else "top",
            fontsize=6.5,
        )


def plot_state(expl: dict, state, path: Path, title: str) -> Path:
    """Q-value bars, then per comparison: RDX (with the alarm), MSX without and with the
    boundary rule (figures 3.13-3.30 for one state of one agent)."""
    from xrlflight.common.plotting import TOTAL_COLOUR, save_figure

    plt = pyplot()
    comps = expl["comparisons"]
    fig = plt.figure(figsize=(10.5, 2.7 * (1 + len(comps))))
    grid = fig.add_gridspec(1 + len(comps), 3)
    ax = fig.add_subplot(grid[0, :])
    q = np.asarray(expl["q"])
    tot = np.asarray(expl["totals"])
    width = 0.8 / len(TYPES)
    x = np.arange(len(ACTIONS))
    for c, name in enumerate(TYPES):
        offset = x - 0.4 + width * (c + 0.5)
        ax.bar(offset, q[:, c], width, color=REWARD_COLOURS[c], label=name, lw=0)
    ax.hlines(tot, x - 0.42, x + 0.42, color=TOTAL_COLOUR, lw=2.0, label="total")
    top = max(1.0, float(np.abs(q).max()))
    for xi, t in zip(x, tot, strict=True):
        ax.text(xi, 1.12 * top, f"total {t:+.3f}", ha="center", va="bottom", fontsize=7)
    ax.set_ylim(-1.15 * top, 1.3 * top)
    ax.axhline(0, color="#333333", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{a} (greedy)" if a == expl["greedy"] else a for a in ACTIONS])
    ax.set_xlabel("action", fontsize=8)
    ax.set_ylabel(r"$Q_c(s, a)$ [-]", fontsize=8)
    ax.set_title(f"State {state}, Q-value bars: {title}", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    xt = np.arange(len(TYPES))
    for row, cmp in enumerate(comps, start=1):
        delta = np.asarray(cmp["rdx"])
        lim = max(1.0, float(np.abs(delta).max())) * 1.3
        pair = f"{cmp['a1']} vs {cmp['a2']}"
        ax = fig.add_subplot(grid[row, 0])
        ax.bar(xt, delta, 0.6, color=REWARD_COLOURS, edgecolor="black", lw=0.5)
        _bar_labels(ax, xt, delta)
        a, b = cmp["totals"]
        if cmp["alarm"]:
            head, colour = f"EQUAL-REWARD ALARM (totals {a:+.3f}, {b:+.3f})", ALARM_COLOUR
        else:
            head, colour = f"no alarm (totals {a:+.3f}, {b:+.3f})", "black"
        ax.set_title(f"RDX {pair}, sum {a - b:+.3f}\n{head}", fontsize=8, color=colour)
        ax.set_ylabel(r"$\Delta_c$ for " + cmp["a1"] + " [-]", fontsize=8)
        _type_axis(ax, xt, lim)
        minus = [TYPES.index(n) for n in cmp["msx_minus"]]
        for col, key, label in (
            (1, "msx_plus", "MSX (paper)"),
            (2, "msx_plus_boundary_rule", "MSX (boundary rule)"),
        ):
            ax = fig.add_subplot(grid[row, col])
            plus = [TYPES.index(n) for n in cmp[key]]
            members = np.isin(xt, plus + minus)
            bars = ax.bar(
                xt[members],
                delta[members],
                0.6,
                edgecolor="black",
                lw=0.5,
                color=[REWARD_COLOURS[i] for i in xt[members]],
            )
            _bar_labels(ax, xt[members], delta[members])
            added = cmp["boundary_added"] if col == 2 else None
            if added:
                bars[list(xt[members]).index(TYPES.index(added))].set_hatch("//")
            sets = f"+{{{', '.join(cmp[key])}}}  -{{{', '.join(cmp['msx_minus'])}}}"
            if not plus:
                sets = f"{cmp['a1']} not preferred: no MSX"
            note = f"d {cmp['disadvantage']:.3f}, v {cmp['just_insufficient']:.3f}"
            if col == 2:
                note += f"; added {added} (hatched)" if added else "; nothing added"
            ax.set_title(f"{label} {pair}\n{sets}\n{note}", fontsize=7.5)
            _type_axis(ax, xt, lim)
    fig.tight_layout()
    return save_figure(fig, path)


def _type_axis(ax, xt, lim):
    ax.axhline(0, color="#333333", lw=0.8)
    ax.set_xticks(xt)
    ax.set_xticklabels(TYPES, fontsize=7.5)
    ax.set_xlabel("reward type", fontsize=8)
    ax.set_ylim(-lim, lim)
    ax.grid(axis="y", alpha=0.3)


# ---- helpers -----------------------------------------------------------------------------


def _positive(y: np.ndarray) -> np.ndarray:
    """NaN where y <= 0 (for log axes)."""
    return np.where(y > 0, y, np.nan)


def _slug(s) -> str:
    return f"{s[0]}_{s[1]}"
