"""`xrlflight truth`: the truth table of a study: flight figures beside how far each run's
explanations hold. Thin argument parsing: the work is :mod:`xrlflight.studies.truth`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from xrlflight.cli.common import add_json_option, continuations_int, profiles_int


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `truth` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "truth",
        help="a study's runs: flight figures on a suite beside the truth of their explanations",
    )
    p.add_argument("study", metavar="DIR", help="a study or sweep folder")
    p.add_argument("--suite", default="pitch-family", metavar="NAME",
                   help="the evaluation suite (default pitch-family)")
    p.add_argument("--verify-profiles", type=profiles_int, default=6, metavar="N",
                   help="verify on the suite's first N profiles (default 6)")
    p.add_argument("--continuations", type=continuations_int, default=8, metavar="K",
                   help="continuations of the expected mode (default 8)")
    p.add_argument("--horizon", default="default", metavar="SECONDS|step",
                   help="the manoeuvre horizon of the explanations judged (default: each "
                   "agent's own; 'step': the one-step comparison)")
    add_json_option(p, "the table")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.studies.truth import TruthSettings, format_table, study_truth

    settings = TruthSettings(suite=args.suite, verify_profiles=args.verify_profiles,
                             continuations=args.continuations, horizon=str(args.horizon))
    folder = Path(args.study)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such study folder")
    # No lock on the study folder: a study may still train other runs; each run's result
    # and the table are written atomically.
    table = study_truth(folder, settings, log=lambda s: None if args.json else print(s))
    print(json.dumps(table, indent=2) if args.json else format_table(table))
    return 0
