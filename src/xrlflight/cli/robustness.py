"""`xrlflight robustness`: fly the agent, and the PID baseline beside it, through every
robustness case (a perturbed aircraft, no retraining) over the profiles of a suite; print the
table of what each case costs.

Thin argument parsing: the cases and the measures are :mod:`xrlflight.flights.robustness`, the
perturbations :mod:`xrlflight.envs.citation_disturbances`.
"""

from __future__ import annotations

import argparse
import sys

from xrlflight.cli.common import (
    add_agent_option,
    add_hidden_alias,
    add_json_option,
    add_no_progress_option,
    agent_label,
    agent_name,
    profiles_int,
    strict_json,
)

DEFAULT_CASES = "robustness"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `robustness` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "robustness",
        help="fly the agent and the PID through perturbed aircraft (elevator, derivatives, "
        "sensor noise, gusts); what each case costs",
    )
    add_agent_option(p)
    p.add_argument(
        "--cases", default=DEFAULT_CASES, metavar="NAME",
        help=f"a case file: {DEFAULT_CASES} (shipped: perturbed aircraft, sensors, gusts), "
        "turbulence (shipped: light, moderate and severe Dryden turbulence) or the path of "
        "one (.toml)",
    )
    p.add_argument(
        "--only", metavar="CASE[,CASE]",
        help="fly only these cases (comma-separated; the baseline is always flown)",
    )
    p.add_argument(
        "--suite", metavar="NAME",
        help="the evaluation suite whose profiles are flown (default: the case file's)",
    )
    p.add_argument(
        "--profiles", type=profiles_int, metavar="N",
        help="fly only the first N profiles of the suite (for speed)",
    )
    p.add_argument("--no-pid", action="store_true", help="fly the agent only")
    p.add_argument(
        "--gains", dest="pid_gains", metavar="FILE",
        help="the PID's gains file (.toml, written by xrlflight tune-pid; default: the shipped "
        "gains)",
    )
    add_hidden_alias(p, "--pid-gains", dest="pid_gains", metavar="FILE")
    add_json_option(p, "everything (every case, controller and profile)")
    p.add_argument(
        "--out", metavar="FILE",
        help="also write everything as JSON to FILE (atomically); nothing is written without it",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    add_no_progress_option(p, "lines on stderr")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    import contextlib
    from pathlib import Path

    from xrlflight.common.files import check_new_file, folder_lock

    if args.out is not None:
        check_new_file(args.out, option="--out", suffixes=(".json",), overwrite=args.overwrite,
                       what="JSON file")
    # The folder of --out is held from the start: a second writer is refused before the work.
    with folder_lock(Path(args.out).parent) if args.out else contextlib.nullcontext():
        if args.out is not None:
            check_new_file(args.out, option="--out", suffixes=(".json",),
                           overwrite=args.overwrite, what="JSON file")
        return _run(args)


def _only(text: str | None) -> list[str] | None:
    """--only CASE[,CASE]: the names, each given (an empty one is refused, not read as all)."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise ValueError(f"--only wants case names separated by commas, got {text!r}")
    return names


def _run(args: argparse.Namespace) -> int:
    from xrlflight.common.files import write_text_atomic
    from xrlflight.flights import robustness as rb
    from xrlflight.flights.suites import load_suite
    from xrlflight.runs.agent_file import load_agent

    case_set = rb.load_case_set(args.cases)
    case_set = case_set.select(_only(args.only))
    suite = load_suite(args.suite or case_set.suite)
    profiles = list(suite.profiles[: args.profiles])
    agent = load_agent(args.agent)
    controllers = [rb.agent_controller()]
    if not args.no_pid:
        gains = None
        if args.pid_gains is not None:
            from xrlflight.controllers.pid import load_gains

            gains = load_gains(args.pid_gains)
        controllers.append(rb.pid_controller(gains))

    def progress(text: str) -> None:
        if not args.no_progress:
            print(f"[robustness] {text}", file=sys.stderr, flush=True)

    result = rb.evaluate_robustness(agent, case_set, profiles, controllers, progress)
    result = {"agent": agent_name(agent), "suite": suite.name, **result}
    text = strict_json(result)
    if args.out is not None:
        write_text_atomic(args.out, text + "\n")
    if args.json:
        print(text)
        return 0
    names = " and ".join(c.name for c in controllers)
    print(f"robustness ({case_set.name}): {names}; agent: {agent_label(agent)}; suite "
          f"{suite.name}, {len(profiles)} profiles; cost against {case_set.baseline}")
    print(rb.format_table(result))
    if args.out is not None:
        print(f"written: {args.out}")
    return 0
