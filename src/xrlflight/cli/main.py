"""The `xrlflight` command: builds the parser from the subcommand modules and dispatches.

Each subcommand is one module of this package with ``add_parser(subparsers)`` and ``run(args)``;
the options they share are spelled once, in :mod:`xrlflight.cli.common`.
"""

from __future__ import annotations

import argparse
import contextlib
import sys

from xrlflight.cli import (
    calibrate,
    cliffworld,
    demo,
    evaluate,
    explain,
    jsbsim,
    model,
    report,
    robustness,
    study,
    train,
    truth,
    tune_pid,
    verify,
)

SINGLE_THREAD_COMMANDS = ("train", "study", "sweep", "cliffworld", "tune-pid")


class OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line, `xrlflight <cmd>: error: ...` (exit 2),
    like every other input error of the commands; its subcommands' parsers are of this class."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from xrlflight import __version__

    parser = OneLineParser(
        prog="xrlflight",
        description="Explainable RL for flight control through reward decomposition.",
    )
    parser.add_argument("--version", action="version", version=f"xrlflight {__version__}")
    parser.add_argument(
        "--threads", type=int, default=None,
        help="CPU threads for the numerical core: 1 or 0 (all cores; other values are "
        "refused). Default: 1 for training "
        "commands (small networks run fastest on one thread, one run per core), all otherwise",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    for command in (model, train, tune_pid, evaluate, explain, verify, study, cliffworld, report,
                    robustness, demo, jsbsim, truth, calibrate):
        command.add_parser(sub)
    return parser


def _set_threads(threads: int) -> None:
    """XLA's CPU thread pool: one thread is faster for these small networks (measured in
    benchmarks/train_throughput.py) and lets runs go side by side, one per core."""
    import os

    if threads == 1 and "xla_cpu_multi_thread_eigen" not in os.environ.get("XLA_FLAGS", ""):
        flags = os.environ.get("XLA_FLAGS", "")
        os.environ["XLA_FLAGS"] = (
            f"{flags} --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1".strip()
        )


def error_message(err: BaseException) -> str:
    """The text of an error for the user: ours as written; an OS error as `path: reason`."""
    if isinstance(err, OSError) and err.strerror and err.filename is not None:
        where = f"{err.filename} -> {err.filename2}" if err.filename2 is not None else err.filename
        return f"{where}: {err.strerror}"
    return str(err) or type(err).__name__


def main(argv: list[str] | None = None) -> int:
    from xrlflight.common.files import FolderInUseError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # --help, --version, or an option error (printed already)
        return exit_.code if isinstance(exit_.code, int) else 2
    threads = args.threads
    if threads is not None and threads not in (0, 1):
        print(
            f"xrlflight {args.command}: error: --threads must be 1 or 0 (all cores), got {threads}",
            file=sys.stderr,
        )
        return 2
    if threads is None:
        threads = 1 if args.command in SINGLE_THREAD_COMMANDS else 0
    _set_threads(threads)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except (ValueError, OSError, FolderInUseError) as err:
        # Errors we raise for bad input carry a message meant for the user; an OS error
        # (a folder given for a file, no permission, a full disk) names its path.
        print(f"xrlflight {args.command}: error: {error_message(err)}", file=sys.stderr)
        return 2


def _quiet_broken_pipe() -> int:
    """The reader of our output went away (`xrlflight ... | head`): stop without a message, and
    point stdout at /dev/null so that the interpreter's final flush does not complain."""
    import os

    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 141  # 128 + SIGPIPE, as a shell reports a process ended by it


if __name__ == "__main__":
    sys.exit(main())
