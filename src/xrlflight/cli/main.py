"""The `xrlflight` command: thin argument parsing that calls the library."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from xrlflight.cli import cliffworld, demo, explain, report, study, verify

DEFAULT_MODEL_OUT = Path("results/model")
SINGLE_THREAD_COMMANDS = ("train", "study", "sweep", "cliffworld")


def _cmd_model(args: argparse.Namespace) -> int:
    from xrlflight.reports import model_checks as mc

    summary = mc.model_summary()
    figures = {}
    if not args.no_figures:
        out = Path(args.out)
        figures["trim_response"] = str(
            mc.plot_response(mc.trim_response(), out / "fig6_1_trim_response.png")
        )
        figures["step_response"] = str(
            mc.plot_response(mc.step_response(), out / "fig6_2_step_response.png")
        )
    summary["figures"] = figures
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print("Cessna Citation 500 longitudinal linear model (deviations from trim, SI units)")
    print(mc.format_modes(summary))
    t = summary["trim"]
    print(
        f"trim: h = {t['h_m']:g} m, V = {t['V_m_s']:g} m/s, "
        f"alpha = theta = {t['theta_deg']:g} deg, "
        f"delta_e = {t['delta_e_deg']:g} deg, n = {t['n_g']:g} g"
    )
    for name, path in figures.items():
        print(f"figure ({name.replace('_', ' ')}): {path}")
    return 0


def _load_train_config(args):
    from xrlflight.common import config_io
    from xrlflight.runs import config as cfg_mod

    if args.config and args.preset:
        raise ValueError("give either --config or --preset, not both")
    if args.config:
        cfg = config_io.load(cfg_mod.TrainConfig, args.config)
    elif args.preset or not args.resume:
        cfg = cfg_mod.preset(args.preset or "thesis")
    else:
        cfg = None
    changes = {}
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.episodes is not None:
        changes["episodes"] = args.episodes
    if changes:
        if cfg is None:
            raise ValueError("--seed and --episodes cannot change a run being resumed")
        cfg = cfg.replace(**changes)
    return cfg


def _cmd_train(args: argparse.Namespace) -> int:
    from xrlflight.runs.training import train_run

    cfg = _load_train_config(args)
    out = args.out or args.resume
    if out is None:
        raise ValueError("give --out DIR for a new run, or --resume DIR")
    res = train_run(cfg, out, resume=bool(args.resume), overwrite=args.overwrite,
                    progress=not args.no_progress)
    print(f"trained {res.episodes} episodes ({res.env_steps:,} steps) in {res.wall_time_s:.1f} s "
          f"({res.steps_per_s:,.0f} steps/s); final moving-average reward "
          f"{res.final_moving_average:.1f}")
    print(f"run folder: {res.out_dir} (config.toml, metrics.csv, checkpoint.npz, agent.npz, "
          "learning_curve.png)")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from xrlflight.flights.evaluate import flight_metrics, format_metrics
    from xrlflight.flights.flight import fly
    from xrlflight.runs.agent_file import load_agent

    agent = load_agent(args.agent)
    flight = fly(agent, args.reference)
    metrics = flight_metrics(flight)
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print(format_metrics(metrics, f"{agent.config.agent.method} agent ({agent.path}) on "
                                      f"{flight.reference}:"))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from xrlflight import __version__

    parser = argparse.ArgumentParser(
        prog="xrlflight",
        description="Explainable RL for flight control through reward decomposition.",
    )
    parser.add_argument("--version", action="version", version=f"xrlflight {__version__}")
    parser.add_argument(
        "--threads", type=int, default=None,
        help="CPU threads for the numerical core: 1 or 0 (all cores). Default: 1 for training "
        "commands (small networks run fastest on one thread, one run per core), all otherwise",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("model", help="aircraft model checks: eigenmodes and verification figures")
    p.add_argument("--json", action="store_true", help="print the modes as JSON")
    p.add_argument("--out", default=str(DEFAULT_MODEL_OUT), help="folder for the figures")
    p.add_argument("--no-figures", action="store_true", help="skip drawing the figures")
    p.set_defaults(func=_cmd_model)

    p = sub.add_parser("train", help="train drDQN/DQN (thesis preset by default)")
    p.add_argument("--config", help="a configuration file (.toml or .json)")
    p.add_argument("--preset", help="a named configuration: thesis, thesis-dqn, "
                   "cliffworld-drdqn, cliffworld-drdsarsa (default: thesis)")
    p.add_argument("--seed", type=int, help="random seed (overrides the configuration)")
    p.add_argument("--episodes", type=int, help="number of episodes (overrides the configuration)")
    p.add_argument("--out", help="the run folder to create")
    p.add_argument("--resume", metavar="DIR", help="continue an interrupted run in DIR")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("evaluate", help="fly an agent greedily through a profile; flight metrics")
    p.add_argument("--agent", help="an exported agent (.npz or run folder; default: shipped)")
    p.add_argument("--reference", default="scenario-1",
                   help="scenario-1, scenario-2 or a profile file (default scenario-1)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(func=_cmd_evaluate)

    for command in (explain, verify, study, cliffworld, report, demo):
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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    threads = args.threads
    if threads is None:
        threads = 1 if args.command in SINGLE_THREAD_COMMANDS else 0
    _set_threads(threads)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        # Errors we raise for bad input carry a message meant for the user.
        print(f"xrlflight {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
