"""`xrlflight tune-pid`: tune the PID baseline on training profiles and write its gains file.

Thin argument parsing: the procedure is :func:`xrlflight.controllers.pid_tuning.tune`, the file
:func:`xrlflight.controllers.pid.save_gains`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from xrlflight.cli.common import add_no_progress_option, bounded_int, rows_int

DEFAULT_PRESET = "autopilot"
DEFAULT_PROFILES = 64
DEFAULT_TOP = 5


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `tune-pid` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "tune-pid",
        help="tune the PID baseline (grid, then compass search) on training profiles; "
        "write its gains file",
    )
    p.add_argument("--config", metavar="FILE", help="a training configuration (.toml or .json) "
                   "whose environment and reference profiles the PID is tuned on")
    p.add_argument("--preset", metavar="NAME", help="a named training configuration instead "
                   f"(default: {DEFAULT_PRESET}, the random reference family)")
    p.add_argument("--profiles", type=bounded_int(1), default=DEFAULT_PROFILES, metavar="N",
                   help="tune on the first N profiles of the configuration's reference "
                   f"(default: {DEFAULT_PROFILES})")
    p.add_argument("--out", metavar="FILE", default="pid.toml",
                   help="the gains file to write (.toml; default: pid.toml)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--top", type=rows_int, default=DEFAULT_TOP, metavar="K",
                   help=f"print the grid's best K rows (default: {DEFAULT_TOP})")
    add_no_progress_option(p, "lines")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight import __version__
    from xrlflight.common import config_io
    from xrlflight.common.files import check_new_file
    from xrlflight.controllers import pid_tuning
    from xrlflight.controllers.pid import save_gains
    from xrlflight.envs import registry
    from xrlflight.runs import config as cfg_mod

    # Every check of --out before the tuning (minutes): a folder, a suffix, an existing file.
    out = check_new_file(args.out, option="--out", suffixes=(".toml",), overwrite=args.overwrite,
                         what="gains file")
    if args.config and args.preset:
        raise ValueError("give either --config or --preset, not both")
    if args.config:
        cfg = config_io.load(cfg_mod.TrainConfig, args.config)
        source = f"--config {Path(args.config).name}"
    else:
        cfg = cfg_mod.preset(args.preset or DEFAULT_PRESET)
        source = f"--preset {args.preset or DEFAULT_PRESET}"

    started = time.perf_counter()
    envs, names = pid_tuning.training_envs(cfg.env, cfg.env_config, args.profiles)
    progress = None if args.no_progress else (lambda line: print(line, file=sys.stderr))
    cost, start = pid_tuning.for_spec(envs[0].spec)  # about this aircraft's own limits
    result = pid_tuning.tune(pid_tuning.make_scorer(envs, cost), start=start, progress=progress)
    seconds = time.perf_counter() - started

    reference = getattr(cfg.env_config, registry.entry(cfg.env).reference_field)
    header = pid_tuning.gains_header(
        result, command=f"xrlflight tune-pid {source} --profiles {args.profiles}",
        version=__version__, seconds=seconds, profiles=names,
        reference=f"{cfg.env} reference {reference!r}", cost=cost,
    )
    save_gains(out, result.gains, header)
    print(pid_tuning.format_result(result, args.top))
    plural = "s" if len(names) != 1 else ""
    print(f"tuned on {len(names)} profile{plural} in {seconds:.1f} s; gains written to {out}")
    return 0

