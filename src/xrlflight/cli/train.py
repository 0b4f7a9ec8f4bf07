"""`xrlflight train`: one training run of any agent type (agents/types.py), resumable.

Thin argument parsing: the run is :func:`xrlflight.runs.training.train_run`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from xrlflight.cli.common import add_no_progress_option, episodes_int, seed_int


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `train` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("train", help="train an agent: drDQN, DQN, drDSARSA, DSARSA or "
                               "SAC-D (the thesis preset by default)")
    p.add_argument("--config", metavar="FILE", help="a configuration file (.toml or .json)")
    p.add_argument("--preset", metavar="NAME", help="a named configuration, e.g. thesis (the "
                   "default), autopilot, jsbsim-autopilot, jsbsim-linear-autopilot, "
                   "cliffworld-drdqn (the README lists them; an unknown name lists all)")
    p.add_argument("--env", metavar="NAME", help="train on this environment instead, with its "
                   "default settings and the agent of the preset or configuration: a registered "
                   "name, gymnasium:ID, mo-gymnasium:ID or package.module:Class "
                   "(docs/foreign-envs.md)")
    p.add_argument("--seed", type=seed_int, help="random seed, 0 <= seed < 2**31 (overrides the "
                   "configuration)")
    p.add_argument("--episodes", type=episodes_int,
                   help="number of episodes (overrides the configuration)")
    p.add_argument("--out", metavar="DIR", help="the run folder to create")
    p.add_argument(
        "--resume", metavar="DIR",
        help="continue an interrupted run in DIR (with --episodes N: extend it to N episodes)",
    )
    p.add_argument("--init-from", metavar="AGENT", help="start from this agent's weights (a "
                   "shipped agent's name, an agent file or its run folder) instead of random "
                   "ones: fine-tuning, e.g. a linearised aircraft's agent on the nonlinear one")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run in --out "
                   "(only the run's own files are removed, never other files)")
    add_no_progress_option(p, "bar")
    p.set_defaults(func=run)
    return p


def load_train_config(args: argparse.Namespace):
    """The TrainConfig given by --config/--preset, --seed and --episodes (None: resume's own)."""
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
    if getattr(args, "env", None):
        if cfg is None:
            raise ValueError("--env starts a new run; a resumed run keeps its environment")
        changes |= {"env": args.env, "env_config": None}
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.episodes is not None:
        changes["episodes"] = args.episodes
    if getattr(args, "init_from", None):
        if args.resume:
            raise ValueError("--init-from starts a new run; a resumed run keeps its own start")
        # A path is stored absolute: a resume from another folder reads the same file.
        given = Path(args.init_from)
        changes["init_agent"] = str(given.resolve()) if given.exists() else args.init_from
        changes["init_agent_sha256"] = ""
    if changes:
        if cfg is None:
            if set(changes) == {"episodes"}:
                return None  # --resume DIR --episodes N extends the run (see `run`)
            raise ValueError("--seed cannot change a run being resumed")
        cfg = cfg.replace(**changes)
    if args.preset in cfg_mod.PRESETS_NEEDING_INIT and cfg is not None and not cfg.init_agent:
        raise ValueError(f"the {args.preset} preset continues a trained agent: give its weights "
                         "with --init-from AGENT (e.g. a jsbsim-linear-autopilot run folder)")
    return cfg


def run(args: argparse.Namespace) -> int:
    from xrlflight.runs.training import train_run

    if args.out and args.resume:
        raise ValueError(
            f"give --out DIR for a new run or --resume DIR to continue one, not both "
            f"(--out {args.out}, --resume {args.resume})"
        )
    if args.resume and args.overwrite:
        raise ValueError("--overwrite replaces a run and --resume continues one: give one of them")
    out = args.out or args.resume
    if out is None:
        raise ValueError("give --out DIR for a new run, or --resume DIR")
    cfg = load_train_config(args)
    extend = args.episodes if args.resume and cfg is None else None
    res = train_run(cfg, out, resume=bool(args.resume), overwrite=args.overwrite,
                    progress=not args.no_progress, extend_to_episodes=extend)
    print(f"trained {res.episodes} episodes ({res.env_steps:,} steps) in {res.wall_time_s:.1f} s "
          f"({res.steps_per_s:,.0f} steps/s); final moving-average reward "
          f"{res.final_moving_average:.1f}")
    print(f"run folder: {res.out_dir} (config.toml, metrics.csv, checkpoint.npz, agent.npz, "
          "learning_curve.png)")
    return 0
