"""`xrlflight evaluate`: fly an agent greedily through a profile (or every profile of a suite)
and print its flight metrics.

Thin argument parsing: the flight is :func:`xrlflight.flights.flight.fly`, the metrics
:mod:`xrlflight.flights.evaluate`, suites :mod:`xrlflight.flights.suites`.
"""

from __future__ import annotations

import argparse
import json

from xrlflight.cli.common import (
    add_agent_option,
    add_json_option,
    add_reference_option,
    reference_of,
)

DEFAULT_REFERENCE = "scenario-1"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `evaluate` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "evaluate", help="fly an agent greedily through a profile or a suite; flight metrics"
    )
    add_agent_option(p)
    which = p.add_mutually_exclusive_group()
    add_reference_option(which, DEFAULT_REFERENCE)
    which.add_argument(
        "--suite",
        metavar="NAME",
        help="fly every profile of an evaluation suite (pitch-family, or a suite file .toml); "
        "one row per profile and a summary",
    )
    add_json_option(p, "the metrics")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.flights.evaluate import flight_metrics, format_metrics
    from xrlflight.flights.flight import fly
    from xrlflight.runs.agent_file import load_agent

    if args.suite is not None:
        return run_suite(args)
    agent = load_agent(args.agent)
    reference = reference_of(args, agent)
    flight = fly(agent, reference)
    metrics = flight_metrics(flight)
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print(format_metrics(metrics, f"{agent.config.agent.method} agent ({agent.path}) on "
                                      f"{flight.reference}:"))
    return 0


def run_suite(args: argparse.Namespace) -> int:
    from xrlflight.flights.evaluate import flight_metrics
    from xrlflight.flights.flight import fly
    from xrlflight.flights.suites import SUITE_COLUMNS, load_suite, suite_summary
    from xrlflight.runs.agent_file import load_agent

    suite = load_suite(args.suite)
    agent = load_agent(args.agent)
    rows = [{"name": p.name, **flight_metrics(fly(agent, p))} for p in suite.profiles]
    summary = suite_summary(rows)
    if args.json:
        print(json.dumps({"suite": suite.name, "description": suite.description,
                          "agent": str(agent.path), "profiles": rows, "summary": summary},
                         indent=2))
        return 0
    width = max(len(r["name"]) for r in rows) + 2
    heads = [h for _, h, _ in SUITE_COLUMNS]
    print(f"{agent.config.agent.method} agent ({agent.path}) on suite {suite.name} "
          f"({len(rows)} profiles):")
    print("profile".ljust(width) + "".join(h.rjust(14) for h in heads) + "  envelope")

    def cells(values: dict) -> str:
        return "".join(
            ("-" if values[k] is None else f"{values[k]:.3f}").rjust(14)
            for k, _, _ in SUITE_COLUMNS
        )

    for r in rows:
        env = {None: "none", False: "inside", True: "OUTSIDE"}[r["outside_envelope"]]
        print(r["name"].ljust(width) + cells(r) + f"  {env}")
    print("mean".ljust(width) + cells(summary["mean"]))
    print("worst".ljust(width) + cells(summary["worst"]))
    print(f"outside the envelope: {summary['outside_envelope_count']} of {len(rows)} profiles")
    return 0
