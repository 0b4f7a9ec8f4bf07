"""`xrlflight demo`: the shipped autopilot through both thesis scenarios, explained.

For each scenario (by default the thesis's two): fly the agent, write the HTML report (every
decision, see :mod:`xrlflight.viewer`), the explain report of the thesis's instants and our
preset segments as JSON (what `xrlflight explain --reference S --segments ... --json` prints)
and its figures (:func:`xrlflight.reports.explain_figures.write_figures`). Then print the key
decisions as a table with their sentences, and the DRX of the preset segments.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from xrlflight.explain.sentences import format_signed
from xrlflight.flights.flight import fly
from xrlflight.reports.explain_report import ExplainOptions

DEFAULT_OUT = Path("results/demo")
# The built-in default: the thesis's two scenarios (their instants and our preset segments).
SCENARIOS = ("scenario-1", "scenario-2")


@dataclass
class ScenarioOutput:
    reference: str
    report_path: Path
    report_bytes: int
    explain_path: Path
    explain: dict  # schema xrlflight-explain/1: the thesis's instants, the preset segments
    steps: list  # the report page's per-decision data (realised values included, if verified)
    verified: bool
    n_contradicted: int
    n_comparisons: int
    figures: list[Path] = field(default_factory=list)


@dataclass
class DemoOutput:
    out_dir: Path
    agent_path: str | None
    scenarios: list[ScenarioOutput]
    wall_s: float


def run_demo(
    agent,
    out_dir: str | Path = DEFAULT_OUT,
    *,
    verify: bool = True,
    figures: bool = True,
    options: ExplainOptions | None = None,
    log: Callable[[str], None] | None = None,
    scenarios: Sequence[str] = SCENARIOS,
) -> DemoOutput:
    """Fly, explain and write everything for each scenario into out_dir/<scenario>/.

    scenarios: the references to fly (default: the thesis's two); the instants marked and the
    preset segments are those of :func:`xrlflight.viewer.marked_instants` and
    :func:`xrlflight.viewer.preset_segments` (none for other references).
    """
    from xrlflight.viewer import marked_instants, preset_segments, write_report

    spec = agent.spec
    if not spec.references:
        raise ValueError(
            f"the demo flies reference profiles, and the agent's environment ({spec.title}) "
            "has none"
        )
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    outputs = []
    for ref in scenarios:
        if log:
            log(f"{ref}: flying ...")
        folder = out_dir / ref
        flight = fly(agent, ref)
        if log:
            log(
                f"{ref}: explaining {'and verifying ' if verify else ''}{flight.n_steps} "
                "decisions ..."
            )
        res = write_report(
            agent,
            ref,
            folder / "report.html",
            flight=flight,
            instants_s=marked_instants(ref),
            segments=preset_segments(ref),
            options=options,
            verify=verify,
        )
        report = res.explain
        figs: list[Path] = []
        if figures:
            from xrlflight.reports.explain_figures import write_figures

            figs = write_figures(flight, report, folder / "figures")
        report["figures"] = [str(p) for p in figs]
        explain_path = folder / "explain.json"
        explain_path.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        outputs.append(
            ScenarioOutput(
                reference=ref,
                report_path=res.path,
                report_bytes=res.n_bytes,
                explain_path=explain_path,
                explain=report,
                steps=res.data["steps"],
                verified=res.verified,
                n_contradicted=res.n_contradicted,
                n_comparisons=res.data["n_comparisons"],
                figures=figs,
            )
        )
    path = None if agent.path is None else str(agent.path)
    return DemoOutput(
        out_dir=out_dir, agent_path=path, scenarios=outputs, wall_s=time.perf_counter() - t0
    )


# ---- text output ---------------------------------------------------------------------------


def _table(header, rows, indent="  ") -> list[str]:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    out = []
    for r in [header, *rows]:
        cells = [str(c).ljust(w) for c, w in zip(r, widths, strict=True)]
        out.append(indent + "  ".join(cells).rstrip())
    return out


def _verdict(sc: ScenarioOutput, step: int, vs: int) -> str:
    if not sc.verified:
        return "-"
    for c in sc.steps[step]["c"]:
        if c["vs"] == vs:
            return "contradicts" if c["x"] else "agrees"
    return "-"


def key_decisions(sc: ScenarioOutput) -> list[str]:
    """The rows of the key-decision table of one scenario, each followed by its sentence."""
    rep = sc.explain
    q_names = rep["q_names"]
    header = [
        "t [s]",
        "action taken",
        "vs",
        *[f"RDX {n}" for n in q_names],
        "MSX+",
        "MSX-",
        "alarm",
        "realised",
    ]
    rows, sentences = [], []
    for inst in rep["instants"]:
        for k, cmp in enumerate(inst["comparisons"]):
            rows.append(
                [
                    f"{inst['t_s']:.2f}" if k == 0 else "",
                    inst["greedy_action_name"] if k == 0 else "",
                    cmp["vs_action_name"],
                    *[format_signed(x) for x in cmp["rdx"]],
                    ", ".join(cmp["msx_plus"]) or "none",
                    ", ".join(cmp["msx_minus"]) or "none",
                    "yes" if cmp["alarm"] else "no",
                    _verdict(sc, inst["step"], cmp["vs_action"]),
                ]
            )
            sentences.append(cmp["sentence"])
    lines = _table(header, rows)
    out = [lines[0]]
    for line, sentence in zip(lines[1:], sentences, strict=True):
        out += [line, "      " + sentence]
    return out


def drx_lines(sc: ScenarioOutput) -> list[str]:
    rep = sc.explain
    q_names = rep["q_names"]
    header = ["segment", "decisions", *q_names, "comparisons", "alarms"]
    rows = []
    for s in rep["segments"]:
        rows.append(
            [
                f"{s['label']} {s['t_start_s']:g}-{s['t_end_s']:g} s",
                str(s["steps"]),
                *[f"{s['counts'][n]} ({100 * s['shares'][n]:.1f} %)" for n in q_names],
                str(s["n_comparisons"]),
                str(s["n_alarms"]),
            ]
        )
    return _table(header, rows)


def format_demo(out: DemoOutput) -> str:
    """The demo's printed summary."""
    first = out.scenarios[0].explain
    ag = first["agent"]
    opt = first["options"]
    lines = [
        f"agent: {ag['path']} ({ag['method']}, seed {ag['seed']}, {ag['episodes']} episodes)",
        "explanations: equal-reward alarm "
        + ("on" if opt["equal_reward_alarm"] else "off")
        + ", MSX boundary rule "
        + ("on" if opt["boundary_rule"] else "off")
        + "; realised values "
        + ("checked by simulation" if out.scenarios[0].verified else "not checked (--no-verify)"),
        "",
        "Key decisions: the instants the thesis explains, the action taken against each other "
        "action",
        "(RDX > 0 is a reason for the action taken; 'realised': whether the simulated values "
        "agree)",
    ]
    for sc in out.scenarios:
        lines += ["", f"{sc.reference}:", *key_decisions(sc)]
    lines += [
        "",
        "DRX of the preset segments (comparisons with the type in MSX+, share of all comparisons):",
    ]
    for sc in out.scenarios:
        lines += ["", f"{sc.reference}:", *drx_lines(sc)]
    lines += ["", f"written to {out.out_dir}/:"]
    for sc in out.scenarios:
        check = (
            f"realised values contradict {sc.n_contradicted} of {sc.n_comparisons} explanations"
            if sc.verified
            else "not verified"
        )
        lines.append(
            f"  {sc.report_path}  ({sc.report_bytes / 1e6:.1f} MB; open it in a browser; {check})"
        )
        lines.append(f"  {sc.explain_path}  (the explain report, schema {sc.explain['schema']})")
        if sc.figures:
            lines.append(f"  {sc.figures[0].parent}/  ({len(sc.figures)} figures)")
    lines.append(f"done in {out.wall_s:.1f} s")
    return "\n".join(lines)
