"""`xrlflight demo`: the main job. The shipped agent through both scenarios, explained.

Thin argument parsing: the work is :func:`xrlflight.demo.run_demo`.
docs/viewer.md describes what it writes.
"""

from __future__ import annotations

import argparse
import sys

from xrlflight.cli.common import (
    add_agent_option,
    add_explain_options,
    add_no_figures_option,
    explain_options,
    horizon_of,
    load_agent_with_hint,
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `demo` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "demo",
        help="fly the shipped agent through both scenarios; write reports and figures, print "
        "the key decisions",
        description=(
            "Fly the agent (default: the shipped one) through scenario-1 and scenario-2, write "
            "for each an HTML report of every decision, the explain report of the thesis's "
            "instants and preset segments (JSON) and its figures, and print the key decisions "
            "with their sentences and the DRX of the preset segments. --aircraft jsbsim flies "
            "the agent's task moved to the nonlinear JSBSim T-37 instead (docs/jsbsim.md)."
        ),
    )
    add_agent_option(p)
    p.add_argument(
        "--aircraft",
        metavar="NAME",
        default="own",
        help="what to fly the agent on: own (its own environment, default), jsbsim (its task "
        "on the nonlinear JSBSim T-37; the explanations are not verified unless "
        "--verify-mode realised is given: minutes per scenario), jsbsim-linear (the T-37 "
        "linearised at its trim; realised verification). The moved agent is written into "
        "the output folder as agent.npz",
    )
    p.add_argument(
        "--env",
        metavar="NAME",
        default=None,
        help="fly an agent of another environment instead: lunar-lander (Lunar Lander with "
        "eight reward types, docs/foreign-envs.md; default agent: the shipped lunar-lander "
        "one, or --agent) flies episodes of seeds training never drew, with the lander's track "
        "in the report",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="the folder to write into (default: results/demo; results/demo-AIRCRAFT with "
        "--aircraft)",
    )
    add_no_figures_option(p)
    add_explain_options(p)
    # No mode given: the aircraft's default (expected on its own, realised or none on JSBSim).
    p.set_defaults(func=run, verify_mode=None)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.common.files import folder_lock
    from xrlflight.demo import default_out, demo_verification, format_demo, run_demo

    options = explain_options(args)
    # bad combinations (an expected mode on JSBSim) are refused before anything is loaded
    demo_verification(args.aircraft, not args.no_verify, args.verify_mode)
    agent = load_agent_with_hint(args.agent if args.agent or not args.env else args.env)
    if args.env is not None and agent.config.env != args.env:
        raise ValueError(f"--env {args.env}: the agent given flies {agent.config.env}; give an "
                         f"agent trained on {args.env} with --agent")
    horizon = horizon_of(args, agent)  # the agent's default unless --horizon names one
    out_dir = default_out(args.aircraft) if args.out is None else args.out
    if args.env is not None and args.out is None:
        out_dir = default_out().with_name(f"demo-{args.env}")
    with folder_lock(out_dir):  # a second demo writing the same folder is refused
        out = run_demo(
            agent,
            out_dir,
            aircraft=args.aircraft,
            verify=not args.no_verify,
            verify_mode=args.verify_mode,
            continuations=args.continuations,
            figures=not args.no_figures,
            options=options,
            log=lambda s: print(s, file=sys.stderr, flush=True),
            horizon_s=horizon,
        )
    print(format_demo(out))
    return 0
