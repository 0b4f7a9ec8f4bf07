"""`xrlflight evaluate`: fly an agent greedily through a profile and print its flight metrics.

Thin argument parsing: the flight is :func:`xrlflight.flights.flight.fly`, the metrics
:mod:`xrlflight.flights.evaluate`.
"""

from __future__ import annotations

import argparse
import json

from xrlflight.cli.common import add_agent_option, add_json_option, add_reference_option

DEFAULT_REFERENCE = "scenario-1"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `evaluate` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "evaluate", help="fly an agent greedily through a profile; flight metrics"
    )
    add_agent_option(p)
    add_reference_option(p, DEFAULT_REFERENCE)
    add_json_option(p, "the metrics")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.flights.evaluate import flight_metrics, format_metrics
    from xrlflight.flights.flight import fly
    from xrlflight.runs.agent_file import load_agent

    agent = load_agent(args.agent)
    flight = fly(agent, args.reference)
    metrics = flight_metrics(flight)
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print(format_metrics(metrics, f"{agent.config.agent.method} agent ({agent.path}) on "
                                      f"{flight.reference}:"))
    return 0
