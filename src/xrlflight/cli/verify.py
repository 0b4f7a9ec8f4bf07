"""`xrlflight verify`: check explanations against what the aircraft then does.

Thin argument parsing: the rollouts are :mod:`xrlflight.flights.verify`, the summary and
figures :mod:`xrlflight.flights.verify_report`.
"""

from __future__ import annotations

import argparse
import contextlib
import json

from xrlflight.cli.common import (
    add_agent_option,
    add_json_option,
    add_reference_option,
    add_thesis_switches,
    reference_of,
)

DEFAULT_REFERENCE = "scenario-2"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `verify` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "verify", help="predicted vs realised Q-values and explanations of a flight"
    )
    add_agent_option(p)
    add_reference_option(p, DEFAULT_REFERENCE)
    add_json_option(p, "the summary")
    p.add_argument("--out", metavar="DIR", help="write the figures (PNG) into DIR")
    add_thesis_switches(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    import time

    from xrlflight.common.files import folder_lock
    from xrlflight.flights.flight import fly
    from xrlflight.flights.verify import verify_flight
    from xrlflight.flights.verify_report import (
        altitude_bands,
        format_summary,
        summarise,
        write_figures,
    )
    from xrlflight.runs.agent_file import load_agent

    # The figures' folder is held from the start: a second writer is refused before the work.
    with folder_lock(args.out) if args.out else contextlib.nullcontext():
        agent = load_agent(args.agent)
        reference = reference_of(args, agent)
        flight = fly(agent, reference)
        t0 = time.perf_counter()
        v = verify_flight(agent, flight)
        elapsed = time.perf_counter() - t0
        summary = summarise(
            v, alarm=not args.no_alarm, boundary_rule=not args.no_boundary_rule, flight=flight
        )
        if "h_m" in flight.physical:  # an altitude in the readout: docs/verification.md bands
            summary["by_altitude"] = altitude_bands(v, flight.physical["h_m"][: flight.n_steps])
        summary["reference"] = flight.reference
        summary["agent"] = str(agent.path)
        summary["wall_time_s"] = round(elapsed, 3)
        if args.out:
            summary["figures"] = write_figures(v, flight, args.out)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            format_summary(
                summary,
                f"verification of {agent.path} on {flight.reference} ({elapsed:.2f} s of rollouts)",
            )
        )
        for f in summary.get("figures", []):
            print(f"figure: {f}")
    return 0
