"""`xrlflight calibrate`: measure an agent's error bounds against simulation and store them.

Thin argument parsing: the measurement is :mod:`xrlflight.flights.calibration`.
"""

from __future__ import annotations

import argparse
import json

from xrlflight.cli.common import (
    agent_label,
    bounded_int,
    continuations_int,
    seed_int,
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `calibrate` subcommand to an argparse subparsers object."""
    from xrlflight.flights.calibration import MAX_PROFILES

    p = subparsers.add_parser(
        "calibrate",
        help="measure an agent's explanation error bounds on its training family (stored in "
        "its agent file: explanations within them are marked uncertain)",
    )
    p.add_argument("agent", metavar="AGENT",
                   help="the agent file (agent.npz) or its run folder, rewritten in place")
    p.add_argument("--profiles", type=bounded_int(1, MAX_PROFILES, "one verified flight each"),
                   default=8, metavar="N",
                   help="fly the first N profiles of the agent's training family (default 8)")
    p.add_argument("--continuations", type=continuations_int, default=8, metavar="K",
                   help="continuations of the expected verification (default 8)")
    p.add_argument("--alpha", type=float, default=0.02, metavar="SHARE",
                   help="the share of wrong signs allowed above a bound, over every "
                   "comparison and over those naming the type (default 0.02)")
    p.add_argument("--quantile", type=float, default=0.9, metavar="Q",
                   help="also record this quantile of the absolute errors (default 0.9)")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="draws the continuations, 0 <= seed < 2**31 (default 0)")
    p.add_argument("--json", action="store_true", help="print the bounds as JSON")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.common.files import check_writable, folder_lock
    from xrlflight.flights.calibration import calibrate_agent, measure_bounds
    from xrlflight.runs.agent_file import SHIPPED_AGENTS, agent_path, load_agent

    for name, x in (("--alpha", args.alpha), ("--quantile", args.quantile)):
        if not 0 < x < 1:
            raise ValueError(f"{name} must lie strictly between 0 and 1, got {x!r}")
    path = agent_path(args.agent)
    if str(args.agent) in SHIPPED_AGENTS and path in SHIPPED_AGENTS.values():
        raise ValueError(f"{args.agent!r} is a shipped agent: calibrate a copy or a run folder")
    agent = load_agent(path)
    # The bounds are written into the agent file after minutes of flights: a folder that
    # cannot be written, or a full disk, is refused first.
    check_writable(path, option="AGENT", need_bytes=2 * path.stat().st_size, what="agent file")
    with folder_lock(path.parent):
        bounds = measure_bounds(agent, profiles=args.profiles, continuations=args.continuations,
                                alpha=args.alpha, quantile=args.quantile, seed=args.seed)
        calibrate_agent(path, bounds)
    if args.json:
        print(json.dumps(bounds, indent=2))
        return 0
    print(f"error bounds of {agent_label(agent)}: the smallest difference above which at most "
          f"{100 * args.alpha:g} % of signs are wrong, over {len(bounds['profiles'])} "
          f"training-family flights (K = {args.continuations}; 'never': no size is enough):")
    names = bounds["q_names"]
    cell = lambda x: "never" if x is None else f"{x:.4g}"  # noqa: E731
    print(f"  {'horizon':<10}" + "".join(f"{n:>18}" for n in names) + f"{'total':>12}")
    for key, b in bounds["horizons"].items():
        print(f"  {key:<10}" + "".join(f"{cell(x):>18}" for x in b["per_type"])
              + f"{cell(b['total']):>12}")
    print(f"written to {path}")
    return 0
