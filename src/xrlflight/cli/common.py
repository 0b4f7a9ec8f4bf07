"""What the subcommands share: each option spelled, shown and explained the same way everywhere,
and the helpers behind the explanation options. No subcommand imports another; they all
import this module.
"""

from __future__ import annotations

import argparse
import dataclasses

AGENT_HELP = (
    "a shipped agent (activity, the default: the autopilot weighing its elevator activity, "
    "with learned manoeuvre values; manoeuvres: the first autopilot with learned manoeuvre "
    "values; autopilot: that policy, one-step explanations only; thesis: the thesis's agent; "
    "t37-linear and t37: the autopilot on JSBSim's T-37, linearised and nonlinear; "
    "c172p-linear: the autopilot on JSBSim's Cessna 172, linearised; sacd: SAC-D with a "
    "continuous elevator, with manoeuvre values; lunar-lander: drDQN on "
    "Lunar Lander's eight reward types), an "
    "exported agent file (agent.npz) or its run folder"
)


def add_hidden_alias(p: argparse.ArgumentParser, old: str, *, dest: str, **kwargs) -> None:
    """Accept an old spelling of an option without showing it in --help.

    `dest` and `kwargs` must be those of the option it stands for (so both fill one field).
    """
    p.add_argument(old, dest=dest, help=argparse.SUPPRESS, **kwargs)


def add_agent_option(p: argparse.ArgumentParser) -> None:
    """--agent NAME|PATH: a shipped agent, an exported agent or its run folder (None: the
    default shipped agent)."""
    p.add_argument("--agent", metavar="NAME|PATH", help=AGENT_HELP)


def add_reference_option(p: argparse.ArgumentParser, default: str) -> None:
    """--reference REF: a built-in scenario or a profile file (resolve it with reference_of)."""
    p.add_argument(
        "--reference",
        default=None,
        metavar="REF",
        help=f"scenario-1, scenario-2 or a profile file (.csv) (default: {default}, for an "
        "agent whose environment flies reference profiles)",
    )
    p.set_defaults(reference_default=default)


def reference_of(args: argparse.Namespace, agent):
    """The reference to fly: --reference as given; otherwise the command's default where the
    agent's environment flies reference profiles (its spec says so), and None where not."""
    if args.reference is not None:
        return args.reference
    return args.reference_default if agent.spec.references else None


def add_json_option(p: argparse.ArgumentParser, what: str, detail: str = "") -> None:
    """--json: print `what` as JSON instead of text (`detail`: appended to the help)."""
    p.add_argument("--json", action="store_true", help=f"print {what} as JSON{detail}")


def add_no_figures_option(p: argparse.ArgumentParser) -> None:
    """--no-figures: draw no PNG figures."""
    p.add_argument("--no-figures", action="store_true", help="skip drawing the figures (PNG)")


def add_no_progress_option(p: argparse.ArgumentParser, what: str) -> None:
    """--no-progress (also accepted: --quiet): show no progress (`what` says which)."""
    p.add_argument("--no-progress", action="store_true", help=f"no progress {what}")
    add_hidden_alias(p, "--quiet", dest="no_progress", action="store_true")


def add_thesis_switches(p: argparse.ArgumentParser) -> None:
    """--no-alarm and --no-boundary-rule: switch off the two thesis modifications."""
    p.add_argument(
        "--no-alarm",
        action="store_true",
        help="switch off the equal-reward alarm (thesis modification 1)",
    )
    p.add_argument(
        "--no-boundary-rule",
        action="store_true",
        help="switch off the 3 %% MSX boundary rule (thesis modification 2)",
    )


VERIFY_EVERY_DECISION_HELP = (
    "skip the realised values (a simulation of every decision and action; a few seconds)"
)


def add_explain_options(
    p: argparse.ArgumentParser, *, verify_help: str = VERIFY_EVERY_DECISION_HELP
) -> None:
    """The explanation options of `explain`, `report` and `demo` (read by explain_options):
    the thesis switches, their tolerances and --no-verify (`verify_help` says what it skips)."""
    add_thesis_switches(p)
    p.add_argument(
        "--alarm-tol",
        type=float,
        default=None,
        metavar="FRACTION",
        help="the alarm's relative tolerance (default 0.01: 1 %% of the comparison's size)",
    )
    p.add_argument(
        "--boundary-tol",
        type=float,
        default=None,
        metavar="FRACTION",
        help="the boundary rule's tolerance (default 0.03: 3 %% of sum MSX+)",
    )
    p.add_argument("--no-verify", action="store_true", help=verify_help)
    p.add_argument(
        "--verify-mode", choices=("expected", "realised"), default="expected",
        help="what the verdicts compare with: expected values over continuations of the "
        "reference the agent could not tell apart (default), or this flight's realised values",
    )
    p.add_argument(
        "--continuations", type=continuations_int, default=16, metavar="K",
        help="continuations of the expected verification (default 16)",
    )
    add_horizon_option(p)


def bounded_int(low: int, high: int | None = None, why: str = ""):
    """argparse type: a whole number in [low, high]; its error gives the text as typed and, for
    the upper bound, `why` (what the bound protects)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {text}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(
                f"must be at most {high}{f' ({why})' if why else ''}, got {text}")
        return value

    parse.__name__ = "int"  # argparse names the type in its messages
    return parse


# Every size-like option of every command takes one of the types below (argparse checks it
# before any work): a typing slip such as --runs 100000000 is refused at once instead of
# filling the memory or running for days. Each bound says what it protects.
positive_int = bounded_int(1)
# Every continuation is a rollout of each decision's actions: the time and memory grow with K,
# and far beyond the reference family's distinct continuations it adds nothing.
MAX_CONTINUATIONS = 1024
continuations_int = bounded_int(1, MAX_CONTINUATIONS, "the time and memory grow with K")
# Seeds of the numerical core are 32-bit (runs.config.SEED_LIMIT is 2**31).
seed_int = bounded_int(0, 2**31 - 1, "seeds are below 2**31")
# Training runs of one command (as studies.plan.MAX_SEEDS): each is a whole training.
MAX_RUNS = 1000
runs_int = bounded_int(1, MAX_RUNS, "each run is a whole training")
# Episodes of one run: the thesis trains 7000; runs.config also bounds episodes by the
# trainer's 32-bit step counter for the environment's episode length.
MAX_EPISODES = 1_000_000
episodes_int = bounded_int(1, MAX_EPISODES, "the thesis trains 7000")
# Processes at once (or Ray tasks in flight), and seeds in one vmapped program.
MAX_WORKERS = 1024
workers_int = bounded_int(1, MAX_WORKERS, "one process or task each")
# Profiles flown or verified (as flights.suites.MAX_SUITE_PROFILES: a suite has no more).
MAX_PROFILES = 1000
profiles_int = bounded_int(1, MAX_PROFILES, "a suite has at most 1000 profiles")
# Rows printed.
MAX_ROWS = 10_000
rows_int = bounded_int(0, MAX_ROWS, "rows printed")


def strict_json(data) -> str:
    """`data` as strict JSON (indent 2): a non-finite number becomes null, never a bare NaN or
    Infinity token that JSON readers refuse."""
    import json
    import math

    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        return x

    return json.dumps(clean(data), indent=2, allow_nan=False)


def verify_options(args: argparse.Namespace) -> dict:
    """The verification keywords of verify_flight / write_report given by the options."""
    return {"mode": args.verify_mode, "continuations": args.continuations}


def explain_options(args: argparse.Namespace):
    """The ExplainOptions given by the options of add_explain_options (checked)."""
    from xrlflight.reports.explain_report import ExplainOptions

    opts = ExplainOptions(equal_reward_alarm=not args.no_alarm,
                          boundary_rule=not args.no_boundary_rule)
    changes = {}
    for flag, name, value in (("--alarm-tol", "alarm_rel_tol", args.alarm_tol),
                              ("--boundary-tol", "boundary_tol", args.boundary_tol)):
        if value is not None:
            if not 0 <= value < float("inf"):
                raise ValueError(f"{flag} must be a finite number >= 0, got {value!r}")
            changes[name] = float(value)
    if changes:
        opts = dataclasses.replace(opts, **changes)
    return opts


def agent_name(agent) -> str:
    """A shipped agent's name ("autopilot"), else its file's path: what outputs record."""
    from xrlflight.runs.agent_file import shipped_name

    return shipped_name(agent.path) or str(agent.path)


def agent_label(agent) -> str:
    """"drdqn agent (shipped: autopilot)" for a shipped agent, else the method and its path."""
    from xrlflight.runs.agent_file import shipped_name

    name = shipped_name(agent.path)
    where = f"shipped: {name}" if name else str(agent.path)
    return f"{agent.config.agent.method} agent ({where})"


def load_agent_with_hint(path):
    """load_agent(path), saying how to get an agent when the shipped one is not installed."""
    from xrlflight.runs.agent_file import SHIPPED_AGENTS, agent_path, load_agent
    from xrlflight.runs.checkpoint import CheckpointError

    try:
        return load_agent(path)
    except CheckpointError as err:
        file = agent_path(path)
        if (path is None or file in SHIPPED_AGENTS.values()) and not file.is_file():
            raise CheckpointError(
                f"{err} (the shipped agent is not installed; train one with `xrlflight train` "
                "and give its agent.npz with --agent PATH)"
            ) from None
        raise


def add_horizon_option(p: argparse.ArgumentParser) -> None:
    """--horizon SECONDS|step: the manoeuvre an explanation compares (read by horizon_of)."""
    p.add_argument(
        "--horizon", metavar="SECONDS|step", default=None,
        help="compare the agent's plan with holding each other action for this long, then "
        "the plan (one of the agent's learned horizons; default: the agent's own, see "
        "docs/manoeuvres.md); 'step' is the thesis's one-step comparison",
    )


def horizon_of(args: argparse.Namespace, agent) -> float | None:
    """The horizon --horizon names for `agent` (None: the one-step comparison), checked
    against the horizons it learned; the agent's default where none is given."""
    from xrlflight.flights.manoeuvre_values import check_horizon, default_horizon, parse_horizon

    if getattr(args, "horizon", None) is None:
        return default_horizon(agent)
    horizon = parse_horizon(args.horizon)
    check_horizon(agent, horizon)
    return horizon
