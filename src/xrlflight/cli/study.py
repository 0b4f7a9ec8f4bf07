"""`xrlflight study` and `xrlflight sweep`: many resumable training runs, aggregated.

Thin argument parsing: the plan is :mod:`xrlflight.studies.plan`, the runner
:mod:`xrlflight.studies.study`, the results :mod:`xrlflight.studies.summary`. docs/studies.md
is the manual.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from xrlflight.cli.common import episodes_int, seed_int, workers_int

DEFAULT_METHODS = "drdqn,dqn"


def _common(p: argparse.ArgumentParser, default_preset: str) -> None:
    p.add_argument("--config", metavar="FILE", help="base configuration (.toml or .json)")
    p.add_argument(
        "--preset",
        metavar="NAME",
        help=f"a named base configuration (default {default_preset}; with neither, "
        "a study folder that exists keeps its own)",
    )
    p.add_argument(
        "--seeds",
        default=None,
        metavar="N|LIST",
        help="number of seeds (0..N-1, see --first-seed) or a list like 0,3,7 (default 5)",
    )
    p.add_argument("--first-seed", type=seed_int, default=0, help="first seed for --seeds N")
    p.add_argument("--episodes", type=episodes_int,
                   help="episodes per run (overrides the configuration)")
    p.add_argument("--out", metavar="DIR", help="the study folder (required)")
    p.add_argument(
        "--workers",
        type=workers_int,
        metavar="N",
        help="processes at once (default: one per core this process may use); "
        "with --ray ADDRESS of a cluster: most tasks in flight",
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run on Ray: 'local' starts one for this command, 'auto' or HOST:PORT "
        "joins a running cluster (pip install 'xrlflight[ray]')",
    )
    p.add_argument(
        "--vectorize",
        type=workers_int,
        default=1,
        metavar="K",
        help="train up to K seeds of a group in one process as one vmapped program, "
        "K >= 1 (default 1; see docs/studies.md for when it pays)",
    )
    p.add_argument(
        "--summary-only",
        action="store_true",
        help="train nothing: redo the aggregate, summary and figures from the runs",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument(
        "--machines",
        default="1,2,5,10,25",
        metavar="LIST",
        help="machine counts for the projection of the thesis's 25-seed, "
        "7000-episode study (default 1,2,5,10,25)",
    )
    p.add_argument("--json", action="store_true", help="print summary.json at the end")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "study",
        help="train every (method, seed) pair, resumably, and aggregate (thesis Fig. 18)",
        description=(
            "Train every (method, seed) pair as a resumable run in DIR/runs, as many at once as "
            "there are cores (or on Ray), then write the aggregate (mean and sigma per episode), "
            "summary.json/summary.md (training time per method, the drDQN/DQN ratio, the "
            "projection of the thesis's 25-seed study) and the figures. Rerunning skips "
            "finished pairs and resumes broken ones."
        ),
    )
    _common(p, "thesis")
    p.add_argument(
        "--methods", default=None, help=f"comma-separated methods (default {DEFAULT_METHODS})"
    )
    p.add_argument(
        "--project",
        metavar="METHOD=SEC,...",
        help="print only the projection from given seconds per episode, e.g. "
        "drdqn=0.45,dqn=0.16 (with --workers slots per machine); trains nothing",
    )
    p.set_defaults(func=run_study_cmd, kind="study")

    s = subparsers.add_parser(
        "sweep",
        help="one parameter at a time over values x seeds (thesis Figs. 5.1-5.12)",
        description=(
            "The one-parameter-at-a-time protocol of the thesis's tuning (SPEC section 7): "
            "every value of each --param on the base configuration, every other setting at "
            "its base value, every seed; the same runner, folders and results as `study`."
        ),
    )
    _common(s, "thesis-dqn")
    s.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="a dotted setting and its values, e.g. agent.learning_rate=5e-4,1e-4 "
        "or agent.hidden=128x128,128x128x128 (repeat for more parameters, each "
        "swept on its own)",
    )
    s.set_defaults(func=run_study_cmd, kind="sweep")
    return p


def _base_config(args, kind: str):
    from xrlflight.common import config_io
    from xrlflight.runs import config as cfg_mod

    if args.config and args.preset:
        raise ValueError("give either --config or --preset, not both")
    if args.config:
        cfg = config_io.load(cfg_mod.TrainConfig, args.config)
    else:
        cfg = cfg_mod.preset(args.preset or ("thesis" if kind == "study" else "thesis-dqn"))
    if args.episodes is not None:
        cfg = cfg.replace(episodes=args.episodes)
    return cfg


def _plan(args):
    from xrlflight.common import config_io
    from xrlflight.studies import plan as plans

    out = Path(args.out)
    saved = plans.load_plan(out)[0] if (out / plans.STUDY_FILE).is_file() else None
    if saved is not None and saved.kind != args.kind:
        raise ValueError(f"{out} holds a {saved.kind}, not a {args.kind}")
    reuse = saved is not None and not (args.config or args.preset)
    if args.summary_only:
        if saved is None:
            raise FileNotFoundError(f"no study in {out}: no {plans.STUDY_FILE}")
        return saved
    if reuse:  # the folder's own base configuration (an --episodes given must agree)
        base = plans.train_config(saved.base)
        if args.episodes is not None:
            base = base.replace(episodes=args.episodes)
    else:
        base = _base_config(args, args.kind)
    if args.seeds is not None:
        seeds = plans.parse_seeds(args.seeds, args.first_seed)
    elif saved is not None:
        seeds = saved.seeds
    else:
        seeds = plans.parse_seeds(5, args.first_seed)
    if args.kind == "study":
        if args.methods is not None:
            methods = [m.strip() for m in args.methods.split(",")]
            if not all(methods):
                raise config_io.ConfigError(
                    f"--methods wants method names separated by commas, like "
                    f"{DEFAULT_METHODS}; got {args.methods!r}")
        elif saved is not None:
            methods = [g.method for g in saved.groups]
        else:
            methods = DEFAULT_METHODS.split(",")
        plan = plans.study_plan(base, methods, seeds)
    else:
        if args.param:
            params = [plans.parse_param(p) for p in args.param]
        elif saved is not None:
            params = [(n, list(v)) for n, v in saved.params]
        else:
            raise config_io.ConfigError("give at least one --param NAME=V1,V2,...")
        plan = plans.sweep_plan(base, params, seeds)
    if saved is not None:
        plans.check_same_study(saved, plan)
    return plan


# The projection's machine counts (each with up to MAX_WORKERS slots).
MAX_MACHINES = 1000


def _machines(text: str) -> list[int]:
    try:
        ms = [int(m) for m in text.split(",") if m.strip()]
    except ValueError:
        raise ValueError(f"--machines wants a list of integers, got {text!r}") from None
    if not ms or any(m < 1 for m in ms):
        raise ValueError(f"--machines wants positive integers, got {text!r}")
    if max(ms) > MAX_MACHINES:
        raise ValueError(f"--machines {text}: at most {MAX_MACHINES} machines (each adds "
                         f"--workers slots to the projection), got {max(ms)}")
    return ms


def _project(text: str) -> dict[str, float]:
    """--project METHOD=SECONDS,...: positive, finite seconds per episode, each method once."""
    per: dict[str, float] = {}
    for item in text.split(","):
        name, _, sec = item.partition("=")
        name = name.strip()
        try:
            value = float(sec)
        except ValueError:
            raise ValueError(f"--project wants METHOD=SECONDS,..., got {item!r}") from None
        if not name:
            raise ValueError(f"--project wants METHOD=SECONDS,..., got {item!r}")
        if not 0 < value < float("inf"):
            raise ValueError(
                f"--project {name}: seconds per episode must be a positive number, got {sec!r}"
            )
        if name in per:
            raise ValueError(f"--project names {name} twice")
        per[name] = value
    return per


def _print_projection(p: dict) -> None:
    from xrlflight.studies.summary import projection_markdown

    print(projection_markdown(p))


def run_study_cmd(args: argparse.Namespace) -> int:
    from xrlflight.studies import plan as plans
    from xrlflight.studies import runners, study
    from xrlflight.studies import summary as study_summary

    machines = _machines(args.machines)
    if getattr(args, "project", None):
        per = _project(args.project)
        p = study.projection_only(
            per, slots_per_machine=args.workers or len(runners.available_cpus()), machines=machines
        )
        print(json.dumps(p, indent=2) if args.json else "", end="")
        if not args.json:
            _print_projection(p)
        return 0

    if not args.out:
        raise ValueError("give --out DIR, the study folder")
    plan = _plan(args)
    out = Path(args.out)
    if args.summary_only:
        info = plans.load_plan(out)[1]
        summary = study_summary.write_results(
            plan,
            out.resolve(),
            [],
            figures=not args.no_figures,
            machines=machines,
            workers=args.workers or int(info.get("workers", 1)),
            log=lambda s: print(s, file=sys.stderr),
        )
        failed = []
    else:
        res = study.run_study(
            plan,
            out,
            workers=args.workers,
            ray_address=args.ray,
            vectorize=args.vectorize,
            figures=not args.no_figures,
            machines=machines,
        )
        summary, failed = res.summary, res.failed
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print((out / study_summary.SUMMARY_MD).read_text())
        print(f"study folder: {out} (summary.md, summary.json, aggregate/, figures/, runs/)")
    if failed:
        print(
            f"{len(failed)} pair(s) failed; fix the cause and run the same command again "
            "(finished pairs are kept)",
            file=sys.stderr,
        )
        return 1
    return 0
