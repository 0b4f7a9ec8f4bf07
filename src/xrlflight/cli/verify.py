"""`xrlflight verify`: check explanations against what the aircraft then does.

Thin argument parsing: the rollouts are :mod:`xrlflight.flights.verify`, the summary and
figures :mod:`xrlflight.flights.verify_report`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys

from xrlflight.cli.common import (
    add_agent_option,
    add_horizon_option,
    add_json_option,
    add_reference_option,
    add_thesis_switches,
    agent_label,
    agent_name,
    continuations_int,
    horizon_of,
    reference_of,
    seed_int,
)
from xrlflight.explain import THESIS, MSXOptions
from xrlflight.flights.manoeuvre_values import horizon_name
from xrlflight.flights.verify import DEFAULT_CONTINUATIONS, MODES

DEFAULT_REFERENCE = "scenario-2"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `verify` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "verify", help="predicted vs realised Q-values and explanations of a flight"
    )
    add_agent_option(p)
    which = p.add_mutually_exclusive_group()  # as evaluate: one profile or a suite
    add_reference_option(which, DEFAULT_REFERENCE)
    which.add_argument(
        "--suite", metavar="NAME",
        help="verify on every profile of an evaluation suite (pitch-family, or a suite file "
        ".toml): one row per profile and the metrics of all decisions pooled",
    )
    p.add_argument(
        "--mode", choices=("both", *MODES), default="both",
        help="the target: expected (averaged over continuations of the reference the agent "
        "could not tell apart; the viewer's verdicts), realised (this flight), or both "
        "(default; the expected one first)",
    )
    p.add_argument(
        "--continuations", type=continuations_int, default=DEFAULT_CONTINUATIONS, metavar="K",
        help=f"continuations of the expected mode (default {DEFAULT_CONTINUATIONS})",
    )
    p.add_argument("--seed", type=seed_int, default=0,
                   help="draws the continuations, 0 <= seed < 2**31 (default 0)")
    add_horizon_option(p)
    add_json_option(p, "the summary")
    p.add_argument("--out", metavar="DIR", help="write the figures (PNG) into DIR")
    add_thesis_switches(p)
    p.set_defaults(func=run)
    return p


def msx_options(args: argparse.Namespace) -> MSXOptions:
    """The MSX options of --no-alarm and --no-boundary-rule (default tolerances)."""
    return THESIS.replace(equal_reward_alarm=not args.no_alarm,
                          boundary_rule=not args.no_boundary_rule)


def _modes(args, agent) -> tuple[str, ...]:
    """The modes to run: --mode "both" is the expected and the realised one, or the realised
    one alone where the agent's environment draws no continuations of its reference."""
    if args.mode != "both":
        return (args.mode,)
    from xrlflight.envs import registry

    if registry.entry(agent.config.env).continuations is None and agent.spec.references:
        print(f"verify: the {agent.spec.name} environment draws no continuations of its "
              "reference; realised mode only", file=sys.stderr)
        return ("realised",)
    return ("expected", "realised")


def run(args: argparse.Namespace) -> int:
    from xrlflight.runs.agent_file import load_agent

    agent = load_agent(args.agent)
    horizon = horizon_of(args, agent)
    if args.suite is not None:
        return run_suite(args, agent, horizon)
    import time

    from xrlflight.common.files import folder_lock
    from xrlflight.flights.flight import fly
    from xrlflight.flights.verify import verify_flight
    from xrlflight.flights.verify_report import (
        altitude_bands,
        altitude_bands_of,
        format_summary,
        summarise,
        write_figures,
    )

    # The figures' folder is held from the start: a second writer is refused before the work.
    with folder_lock(args.out) if args.out else contextlib.nullcontext():
        reference = reference_of(args, agent)
        flight = fly(agent, reference)
        summaries = []
        for mode in _modes(args, agent):
            t0 = time.perf_counter()
            v = verify_flight(agent, flight, mode=mode, continuations=args.continuations,
                              seed=args.seed, horizon_s=horizon)
            elapsed = time.perf_counter() - t0
            summary = summarise(v, options=msx_options(args), flight=flight)
            if "h_m" in flight.physical:  # an altitude in the readout: docs/verification.md
                summary["by_altitude"] = altitude_bands(
                    v, flight.physical["h_m"][: flight.n_steps], altitude_bands_of(agent.spec))
            summary["reference"] = flight.reference
            summary["agent"] = agent_name(agent)
            summary["aircraft"] = agent.spec.aircraft
            summary["wall_time_s"] = round(elapsed, 3)
            if args.out and not summaries:  # the figures of the first (the verdicts') mode
                summary["figures"] = write_figures(v, flight, args.out)
            summaries.append(summary)
    main, others = summaries[0], summaries[1:]
    if others:
        main["other_modes"] = {o["mode"]: o for o in others}
    if args.json:
        print(json.dumps(main, indent=2))
        return 0
    for s in summaries:
        print(
            format_summary(
                s,
                f"verification of {agent_label(agent)} on {flight.reference}"
                f"{flown_on(agent)}, {s['mode']} mode, "
                f"manoeuvres of {horizon_name(horizon, agent.spec.dt_s)} "
                f"({s['wall_time_s']:.2f} s of rollouts)",
            )
        )
        print()
    for f in main.get("figures", []):
        print(f"figure: {f}")
    return 0


def flown_on(agent) -> str:
    """' on the <aircraft>' where the environment names one (nothing for a grid world)."""
    return f" on the {agent.spec.aircraft}" if agent.spec.aircraft else ""


def run_suite(args: argparse.Namespace, agent, horizon) -> int:
    from xrlflight.flights.suites import load_suite
    from xrlflight.flights.verify_suite import format_suite, verify_suite

    suite = load_suite(args.suite)
    results = {}
    for mode in _modes(args, agent):
        results[mode] = verify_suite(
            agent, suite.profiles, mode=mode, continuations=args.continuations, seed=args.seed,
            options=msx_options(args), horizon_s=horizon,
        )
        results[mode]["suite"] = suite.name
        results[mode]["agent"] = agent_name(agent)
        results[mode]["aircraft"] = agent.spec.aircraft
    if args.json:
        first, *rest = results.values()
        if rest:
            first["other_modes"] = {r["mode"]: r for r in rest}
        print(json.dumps(first, indent=2))
        return 0
    for mode, r in results.items():
        print(format_suite(r, f"verification of {agent_label(agent)} on suite {suite.name} "
                              f"({len(suite.profiles)} profiles){flown_on(agent)}, {mode} "
                              "mode, manoeuvres of "
                              f"{horizon_name(horizon, agent.spec.dt_s)}"))
        print()
    return 0
