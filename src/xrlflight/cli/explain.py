"""`xrlflight explain`: fly an agent through a reference and explain its decisions.

Thin argument parsing: the report is built by :mod:`xrlflight.reports.explain_report` and
drawn by :mod:`xrlflight.reports.explain_figures`. docs/explain-command.md is the manual.
"""

from __future__ import annotations

import argparse
import json

from xrlflight.cli.common import (
    add_agent_option,
    add_explain_options,
    add_json_option,
    add_reference_option,
    explain_options,
    horizon_of,
    load_agent_with_hint,
    reference_of,
    verify_options,
)

DEFAULT_REFERENCE = "scenario-2"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `explain` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "explain",
        help="explain an agent's decisions: Q-value bars, RDX, MSX, alarm, sentence, DRX",
        description=(
            "Fly the agent greedily through a reference profile and explain the decision at "
            "each requested time (the greedy action against every other action, or the one "
            "named by --vs); --segments adds DRX per segment. Both thesis modifications (the "
            "equal-reward alarm and the MSX boundary rule) are on unless switched off."
        ),
    )
    add_agent_option(p)
    add_reference_option(p, DEFAULT_REFERENCE)
    p.add_argument("--at", metavar="TIMES",
                   help="comma-separated times in seconds, each explained at the nearest "
                        "decision, e.g. 18.6,20.6 (default for the built-in scenarios: the "
                        "thesis's instants, 2.5,4.2,12 and 18.6,20.6)")
    p.add_argument("--vs", metavar="ACTION",
                   help="compare only with this action: an index (0, 1, 2) or a name (-0.1, "
                        "'0 deg', +0.1, '-0.1 deg'); a plain integer is an index "
                        "(default: every other action)")
    p.add_argument("--segments", metavar="SEGMENTS",
                   help="DRX per segment, START-END in seconds, comma separated, e.g. "
                        "0-5,5-15,15-30; decisions with START <= t < END")
    add_json_option(p, "the report", " (schema xrlflight-explain/1)")
    p.add_argument("--out", metavar="DIR", help="write the figures (PNG) into DIR")
    add_explain_options(
        p,
        verify_help="skip the realised values (simulated rollouts from each explained state, "
        "about a second) shown beside the predicted RDX",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.flights.flight import fly
    from xrlflight.reports import explain_report as er
    from xrlflight.reports import explain_text

    # Parse everything that needs no agent first, so that typing errors show at once.
    times = er.parse_times(args.at) if args.at is not None else None
    segments = er.parse_segments(args.segments) if args.segments is not None else ()
    options = explain_options(args)
    agent = load_agent_with_hint(args.agent)
    vs = er.parse_agent_action(args.vs, agent) if args.vs is not None else None
    reference = reference_of(args, agent)
    flight = fly(agent, reference)
    if times is None:
        times = er.default_times(flight.reference)
    horizon = horizon_of(args, agent)
    verification = None
    if not args.no_verify:
        from xrlflight.flights.verify import verify_flight

        verification = verify_flight(agent, flight, **verify_options(args), horizon_s=horizon)
    report = er.explain_flight(agent, flight, times, segments=segments, vs=vs, options=options,
                               reference=reference, verification=verification,
                               horizon_s=horizon)
    if args.out:
        from xrlflight.reports.explain_figures import write_figures

        report["figures"] = [str(p) for p in write_figures(flight, report, args.out)]
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(explain_text.format_report(report))
    return 0
