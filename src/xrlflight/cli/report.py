"""`xrlflight report`: one self-contained HTML page explaining every decision of a flight.

Thin argument parsing: the page is built by :mod:`xrlflight.viewer.report`, from the same
report as `xrlflight explain` (whose options it shares, from :mod:`xrlflight.cli.common`).
docs/viewer.md is the manual.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from xrlflight.cli.common import (
    add_agent_option,
    add_explain_options,
    add_reference_option,
    explain_options,
    horizon_of,
    load_agent_with_hint,
    reference_of,
)

DEFAULT_REFERENCE = "scenario-2"


def default_out(reference_name: str) -> Path:
    """results/report-<reference>.html."""
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in reference_name)
    return Path("results") / f"report-{safe}.html"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `report` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "report",
        help="write a self-contained HTML report that explains every decision of a flight",
        description=(
            "Fly the agent greedily through a reference and write one HTML file (no server, "
            "no network) with the time history, a time cursor over all decisions (action, "
            "Q-value bars, RDX against each alternative with the equal-reward alarm, MSX+ and "
            "MSX-, the sentence, verified values), and DRX over preset or selected segments. "
            "The page carries every horizon the agent has (its learned manoeuvre horizons and "
            "the one-step comparison) and opens on --horizon; a selector switches them."
        ),
    )
    add_agent_option(p)
    add_reference_option(p, DEFAULT_REFERENCE)
    p.add_argument(
        "--out",
        metavar="FILE",
        help="the HTML file to write (default: results/report-<reference>.html)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument(
        "--at",
        metavar="TIMES",
        help="instants to mark, comma-separated seconds (default for the built-in "
        "scenarios: the thesis's, 2.5,4.2,12 and 18.6,20.6)",
    )
    p.add_argument(
        "--segments",
        metavar="SEGMENTS",
        help="preset DRX segments, START-END in seconds, comma separated (default "
        "for the built-in scenarios: see docs/viewer.md)",
    )
    add_explain_options(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.common.files import check_new_file, folder_lock
    from xrlflight.flights.flight import fly
    from xrlflight.reports import explain_report as er
    from xrlflight.viewer import write_report

    times = er.parse_times(args.at) if args.at is not None else None
    segments = er.parse_segments(args.segments) if args.segments is not None else None
    options = explain_options(args)
    if args.out and Path(args.out).is_dir():
        raise IsADirectoryError(f"--out {args.out} is a folder; give the HTML file to write")
    if args.out:
        check_new_file(args.out, option="--out", overwrite=args.overwrite, what="HTML file")
    # The folder it writes into is held from the start: a second writer is refused at once.
    with folder_lock(Path(args.out).parent if args.out else default_out("x").parent):
        agent = load_agent_with_hint(args.agent)
        horizon = horizon_of(args, agent)  # checked before the flight
        reference = reference_of(args, agent)
        flight = fly(agent, reference)
        out = Path(args.out) if args.out else default_out(flight.reference)
        # again under the lock (and the default's name is known now), before the verification
        check_new_file(out, option="--out", overwrite=args.overwrite, what="HTML file")
        for t in times or ():
            try:
                flight.step_at(t)
            except ValueError as err:
                raise ValueError(f"--at {t:g}: {err}") from None
        if segments is not None:
            for a, b in segments:
                er.segment_steps(flight, a, b)  # the command's error message for a bad segment
        res = write_report(
            agent,
            reference,
            out,
            flight=flight,
            instants_s=times,
            segments=segments,
            options=options,
            verify=not args.no_verify,
            verify_mode=args.verify_mode,
            continuations=args.continuations,
            horizon_s=horizon,
            log=lambda s: print(s, file=sys.stderr, flush=True),
        )
    d = res.data
    check = (
        f"verified values ({d['verify_target']}) contradict {res.n_contradicted} of "
        f"{d['n_comparisons']} explanations"
        + (f" at {d['horizon']['name']}" if len(d["horizons"]) > 1 else "")
        if res.verified
        else "verified values not computed (--no-verify)"
    )
    names = [h["name"] for h in d["horizons"]]
    horizons = (f"horizon {d['horizon']['name']}" if len(names) == 1 else
                f"horizons {', '.join(names)}, opening on {d['horizon']['name']}")
    print(
        f"report: {res.path} ({res.n_bytes / 1e6:.2f} MB; {d['reference']['name']}, "
        f"{d['n_decisions']} decisions; {horizons}; {check})"
    )
    return 0
