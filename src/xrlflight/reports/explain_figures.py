"""Figures of `xrlflight explain`, in the style of the thesis's article (figures 3-17).

All figures are drawn from an explain report (:mod:`xrlflight.reports.explain_report`) and,
for the time history, the recorded flight; never from typed-in numbers. Each reward type keeps
its colour from :data:`~xrlflight.common.plotting.REWARD_COLOURS` (Okabe-Ito, colour-blind
safe) in every figure; a non-decomposed agent's single "total" component is black. In the time
history the conventions of the thesis's figures 3 and 12 are kept with colour-blind-safe hues:
reference dashed green, limits dashed vermillion, explained instants dotted purple.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from xrlflight.common.plotting import REWARD_COLOURS, TOTAL_COLOUR, pyplot, save_figure
from xrlflight.explain.sentences import format_signed
from xrlflight.flights.flight import Flight

SIGNAL_COLOUR = "#000000"
REFERENCE_COLOUR = "#009E73"  # bluish green, dashed (thesis: green dashed references)
LIMIT_COLOUR = "#D55E00"  # vermillion, dashed (thesis: red dashed limits)
INSTANT_COLOUR = "#CC79A7"  # reddish purple, dotted (thesis: purple dotted instants)
SEGMENT_SHADE = "#999999"



# ---- names ---------------------------------------------------------------------------------


def time_slug(t_s: float) -> str:
    """20.6 -> 't20_60s', 2.5 -> 't2_50s' (the decision's time, two decimals)."""
    return "t" + f"{float(t_s):.2f}".replace("-", "m").replace(".", "_") + "s"


def action_slug(name: str) -> str:
    """'-0.1 deg' -> 'm0.1', '0 deg' -> '0', '+0.1 deg' -> 'p0.1'; other names made file-safe."""
    text = re.sub(r"\s*deg$", "", str(name).strip())
    text = text.replace("-", "m").replace("+", "p")
    text = re.sub(r"[^A-Za-z0-9.]+", "_", text).strip("_")
    return text or "action"


def type_colours(report: dict) -> list[str]:
    """One colour per Q component: the reward type's colour, black for a single 'total'."""
    if not report["agent"]["decomposed"]:
        return [TOTAL_COLOUR] * len(report["q_names"])
    return [REWARD_COLOURS[i % len(REWARD_COLOURS)] for i in range(len(report["q_names"]))]


def _t(t_s: float) -> str:
    return f"{float(t_s):.2f}".rstrip("0").rstrip(".")


# ---- time history (figures 3 and 12) -------------------------------------------------------


def plot_time_history(flight: Flight, report: dict, path: str | Path) -> Path:
    """theta with theta_ref, q, n with its limits, h with its limit, delta_e; instants marked."""
    plt = pyplot()
    p, t, lim = flight.physical, flight.t_s, report["limits"]
    fig, axes = plt.subplots(5, 1, figsize=(9, 10.5), sharex=True)
    ax_theta, ax_q, ax_n, ax_h, ax_de = axes

    ax_theta.plot(t, p["theta_deg"], color=SIGNAL_COLOUR, lw=1.3, label=r"$\theta$")
    ax_theta.plot(
        t, p["theta_ref_deg"], color=REFERENCE_COLOUR, lw=1.3, ls="--", label=r"$\theta_{ref}$"
    )
    ax_theta.set_ylabel(r"$\theta$ [deg]")
    ax_theta.legend(loc="best", fontsize=8)

    ax_q.plot(t, p["q_deg_s"], color=SIGNAL_COLOUR, lw=1.3)
    ax_q.set_ylabel("q [deg/s]")

    ax_n.plot(t, p["n_g"], color=SIGNAL_COLOUR, lw=1.3, label="n")
    for level in (lim["n_min_g"], lim["n_max_g"]):
        ax_n.axhline(level, color=LIMIT_COLOUR, ls="--", lw=1.1)
    ax_n.plot(
        [],
        [],
        color=LIMIT_COLOUR,
        ls="--",
        lw=1.1,
        label=f"limits {lim['n_min_g']:g} / {lim['n_max_g']:g} g",
    )
    ax_n.set_ylabel("n [g]")
    ax_n.legend(loc="best", fontsize=8)

    ax_h.plot(t, p["h_m"], color=SIGNAL_COLOUR, lw=1.3, label="h")
    ax_h.axhline(
        lim["h_limit_m"], color=LIMIT_COLOUR, ls="--", lw=1.1, label=f"limit {lim['h_limit_m']:g} m"
    )
    ax_h.axhline(
        lim["h_break_m"],
        color=LIMIT_COLOUR,
        ls="--",
        lw=0.9,
        alpha=0.45,
        label=f"reward x10 above {lim['h_break_m']:g} m",
    )
    ax_h.set_ylabel("h [m]")
    ax_h.legend(loc="best", fontsize=8)

    ax_de.plot(t, p["delta_e_deg"], color=SIGNAL_COLOUR, lw=1.3)
    ax_de.set_ylabel(r"$\delta_e$ [deg]")
    ax_de.set_xlabel("time t [s]")
    ax_de.set_xlim(float(t[0]), float(t[-1]))

    for k, seg in enumerate(report["segments"]):
        for ax in axes:
            ax.axvspan(
                seg["t_start_s"],
                seg["t_end_s"],
                color=SEGMENT_SHADE,
                alpha=0.12 if k % 2 == 0 else 0.05,
                lw=0,
            )
        ax_theta.text(
            (seg["t_start_s"] + seg["t_end_s"]) / 2,
            1.01,
            seg["label"],
            transform=ax_theta.get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=8,
            color="#555555",
        )
    seen = set()
    for inst in report["instants"]:
        if inst["step"] in seen:
            continue
        seen.add(inst["step"])
        for ax in axes:
            ax.axvline(inst["t_s"], color=INSTANT_COLOUR, ls=":", lw=1.4)
        ax_de.text(
            inst["t_s"],
            0.02,
            f" t = {_t(inst['t_s'])} s",
            transform=ax_de.get_xaxis_transform(),
            rotation=90,
            ha="right",
            va="bottom",
            fontsize=8,
            color=INSTANT_COLOUR,
        )
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"Flight through {report['reference']['name']} "
        f"({report['agent']['method']} agent); dotted: explained instants",
        y=0.995,
    )
    fig.tight_layout()
    return save_figure(fig, path)


# ---- Q-value bars (figure 4) ---------------------------------------------------------------


def plot_q_bars(report: dict, inst: dict, path: str | Path) -> Path:
    """Grouped bars: per action, one bar per reward type; the total marked in black."""
    plt = pyplot()
    q = np.asarray(inst["q"])
    names, actions = report["q_names"], report["action_names"]
    n_a, n_c = q.shape
    colours = type_colours(report)
    width = 0.8 / n_c
    x = np.arange(n_a)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.9 * n_a + 1.5), 4.2))
    for c in range(n_c):
        ax.bar(
            x - 0.4 + width * (c + 0.5),
            q[:, c],
            width,
            color=colours[c],
            label=names[c],
            edgecolor="white",
            lw=0.5,
        )
    if n_c > 1:
        tot = np.asarray(inst["q_total"])
        ax.hlines(tot, x - 0.42, x + 0.42, color=TOTAL_COLOUR, lw=2.0, label="total")
    ax.axhline(0, color="#333333", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(
        [f"{a}\n(greedy)" if i == inst["greedy_action"] else a for i, a in enumerate(actions)]
    )
    ax.set_xlabel(r"action $\Delta\delta_e$")
    ax.set_ylabel("Q-value (expected return) [-]")
    ax.set_title(f"Q-value bars at t = {_t(inst['t_s'])} s")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return save_figure(fig, path)


# ---- RDX (figures 5-10, 13-16) -------------------------------------------------------------


def _alarm_text(report: dict, cmp: dict) -> tuple[str, str]:
    if not report["options"]["equal_reward_alarm"]:
        return "equal-reward alarm off", "#555555"
    if cmp["alarm"]:
        a, b = cmp["totals"]
        return (
            f"EQUAL-REWARD ALARM: the two actions are worth about the same "
            f"(totals {a:.4g} and {b:.4g})",
            LIMIT_COLOUR,
        )
    return "no equal-reward alarm", "#555555"


def plot_rdx(report: dict, inst: dict, cmp: dict, path: str | Path) -> Path:
    """Bars of RDX per reward type of the greedy action against one other; alarm shown."""
    plt = pyplot()
    names = report["q_names"]
    delta = np.asarray(cmp["rdx"])
    colours = type_colours(report)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(5.5, 1.6 * len(names) + 2), 4.2))
    bars = ax.bar(x, delta, 0.6, color=colours, edgecolor="black", lw=0.6)
    for i, b in enumerate(bars):
        if i in cmp["msx_plus_idx"]:
            b.set_hatch("//")
    for xi, v in zip(x, delta, strict=True):
        ax.annotate(
            format_signed(v),
            (xi, v),
            xytext=(0, 3 if v >= 0 else -3),
            textcoords="offset points",
            ha="center",
            va="bottom" if v >= 0 else "top",
            fontsize=8,
        )
    ax.axhline(0, color="#333333", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(names)
    ax.set_xlabel("reward type")
    ax.set_ylabel(r"RDX $\Delta_c = Q_c(s, a_1) - Q_c(s, a_2)$ [-]")
    ax.set_title(
        f"RDX between {inst['greedy_action_name']} and {cmp['vs_action_name']} at "
        f"t = {_t(inst['t_s'])} s",
        fontsize=10,
    )
    text, colour = _alarm_text(report, cmp)
    plus = ", ".join(cmp["msx_plus"]) or "none"
    ax.text(
        0.01,
        0.99,
        f"{text}\nhatched: MSX+ ({plus}); sum {format_signed(cmp['rdx_sum'])}",
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize=8,
        color=colour,
        bbox=dict(boxstyle="round", fc="white", ec=colour, alpha=0.85),
    )
    lo, hi = min(0.0, float(delta.min())), max(0.0, float(delta.max()))
    span = hi - lo if hi > lo else 1.0
    ax.set_ylim(lo - (0.15 * span if lo < 0 else 0.0), hi + 0.4 * span)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


# ---- MSX -----------------------------------------------------------------------------------


def plot_msx(report: dict, inst: dict, cmp: dict, path: str | Path) -> Path:
    """MSX+ (reasons for the greedy action) against d, and MSX- (reasons against) against v."""
    plt = pyplot()
    names = report["q_names"]
    delta = np.asarray(cmp["rdx"])
    colours = type_colours(report)
    fig, (ax_p, ax_m) = plt.subplots(1, 2, figsize=(9, 4.2), sharey=True)
    panels = (
        (
            ax_p,
            cmp["msx_plus_idx"],
            cmp["disadvantage"],
            "disadvantage d",
            f"MSX+: reasons for {inst['greedy_action_name']}",
        ),
        (
            ax_m,
            cmp["msx_minus_idx"],
            cmp["just_insufficient"],
            "just-insufficient advantage v",
            f"MSX-: reasons for {cmp['vs_action_name']}",
        ),
    )
    ymax = 0.0
    for ax, idx, line, line_label, title in panels:
        if idx:
            vals = np.abs(delta[idx])
            bars = ax.bar(
                np.arange(len(idx)),
                vals,
                0.6,
                color=[colours[i] for i in idx],
                edgecolor="black",
                lw=0.6,
            )
            if cmp["boundary_added_idx"] is not None and ax is ax_p:
                bars[idx.index(cmp["boundary_added_idx"])].set_hatch("..")
            ax.set_xticks(np.arange(len(idx)))
            ax.set_xticklabels([names[i] for i in idx])
            # Stacked running sum: the set is sufficient once it passes the dashed line.
            ax.plot(
                np.arange(len(idx)),
                np.cumsum(vals),
                color="#333333",
                marker="o",
                ms=4,
                lw=1.0,
                label="running sum",
            )
        else:
            ax.set_xticks([])
            ax.text(
                0.5, 0.5, "empty", transform=ax.transAxes, ha="center", va="center", color="#555555"
            )
        ax.axhline(line, color=LIMIT_COLOUR, ls="--", lw=1.1, label=f"{line_label} = {line:.4g}")
        top = max([line, *(np.cumsum(np.abs(delta[idx])) if idx else [])], default=0.0)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("reward type")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
        ymax = max(ymax, float(top))
    ax_p.set_ylim(0, 1.45 * ymax if ymax > 0 else 1.0)
    ax_p.set_ylabel(r"$|\Delta_c|$ [-]")
    text, _ = _alarm_text(report, cmp)
    extra = (
        f"; boundary rule added {cmp['boundary_added']} (dotted)" if cmp["boundary_added"] else ""
    )
    fig.suptitle(
        f"MSX of {inst['greedy_action_name']} over {cmp['vs_action_name']} at "
        f"t = {_t(inst['t_s'])} s\n{text}{extra}",
        fontsize=10,
    )
    fig.tight_layout()
    return save_figure(fig, path)


# ---- DRX (figures 11 and 17) ---------------------------------------------------------------


def plot_drx(report: dict, path: str | Path) -> Path:
    """Grouped bars per segment: how often each reward type was in MSX+."""
    plt = pyplot()
    segs, names = report["segments"], report["q_names"]
    colours = type_colours(report)
    n_s, n_c = len(segs), len(names)
    width = 0.8 / n_c
    x = np.arange(n_s)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * n_s + 2.5), 4.4))
    for c, name in enumerate(names):
        counts = [s["counts"][name] for s in segs]
        pos = x - 0.4 + width * (c + 0.5)
        ax.bar(pos, counts, width, color=colours[c], label=name, edgecolor="white", lw=0.5)
        for xi, s, v in zip(pos, segs, counts, strict=True):
            ax.annotate(
                f"{100 * s['shares'][name]:.0f}%",
                (xi, v),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
            )
    ax.set_xticks(x)
    ax.set_xticklabels(
        [
            f"{s['label']}\n{s['t_start_s']:g}-{s['t_end_s']:g} s\n"
            f"({s['n_comparisons']} comparisons)"
            for s in segs
        ],
        fontsize=8,
    )
    ax.set_xlabel("task segment")
    ax.set_ylabel("MSX+ count [decisions]")
    ax.set_title(
        f"DRX in {report['reference']['name']} (labels: share of the segment's comparisons)",
        fontsize=10,
    )
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return save_figure(fig, path)


# ---- all of them ---------------------------------------------------------------------------


def write_figures(flight: Flight, report: dict, out_dir: str | Path) -> list[Path]:
    """Draw every figure of a report into out_dir; returns the paths (each written once)."""
    out = Path(out_dir)
    paths = [plot_time_history(flight, report, out / "time_history.png")]
    done = set()
    for inst in report["instants"]:
        ts = time_slug(inst["t_s"])
        if inst["step"] not in done:
            paths.append(plot_q_bars(report, inst, out / f"qbars_{ts}.png"))
        for cmp in inst["comparisons"]:
            key = (inst["step"], cmp["vs_action"])
            if key in done:
                continue
            done.add(key)
            a = action_slug(cmp["vs_action_name"])
            paths.append(plot_rdx(report, inst, cmp, out / f"rdx_{ts}_vs_{a}.png"))
            paths.append(plot_msx(report, inst, cmp, out / f"msx_{ts}_vs_{a}.png"))
        done.add(inst["step"])
    if report["segments"]:
        paths.append(plot_drx(report, out / "drx.png"))
    return paths
