"""`xrlflight demo`: the shipped autopilot through both thesis scenarios, explained.

For each scenario (by default the thesis's two): fly the agent, write the HTML report (every
decision, see :mod:`xrlflight.viewer`), the explain report of the thesis's instants and our
preset segments as JSON (what `xrlflight explain --reference S --segments ... --json` prints)
and its figures (:func:`xrlflight.reports.explain_figures.write_figures`). Then print the key
decisions as a table with their sentences, and the DRX of the preset segments.

`aircraft` flies the agent on another model instead of its own: "jsbsim" (the nonlinear JSBSim
aircraft, the Cessna T-37 by default) or "jsbsim-linear" (its linearisation at the trim). The
agent's pitch task is moved there (`xrlflight.flights.jsbsim_transfer`, docs/jsbsim.md), the
moved agent is exported into the output folder and flown from that file, and the demo adds how
it flew. Verification there compares with expected values, as on the Citation; on the
nonlinear aircraft it is off unless asked for, since every check re-simulates the flight from
the trim up to its decision (`demo_verification`).

The explanations are at one horizon (xrlflight.flights.manoeuvre_values), by default the
agent's own: the one-step comparison of the thesis for an agent without manoeuvre heads
(`autopilot`, `thesis`), else its default manoeuvre horizon (1 s for the default agent); the
printed verdicts and explain.json are of that horizon, and each report carries it and the
thesis's one-step comparison, opening on that one (`xrlflight report` carries every horizon
the agent has).
"""

from __future__ import annotations

import json
import math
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
# What the demo can fly the agent on: its own environment (the default), or its task moved to
# another aircraft (a registered pitch environment: `jsbsim_transfer.targets`; module doc).
AIRCRAFT = ("own", "jsbsim", "jsbsim-linear", "c172p", "c172p-linear")
MOVED_AGENT_FILE = "agent.npz"  # the moved agent, written into the output folder
NONLINEAR_NOT_VERIFIED = (
    "on the nonlinear JSBSim aircraft each check re-simulates the flight from the trim up to "
    "its decision: about 720,000 agent steps per 30 s scenario, minutes; --verify-mode "
    "realised checks anyway (expected: about K times as long)"
)


@dataclass
class ScenarioOutput:
    reference: str
    report_path: Path
    report_bytes: int
    explain_path: Path
    explain: dict  # schema xrlflight-explain/1: the thesis's instants, the preset segments
    steps: list  # the report page's per-decision data (realised values included, if verified)
    verified: bool
    verify_target: str | None  # what the verdicts compare with, in words (None: not verified)
    n_contradicted: int
    n_comparisons: int
    figures: list[Path] = field(default_factory=list)
    # On another aircraft: how it flew there and on its own environment
    # (`jsbsim_transfer.flight_row`); None on its own.
    flight_row: dict | None = None
    own_flight_row: dict | None = None


@dataclass
class DemoOutput:
    out_dir: Path
    agent_path: str | None
    scenarios: list[ScenarioOutput]
    wall_s: float
    aircraft: str = "own"  # an AIRCRAFT name
    aircraft_title: str | None = None  # the model flown, in words (its spec's title)
    trained_on: str | None = None  # on another aircraft: the agent's own environment's title
    moved_from: str | None = None  # on another aircraft: the agent given (shipped name or path)
    verify_note: str | None = None  # why the verdicts were not checked (None: they were)
    horizon: dict | None = None  # the explain report's horizon record of the explanations
    horizons: list[str] = field(default_factory=list)  # the names of those the reports carry


def within_flight(flight, instants_s, segments):
    """The instants and segments of a flight that ended early (a JSBSim aircraft that stalled)
    or is shorter than the thesis's instants: the instants at its decisions (where none is,
    its decisions at a quarter, half and three quarters of it), the segments that start
    before its end (the last one cut at the end); a flight of full length keeps all."""
    duration = flight.n_steps * flight.dt_s
    kept = tuple(t for t in instants_s if round(t / flight.dt_s) < flight.n_steps)
    if not kept:
        kept = tuple(sorted({round(flight.n_steps * f) * flight.dt_s for f in (0.25, 0.5, 0.75)}))
    cut = tuple((a, min(b, duration)) for a, b in segments
                if math.ceil(a / flight.dt_s - 1e-6) < flight.n_steps)  # as segment_steps
    return kept, cut


# ---- foreign environments (envs/bridge.py): episodes named by their unseen seeds --------------

EPISODES = 2  # the episodes the demo flies on an environment without references


def is_episodic(agent) -> bool:
    """Whether the agent's environment is a bridged one (Lunar Lander, ...): the demo then
    flies episodes of seeds training never drew instead of reference profiles."""
    from xrlflight.envs import bridge, registry

    name = agent.spec.name  # the registry name
    return bridge.is_bridge_name(name) or registry.entry(name).config_cls is bridge.BridgeConfig


def episode_names(n: int = EPISODES) -> tuple[str, ...]:
    from xrlflight.envs.bridge import SEED_SPACE

    return tuple(f"seed {SEED_SPACE + i}" for i in range(n))


def fly_episode(agent, name: str):
    """The flight of an episode named "seed N"."""
    from xrlflight.flights.episodes import fly_seed

    word, _, seed = name.partition(" ")
    if word != "seed" or not seed.isdigit():
        raise ValueError(f"an episode is named 'seed N', got {name!r}")
    return fly_seed(agent, int(seed))


def episode_marks(flight) -> tuple[tuple[float, ...], tuple[tuple[float, float], ...]]:
    """The instants (a quarter, half and near the end) and segments (the two halves) the demo
    marks on an episode's flight."""
    n, dt = flight.n_steps, flight.dt_s
    instants = tuple(round(k * dt, 6) for k in sorted({n // 4, n // 2, max(0, n - 10)}))
    half = round((n // 2) * dt, 6)
    return instants, ((0.0, half), (half, round(n * dt, 6))) if n >= 4 else ()


def default_out(aircraft: str = "own") -> Path:
    """results/demo, or results/demo-<aircraft> on another aircraft."""
    check_aircraft(aircraft)
    return DEFAULT_OUT if aircraft == "own" else DEFAULT_OUT.with_name(f"demo-{aircraft}")


def check_aircraft(aircraft: str) -> None:
    if aircraft not in AIRCRAFT:
        raise ValueError(f"unknown aircraft {aircraft!r} for the demo; known: "
                         f"{', '.join(AIRCRAFT)}")


def demo_verification(aircraft: str, verify: bool, verify_mode: str | None):
    """(verify, mode, why not verified or None) of the demo on `aircraft`; verify_mode None:
    the aircraft's default: "expected" where the task draws continuations of its reference
    (the Citation and both JSBSim tasks), else "realised" ("expected" is refused there). On
    the nonlinear JSBSim aircraft it verifies only when a mode is asked for
    (NONLINEAR_NOT_VERIFIED)."""
    from xrlflight.envs import registry

    check_aircraft(aircraft)
    if aircraft == "own":
        return verify, verify_mode or "expected", None if verify else "--no-verify"
    has_continuations = registry.entry(aircraft).continuations is not None
    if verify_mode == "expected" and not has_continuations:
        raise ValueError(
            f"the {aircraft} task defines no continuations of the reference, so the demo "
            "cannot verify expected values there; give --verify-mode realised, or leave the "
            "mode out"
        )
    mode = verify_mode or ("expected" if has_continuations else "realised")
    if not verify:
        return False, mode, "--no-verify"
    # an aircraft simulated on the host (EnvSpec.max_batch) re-simulates every check
    if registry.env_spec(aircraft).max_batch is not None and verify_mode is None:
        return False, mode, NONLINEAR_NOT_VERIFIED
    return True, mode, None


def run_demo(
    agent,
    out_dir: str | Path | None = None,
    *,
    aircraft: str = "own",
    verify: bool = True,
    verify_mode: str | None = None,
    continuations: int | None = None,
    figures: bool = True,
    options: ExplainOptions | None = None,
    log: Callable[[str], None] | None = None,
    scenarios: Sequence[str] = SCENARIOS,
    horizon_s: float | str | None = "default",
) -> DemoOutput:
    """Fly, explain and write everything for each scenario into out_dir/<scenario>/.

    scenarios: the references to fly (default: the thesis's two); the instants marked and the
    preset segments are those of :func:`xrlflight.viewer.marked_instants` and
    :func:`xrlflight.viewer.preset_segments` (none for other references).
    out_dir: default `default_out(aircraft)`. aircraft: an AIRCRAFT name (module doc);
    verify_mode None: the aircraft's default (`demo_verification`). horizon_s: the horizon of
    the explanations (seconds, None for the one-step comparison, "default": the agent's own).
    """
    from xrlflight.viewer import marked_instants, preset_segments, write_report

    spec = agent.spec
    episodic = is_episodic(agent)
    if not spec.references and not episodic:
        raise ValueError(
            f"the demo flies reference profiles, and the agent's environment ({spec.title}) "
            "has none"
        )
    if episodic and aircraft != "own":
        raise ValueError(f"--aircraft moves a pitch task's agent; {spec.title} has none")
    if episodic and tuple(scenarios) == SCENARIOS:
        scenarios = episode_names()
    verify, verify_mode, verify_note = demo_verification(aircraft, verify, verify_mode)
    t0 = time.perf_counter()
    out_dir = default_out(aircraft) if out_dir is None else Path(out_dir)
    trained_on, describe, own_agent, moved_from = None, None, agent, None
    if aircraft != "own":
        from xrlflight.flights import jsbsim_transfer
        from xrlflight.runs.agent_file import load_agent, shipped_name

        if log:
            log(f"moving the agent to {aircraft} ...")
        trained_on, describe = spec.title, jsbsim_transfer.flight_row
        moved_from = shipped_name(agent.path) or (None if agent.path is None else str(agent.path))
        out_dir.mkdir(parents=True, exist_ok=True)
        agent = load_agent(
            jsbsim_transfer.export_moved(agent, out_dir / MOVED_AGENT_FILE, aircraft)
        )
    if horizon_s == "default":
        from xrlflight.flights.manoeuvre_values import default_horizon

        horizon_s = default_horizon(agent)
    outputs = []
    for ref in scenarios:
        if log:
            log(f"{ref}: flying ...")
        folder = out_dir / ref.replace(" ", "-")
        if episodic:
            flight = fly_episode(agent, ref)
            instants, segments = episode_marks(flight)
        else:
            flight = fly(agent, ref)
            instants, segments = within_flight(flight, marked_instants(ref), preset_segments(ref))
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
            instants_s=instants,
            segments=segments,
            options=options,
            verify=verify,
            verify_mode=verify_mode,
            continuations=continuations,
            horizon_s=horizon_s,
            # the demo's horizon and the thesis's one-step comparison (each verified costs
            # a flight's rollouts; `xrlflight report` carries every horizon)
            horizons=[None] if horizon_s is None else [None, horizon_s],
            log=log,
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
                verify_target=res.data.get("verify_target"),
                n_contradicted=res.n_contradicted,
                n_comparisons=res.data["n_comparisons"],
                figures=figs,
                flight_row=None if describe is None else describe(flight),
                own_flight_row=None if describe is None else describe(fly(own_agent, ref)),
            )
        )
    path = None if agent.path is None else str(agent.path)
    return DemoOutput(
        out_dir=out_dir, agent_path=path, scenarios=outputs, wall_s=time.perf_counter() - t0,
        aircraft=aircraft, aircraft_title=agent.spec.title, trained_on=trained_on,
        moved_from=moved_from,
        verify_note=verify_note,
        horizon=outputs[0].explain["horizon"] if outputs else None,
        horizons=[h["name"] for h in res.data["horizons"]] if outputs else [],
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
        "verified",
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
                    "yes" if cmp["alarm"] else ("uncertain" if cmp.get("uncertain") else "no"),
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


def flight_line(row: dict) -> str:
    """One flight on another aircraft, in a line."""
    end = (f"; ended early at {row['flown_s']:.2f} s: {row['end_reason']} (instants and "
           "segments after it left out)" if row["terminated"] else "")
    return (
        f"|theta err| mean {row['theta_error_mean_deg']:.3f} deg, max "
        f"{row['theta_error_max_deg']:.2f} deg; n {row['load_factor_min_g']:.2f} .. "
        f"{row['load_factor_max_g']:.2f} g; h min {row['altitude_min_m']:.1f} m{end}"
    )


def _aircraft_lines(out: DemoOutput) -> list[str]:
    if out.trained_on is None:  # flown where it was trained: the aircraft named, as everywhere
        flown = out.scenarios[0].explain["agent"].get("aircraft")
        return [f"aircraft: {flown}"] if flown else []
    lines = [
        f"aircraft: {out.aircraft}, {out.aircraft_title}",
        f"  the agent ({out.moved_from or 'given'}) was trained on {out.trained_on}; it flies "
        "here unchanged, moved by xrlflight.flights.jsbsim_transfer: the same "
        "actions, observation (about this aircraft's trim), rewards and references "
        "(docs/jsbsim.md)",
        "how it flew, here and on its own environment:",
    ]
    width = max(len(sc.reference) for sc in out.scenarios) + 1
    for sc in out.scenarios:
        lines += [f"  {sc.reference + ':':<{width}} here {flight_line(sc.flight_row)}",
                  f"  {'':<{width}} own  {flight_line(sc.own_flight_row)}"]
    return lines


def horizon_line(out: DemoOutput) -> str:
    """Which horizon the explanations compare, in a line."""
    h = out.horizon
    if h is None:
        return "horizon: not known"
    others = [name for name in out.horizons if name != h["name"]]
    also = f" (the reports also carry {', '.join(others)})" if others else ""
    if h["key"] == "step":
        why = ("the agent has no manoeuvre heads" if not h["learned"] else "as asked")
        return f"horizon: {h['name']}, the thesis's one-step comparison ({why}){also}"
    return (f"horizon: {h['name']}: the agent's plan against holding each other action for "
            f"{h['name']}, then the plan{also}")


def format_demo(out: DemoOutput) -> str:
    """The demo's printed summary."""
    first = out.scenarios[0].explain
    step = out.horizon is None or out.horizon["key"] == "step"
    ag = first["agent"]
    opt = first["options"]
    lines = [
        f"agent: {ag.get('name') or ag['path']} ({ag['method']}, seed {ag['seed']}, "
        f"{ag['episodes']} episodes)",
        horizon_line(out),
        "explanations: equal-reward alarm "
        + ("on" if opt["equal_reward_alarm"] else "off")
        + ", MSX boundary rule "
        + ("on" if opt["boundary_rule"] else "off")
        + "; verdicts "
        + (f"checked by simulation against the values {out.scenarios[0].verify_target}"
           if out.scenarios[0].verified
           else f"not checked ({out.verify_note or '--no-verify'})"),
        *_aircraft_lines(out),
        "",
        "Key decisions: the instants the thesis explains, the action taken against each other "
        + ("action" if step else f"action held for {out.horizon['name']} (then the plan)"),
        "(RDX > 0 is a reason for the action taken; 'verified': whether the simulated values "
        "agree with the explanation)",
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
    if out.trained_on is not None:
        lines.append(
            f"  {out.agent_path}  (the agent moved to {out.aircraft}: explain, verify and report "
            "take it with --agent)"
        )
    for sc in out.scenarios:
        check = (
            f"simulated values contradict {sc.n_contradicted} of {sc.n_comparisons} explanations"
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
