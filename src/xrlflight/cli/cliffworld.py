"""`xrlflight cliffworld`: the thesis's CliffWorld study (drDQN and drDSARSA, 5 runs).

Thin argument parsing: the study is :func:`xrlflight.cliffworld_study.study.run_study`;
docs/cliffworld-study.md is the manual.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from xrlflight.cli.common import (
    add_hidden_alias,
    add_json_option,
    add_no_figures_option,
    add_no_progress_option,
    episodes_int,
    runs_int,
    seed_int,
)

DEFAULT_OUT = Path("results/cliffworld")
UNDERTRAINED_DEFAULT = 250


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `cliffworld` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "cliffworld",
        help="the CliffWorld study: drDQN and drDSARSA, learning curves, policy, explanations",
        description=(
            "Train drDQN and drDSARSA on CliffWorld with the thesis protocol (2000 episodes, "
            "a greedy evaluation of 50 episodes every 25, several runs with seeds shared "
            "between the methods), compare with the exact values and write the figures "
            "(training score, loss, evaluation score, policy grid, explanations at (0,0), "
            "(1,1), (1,2), (0,2) for the trained and an under-trained drDQN) and "
            "summary.json into --out."
        ),
    )
    p.add_argument("--runs", type=runs_int, default=5, metavar="N",
                   help="runs per method (default 5)")
    p.add_argument(
        "--out",
        default=str(DEFAULT_OUT),
        metavar="DIR",
        help=f"folder for summary.json, curves.csv and the figures (default {DEFAULT_OUT})",
    )
    add_json_option(
        p, "the headline results", " (the full summary is written to DIR/summary.json)"
    )
    p.add_argument(
        "--episodes",
        type=episodes_int,
        default=2000,
        help="training episodes per run, a multiple of 25 (default 2000)",
    )
    p.add_argument(
        "--seed",
        type=seed_int,
        default=0,
        help="base seed: run r uses seed + r for both methods; 0 <= seed + r < 2**31 "
        "(default 0)",
    )
    p.add_argument(
        "--undertrained-episode",
        type=episodes_int,
        default=None,
        metavar="N",
        help="the under-trained agent is the one after N episodes, a multiple of 25 and at "
        f"most --episodes (default {UNDERTRAINED_DEFAULT}, or --episodes when that is fewer)",
    )
    p.add_argument(
        "--methods",
        default="drdqn,drdsarsa",
        help="comma-separated methods (default drdqn,drdsarsa)",
    )
    add_no_figures_option(p)
    p.add_argument(
        "--vectorize",
        action="store_true",
        help="train the runs together with jax.vmap (measured much slower on CPU)",
    )
    add_hidden_alias(p, "--vectorise", dest="vectorize", action="store_true")
    add_no_progress_option(p, "lines on stderr")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.cliffworld_study.analysis import format_summary, json_report
    from xrlflight.cliffworld_study.protocol import StudyConfig
    from xrlflight.cliffworld_study.study import run_study

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    undertrained = args.undertrained_episode
    if undertrained is None:  # the documented default; a value given is never changed
        undertrained = min(UNDERTRAINED_DEFAULT, args.episodes)
    elif undertrained > args.episodes:
        raise ValueError(
            f"--undertrained-episode ({undertrained}) must not exceed --episodes "
            f"({args.episodes}): the under-trained agent is one seen during training"
        )
    cfg = StudyConfig(
        runs=args.runs,
        episodes=args.episodes,
        seed=args.seed,
        undertrained_episode=undertrained,
        methods=methods,
        vectorise=args.vectorize,
    )
    quiet = args.no_progress
    log = (lambda s: None) if quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    summary = run_study(cfg, args.out, figures=not args.no_figures, log=log)
    if args.json:
        print(json.dumps(json_report(summary), indent=1))
        return 0
    print(format_summary(summary))
    print(f"written to {args.out}: {', '.join(summary.get('files', []))}")
    return 0
