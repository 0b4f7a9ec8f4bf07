"""`xrlflight verify`: check explanations against what the aircraft then does."""

from __future__ import annotations

import argparse
import json


def add_parser(sub) -> None:
    p = sub.add_parser("verify", help="predicted vs realised Q-values and explanations of a flight")
    p.add_argument("--agent", help="an exported agent (default: the shipped autopilot)")
    p.add_argument(
        "--reference",
        default="scenario-2",
        help="scenario-1, scenario-2 or a profile file (default scenario-2)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", help="folder for the figures")
    p.add_argument("--no-alarm", action="store_true", help="MSX without the equal-reward alarm")
    p.add_argument("--no-boundary-rule", action="store_true", help="MSX without the boundary rule")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from xrlflight.flights.flight import fly
    from xrlflight.flights.verify import verify_flight
    from xrlflight.flights.verify_report import (
        altitude_bands,
        format_summary,
        summarise,
        write_figures,
    )
    from xrlflight.runs.agent_file import load_agent

    agent = load_agent(args.agent)
    flight = fly(agent, args.reference)
    t0 = time.perf_counter()
    v = verify_flight(agent, flight, args.reference)
    elapsed = time.perf_counter() - t0
    summary = summarise(v, alarm=not args.no_alarm, boundary_rule=not args.no_boundary_rule)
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
