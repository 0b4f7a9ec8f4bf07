"""Figures of `xrlflight explain`, in the style of the thesis's article (figures 3-17).

All figures are drawn from an explain report (:mod:`xrlflight.reports.explain_report`), the
environment's spec (:class:`xrlflight.envs.spec.EnvSpec`: what to draw and in which colour)
and, for the time history, the recorded flight; never from typed-in numbers. Each reward type
keeps its spec colour (Okabe-Ito, colour-blind safe) in every figure; a non-decomposed agent's
single "total" component is black. The time history draws the spec's series and limits (see
:func:`time_history_panels`) with the conventions of the thesis's figures 3 and 12 in
colour-blind-safe hues: reference dashed green, limits dashed vermillion, explained instants
dotted purple.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xrlflight.common.plotting import TOTAL_COLOUR, pyplot, save_figure
from xrlflight.envs.spec import EnvSpec, Limit, Series
from xrlflight.explain.sentences import format_signed
from xrlflight.flights.flight import Flight

SIGNAL_COLOUR = "#000000"
REFERENCE_COLOUR = "#009E73"  # bluish green, dashed (thesis: green dashed references)
LIMIT_COLOUR = "#D55E00"  # vermillion, dashed (thesis: red dashed limits)
INSTANT_COLOUR = "#CC79A7"  # reddish purple, dotted (thesis: purple dotted instants)
SEGMENT_SHADE = "#999999"

# A printed time history holds at most this many panels: those of the spec's first series.
TIME_HISTORY_PANELS = 5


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


def type_colours(report: dict, spec: EnvSpec) -> list[str]:
    """One colour per Q component: its reward type's spec colour, black for a single 'total'.

    spec: the environment's (`agent.spec`, `flight.env.spec`).
    """
    if not report["agent"]["decomposed"]:
        return [TOTAL_COLOUR] * len(report["q_names"])
    return [spec.colour_of(name, TOTAL_COLOUR) for name in report["q_names"]]


def _t(t_s: float) -> str:
    return f"{float(t_s):.2f}".rstrip("0").rstrip(".")


# ---- time history (figures 3 and 12) -------------------------------------------------------


@dataclass(frozen=True)
class Panel:
    """One panel of a time history: a series, the references drawn over it, its limits.

    limit_groups: the panel's limits grouped by label, in spec order (a band's two ends share
    one label and one legend entry); the first group is the main limit, later ones are drawn
    fainter.
    """

    series: Series
    references: tuple[Series, ...] = ()
    limit_groups: tuple[tuple[Limit, ...], ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        return (self.series.key, *(r.key for r in self.references))

    @property
    def limits(self) -> tuple[Limit, ...]:
        return tuple(lim for group in self.limit_groups for lim in group)


def time_history_panels(spec: EnvSpec, available: Iterable[str] | None = None) -> list[Panel]:
    """The panels of a time history, from the spec's series and limits, in spec order.

    One panel per series, except that a reference series (`Series.follows`, e.g. theta_ref_deg
    follows theta_deg) is drawn over the series it follows.
    Each limit goes on the panel of its ``series``. available: the keys the flight records
    (series it lacks are left out); None keeps every series.
    """
    keep = None if available is None else set(available)
    series = [s for s in spec.series if keep is None or s.key in keep]
    keys = {s.key for s in series}
    mains = [s for s in series if s.follows not in keys]
    refs = {m.key: [] for m in mains}
    for s in series:
        if s.follows in keys:
            refs[s.follows].append(s)
    panels = []
    for m in mains:
        on_panel = {m.key, *(r.key for r in refs[m.key])}
        groups: dict[str, list[Limit]] = {}
        for lim in spec.limits:
            if lim.series in on_panel:
                groups.setdefault(lim.label, []).append(lim)
        panels.append(
            Panel(m, tuple(refs[m.key]), tuple(tuple(g) for g in groups.values()))
        )
    return panels


def limit_legend(group: Sequence[Limit], values: dict, unit: str) -> str:
    """'load-factor band 0.7 / 1.3 g': a limit group's label, its values and unit."""
    text = " / ".join(f"{float(values.get(lim.key, lim.value)):g}" for lim in group)
    return f"{group[0].label} {text} {unit}".rstrip()


def _axis_label(s: Series) -> str:
    return f"{s.label} [{s.unit}]" if s.unit else s.label


def plot_time_history(
    flight: Flight, report: dict, path: str | Path
) -> Path:
    """The spec's series over time, a panel each (references over the series they follow),
    with their limits; segments shaded, instants marked. At most TIME_HISTORY_PANELS panels.

    The spec is the flight's environment's; the limit values are the report's.
    """
    spec = flight.env.spec
    plt = pyplot()
    p, t, values = flight.physical, flight.t_s, report["limits"]
    panels = time_history_panels(spec, p)[:TIME_HISTORY_PANELS]
    if not panels:
        raise ValueError(f"the {spec.name} spec lists no series this flight records")
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(9, 2.1 * len(panels)), sharex=True, squeeze=False
    )
    axes = list(axes[:, 0])
    for ax, panel in zip(axes, panels, strict=True):
        ax.plot(t, p[panel.series.key], color=SIGNAL_COLOUR, lw=1.3, label=panel.series.label)
        for ref in panel.references:
            ax.plot(t, p[ref.key], color=REFERENCE_COLOUR, lw=1.3, ls="--", label=ref.label)
        for j, group in enumerate(panel.limit_groups):
            style = dict(color=LIMIT_COLOUR, ls="--", lw=1.1)
            if j > 0:
                style.update(lw=0.9, alpha=0.45)
            for lim in group:
                ax.axhline(float(values.get(lim.key, lim.value)), **style)
            ax.plot([], [], **style, label=limit_legend(group, values, panel.series.unit))
        ax.set_ylabel(_axis_label(panel.series))
        if len(panel.references) + len(panel.limit_groups) > 0:
            ax.legend(loc="best", fontsize=8)
    ax_top, ax_bottom = axes[0], axes[-1]
    ax_bottom.set_xlabel("time t [s]")
    ax_bottom.set_xlim(float(t[0]), float(t[-1]))

    for k, seg in enumerate(report["segments"]):
        for ax in axes:
            ax.axvspan(
                seg["t_start_s"],
                seg["t_end_s"],
                color=SEGMENT_SHADE,
                alpha=0.12 if k % 2 == 0 else 0.05,
                lw=0,
            )
        ax_top.text(
            (seg["t_start_s"] + seg["t_end_s"]) / 2,
            1.01,
            seg["label"],
            transform=ax_top.get_xaxis_transform(),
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
        ax_bottom.text(
            inst["t_s"],
            0.02,
            f" t = {_t(inst['t_s'])} s",
            transform=ax_bottom.get_xaxis_transform(),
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


def plot_q_bars(report: dict, inst: dict, path: str | Path, spec: EnvSpec) -> Path:
    """Grouped bars: per action, one bar per reward type; the total marked in black."""
    plt = pyplot()
    q = np.asarray(inst["q"])
    names, actions = report["q_names"], report["action_names"]
    n_a, n_c = q.shape
    colours = type_colours(report, spec)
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


def plot_rdx(
    report: dict, inst: dict, cmp: dict, path: str | Path, spec: EnvSpec
) -> Path:
    """Bars of RDX per reward type of the greedy action against one other; alarm shown."""
    plt = pyplot()
    names = report["q_names"]
    delta = np.asarray(cmp["rdx"])
    colours = type_colours(report, spec)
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


def plot_msx(
    report: dict, inst: dict, cmp: dict, path: str | Path, spec: EnvSpec
) -> Path:
    """MSX+ (reasons for the greedy action) against d, and MSX- (reasons against) against v."""
    plt = pyplot()
    names = report["q_names"]
    delta = np.asarray(cmp["rdx"])
    colours = type_colours(report, spec)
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


def plot_drx(report: dict, path: str | Path, spec: EnvSpec) -> Path:
    """Grouped bars per segment: how often each reward type was in MSX+."""
    plt = pyplot()
    segs, names = report["segments"], report["q_names"]
    colours = type_colours(report, spec)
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


def write_figures(
    flight: Flight, report: dict, out_dir: str | Path
) -> list[Path]:
    """Draw every figure of a report into out_dir; returns the paths (each written once).

    The spec (colours, series, limits) is that of the environment the flight flew.
    """
    out = Path(out_dir)
    spec = flight.env.spec
    paths = [plot_time_history(flight, report, out / "time_history.png")]
    done = set()
    for inst in report["instants"]:
        ts = time_slug(inst["t_s"])
        if inst["step"] not in done:
            paths.append(plot_q_bars(report, inst, out / f"qbars_{ts}.png", spec))
        for cmp in inst["comparisons"]:
            key = (inst["step"], cmp["vs_action"])
            if key in done:
                continue
            done.add(key)
            a = action_slug(cmp["vs_action_name"])
            paths.append(plot_rdx(report, inst, cmp, out / f"rdx_{ts}_vs_{a}.png", spec))
            paths.append(plot_msx(report, inst, cmp, out / f"msx_{ts}_vs_{a}.png", spec))
        done.add(inst["step"])
    if report["segments"]:
        paths.append(plot_drx(report, out / "drx.png", spec))
    return paths
