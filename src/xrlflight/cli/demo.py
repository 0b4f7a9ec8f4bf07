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
            "with their sentences and the DRX of the preset segments."
        ),
    )
    add_agent_option(p)
    p.add_argument(
        "--out",
        metavar="DIR",
        default="results/demo",
        help="the folder to write into (default: results/demo)",
    )
    add_no_figures_option(p)
    add_explain_options(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.common.files import folder_lock
    from xrlflight.demo import format_demo, run_demo

    options = explain_options(args)
    agent = load_agent_with_hint(args.agent)
    with folder_lock(args.out):  # a second demo writing the same folder is refused
        out = run_demo(
            agent,
            args.out,
            verify=not args.no_verify,
            figures=not args.no_figures,
            options=options,
            log=lambda s: print(s, file=sys.stderr, flush=True),
        )
    print(format_demo(out))
    return 0
