"""The explain report as text (what `xrlflight explain` prints without --json)."""

from __future__ import annotations

from collections.abc import Sequence

from xrlflight.explain import format_signed


def _fmt_q(x: float) -> str:
    return f"{x:.5g}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "    ") -> list:
    cols = [header, *rows]
    widths = [max(len(r[i]) for r in cols) for i in range(len(header))]
    lines = []
    for r in cols:
        cells = [r[0].ljust(widths[0])] + [
            c.rjust(w) for c, w in zip(r[1:], widths[1:], strict=True)
        ]
        lines.append(indent + "  ".join(cells).rstrip())
    return lines


def _state_line(s: dict) -> str:
    parts = []
    if "theta_deg" in s:
        ref = f" (ref {s['theta_ref_deg']:.2f} deg)" if "theta_ref_deg" in s else ""
        parts.append(f"theta {s['theta_deg']:.2f} deg{ref}")
    for key, label, unit, fmt in (
        ("q_deg_s", "q", "deg/s", ".2f"),
        ("n_g", "n", "g", ".3f"),
        ("h_m", "h", "m", ".1f"),
        ("gamma_deg", "gamma", "deg", ".2f"),
        ("delta_e_deg", "delta_e", "deg", ".2f"),
    ):
        if key in s:
            parts.append(f"{label} {s[key]:{fmt}} {unit}")
    return ", ".join(parts)


def format_report(report: dict) -> str:
    """The readable text block of a report (what `xrlflight explain` prints without --json)."""
    ag, ref, opt = report["agent"], report["reference"], report["options"]
    q_names = report["q_names"]
    lines = [
        f"agent: {ag.get('name') or ag['path']} ({ag['method']}, seed {ag['seed']}, "
        f"{ag['episodes']} episodes)",
        *([f"aircraft: {ag['aircraft']}"] if ag.get("aircraft") else []),
        f"reference: {ref['name']} ({ref['duration_s']:g} s, {ref['n_decisions']} decisions of "
        f"{ref['dt_s']:g} s)",
        "modifications: equal-reward alarm "
        + (
            f"on ({100 * opt['alarm_rel_tol']:g} % of the comparison's size)"
            if opt["equal_reward_alarm"]
            else "off"
        )
        + ", MSX boundary rule "
        + (f"on ({100 * opt['boundary_tol']:g} %)" if opt["boundary_rule"] else "off"),
    ]
    hz = report.get("horizon")
    manoeuvre = hz is not None and hz["key"] != "step"
    if hz is not None:
        lines.append(
            f"comparisons: the agent's plan against holding each other action for "
            f"{hz['name']}, then the plan (learned manoeuvre values)" if manoeuvre else
            f"comparisons: one step ({hz['seconds']:g} s, the thesis's): each action taken "
            "once, then the plan"
        )
        if hz.get("calibrated"):
            cell = lambda b: "never trusted" if b is None else f"{b:.3g}"  # noqa: E731
            per = ", ".join(f"{n} {cell(b)}" for n, b in
                            zip(q_names, hz["uncertainty_per_type"], strict=True))
            lines.append("uncertainty (calibrated sign bounds, docs/manoeuvres.md): total "
                         f"{cell(hz['uncertainty_total'])}; {per}")
    lines += [f"note: {n}" for n in report["notes"]]
    for inst in report["instants"]:
        lines.append("")
        lines.append(
            f"t = {inst['t_s']:.2f} s (asked {inst['t_requested_s']:g} s, decision {inst['step']})"
        )
        lines.append(f"  state: {_state_line(inst['state'])}")
        command = inst.get("command")  # a continuous agent's own command at the decision
        lines.append(f"  greedy action: {inst['greedy_action_name']}" + (
            "" if command is None else f" ({command['text']})"))
        if manoeuvre:
            lines.append(f"  values of the manoeuvres (* the plan; every other row: that action "
                         f"held {hz['name']}, then the plan):")
        else:
            lines.append(
                "  Q-values (expected return per reward type):"
                if len(q_names) > 1
                else "  Q-values (expected total return; not decomposed):"
            )
        rows = []
        for a, name in enumerate(report["action_names"]):
            mark = " *" if a == inst["greedy_action"] else ""
            if manoeuvre:
                name = "plan, " + name if mark else f"hold {name}"
            row = [name + mark] + [_fmt_q(v) for v in inst["q"][a]]
            if len(q_names) > 1:
                row.append(_fmt_q(inst["q_total"][a]))
            rows.append(row)
        header = ["action", *q_names] + (["total"] if len(q_names) > 1 else [])
        lines += _table(header, rows)
        for c in inst["comparisons"]:
            lines.append(
                f"  plan vs holding {c['vs_action_name']} for {hz['name']}:" if manoeuvre
                else f"  {inst['greedy_action_name']} vs {c['vs_action_name']}:"
            )
            rdx = ", ".join(
                f"{n} {format_signed(v)}" for n, v in zip(q_names, c["rdx"], strict=True)
            )
            lines.append(f"    RDX: {rdx} (sum {format_signed(c['rdx_sum'])})")
            plus = ", ".join(c["msx_plus"]) or "none"
            minus = ", ".join(c["msx_minus"]) or "none"
            extra = f" (boundary rule added {c['boundary_added']})" if c["boundary_added"] else ""
            lines.append(f"    MSX+: {plus}{extra}; MSX-: {minus}")
            alarm = (
                "yes: the two actions are worth about the same"
                if c["alarm"]
                else ("no" if opt["equal_reward_alarm"] else "off")
            )
            lines.append(f"    equal-reward alarm: {alarm}")
            if c.get("uncertain"):
                lines.append("    uncertain: the difference lies within the agent's uncertainty")
            if c.get("unresolved"):
                lines.append(f"    within the uncertainty (never named): "
                             f"{', '.join(c['unresolved'])}")
            lines.append(f"    {c['sentence']}")
            if "rdx_realised" in c:
                real = ", ".join(
                    f"{n} {format_signed(v)}"
                    for n, v in zip(q_names, c["rdx_realised"], strict=True)
                )
                lines.append(f"    realised RDX (simulated from this state): {real}")
                lines.append(
                    "    check: "
                    + (
                        f"CONTRADICTED: {c['contradiction']}"
                        if c["contradicted"]
                        else "the realised values support this explanation"
                    )
                )
    if report["segments"]:
        lines.append("")
        lines.append(
            "DRX per segment (times each type was in MSX+ of the greedy action against "
            "each other action; share of the segment's comparisons):"
        )
        rows = []
        for s in report["segments"]:
            row = [f"{s['label']} {s['t_start_s']:g}-{s['t_end_s']:g} s", str(s["steps"])]
            row += [f"{s['counts'][n]} ({100 * s['shares'][n]:.1f} %)" for n in q_names]
            row += [str(s["n_comparisons"]), str(s["n_alarms"])]
            rows.append(row)
        lines += _table(["segment", "decisions", *q_names, "comparisons", "alarms"], rows)
    lines.append("")
    if report["figures"]:
        lines.append("figures:")
        lines += [f"  {p}" for p in report["figures"]]
    else:
        lines.append("figures: none (give --out DIR to draw them)")
    return "\n".join(lines)
