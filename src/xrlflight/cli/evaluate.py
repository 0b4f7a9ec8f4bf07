"""`xrlflight evaluate`: fly an agent greedily through a profile (or every profile of a suite)
and print its flight metrics; `--controller pid` flies the PID baseline through the agent's own
environment instead, `--controller both` both side by side (a suite's default).

Thin argument parsing: the flights are :func:`xrlflight.flights.flight.fly` and
:func:`xrlflight.flights.flight.fly_controller` with :class:`xrlflight.controllers.pid.PID`,
the metrics :mod:`xrlflight.flights.evaluate`, suites :mod:`xrlflight.flights.suites`.
"""

from __future__ import annotations

import argparse
import json

from xrlflight.cli.common import (
    add_agent_option,
    add_json_option,
    add_reference_option,
    agent_label,
    agent_name,
    reference_of,
)

DEFAULT_REFERENCE = "scenario-1"
CONTROLLERS = ("agent", "pid", "both")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `evaluate` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "evaluate", help="fly an agent greedily through a profile or a suite; flight metrics"
    )
    add_agent_option(p)
    which = p.add_mutually_exclusive_group()
    add_reference_option(which, DEFAULT_REFERENCE)
    which.add_argument(
        "--suite",
        metavar="NAME",
        help="fly every profile of an evaluation suite (pitch-family, or a suite file .toml); "
        "one row per profile and a summary",
    )
    p.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default=None,
        help="who flies: the agent, the PID baseline (docs/pid-baseline.md) in the agent's own "
        "environment, or both (default: agent for one profile; both for a suite where the PID "
        "can fly the agent's environment)",
    )
    p.add_argument(
        "--gains",
        metavar="FILE",
        help="the PID's gains file (.toml, written by xrlflight tune-pid; default: the shipped "
        "gains)",
    )
    add_json_option(p, "the metrics")
    p.set_defaults(func=run)
    return p


def controllers_of(args: argparse.Namespace, env) -> tuple[str, ...]:
    """Who flies: --controller as given; by default the agent, and for a suite the PID beside
    it where the PID can fly the agent's environment (`env`)."""
    from xrlflight.controllers.pid import can_fly

    chosen = args.controller
    if chosen is None:
        chosen = "both" if args.suite is not None and can_fly(env) else "agent"
    if args.gains is not None and chosen == "agent":
        raise ValueError("--gains sets the PID's gains: give it with --controller pid or both")
    return ("agent", "pid") if chosen == "both" else (chosen,)


def load_pid_gains(args: argparse.Namespace):
    """(gains, label): --gains FILE or the shipped gains."""
    from xrlflight.controllers.pid import load_gains, shipped_gains

    if args.gains is None:
        return shipped_gains(), "shipped gains"
    try:
        return load_gains(args.gains), f"gains {args.gains}"
    except ValueError as err:
        raise ValueError(f"--gains {args.gains}: {err}") from None


def run(args: argparse.Namespace) -> int:
    from xrlflight.controllers.pid import PID
    from xrlflight.flights.evaluate import flight_metrics, format_metrics
    from xrlflight.flights.flight import flight_env, fly, fly_controller
    from xrlflight.runs.agent_file import load_agent

    agent = load_agent(args.agent)
    if args.suite is not None:
        return run_suite(args, agent)
    reference = reference_of(args, agent)
    env, name = flight_env(agent, reference)
    who = controllers_of(args, env)
    results = {}
    if "agent" in who:
        flight = fly(agent, reference)
        title = f"{agent_label(agent)} on {flight.reference}:"
        results["agent"] = (flight_metrics(flight), title)
    if "pid" in who:
        gains, label = load_pid_gains(args)
        title = f"PID baseline ({label}) in the environment of {agent_label(agent)} on {name}:"
        results["pid"] = (flight_metrics(fly_controller(PID(gains), env, name)), title)
    if args.json:
        data = {k: m for k, (m, _) in results.items()}
        data = data if len(data) > 1 else next(iter(data.values()))
        print(json.dumps({**data, "aircraft": env.spec.aircraft}, indent=2))
    else:
        limits = env.spec.limit_values()
        print(f"aircraft: {env.spec.aircraft}")
        print("\n".join(format_metrics(m, title, limits) for m, title in results.values()))
    return 0


def run_suite(args: argparse.Namespace, agent) -> int:
    from xrlflight.controllers.pid import PID
    from xrlflight.flights.evaluate import flight_metrics
    from xrlflight.flights.flight import flight_env, fly, fly_controller
    from xrlflight.flights.suites import load_suite, suite_summary

    suite = load_suite(args.suite)
    envs = [flight_env(agent, p) for p in suite.profiles]
    who = controllers_of(args, envs[0][0])
    # a suite with classes of shapes: each row says its class (the tables group by it)
    named = [{"name": p.name, "class": c} for p, c in zip(suite.profiles, suite.classes,
                                                           strict=True)] if suite.classes \
        else [{"name": p.name} for p in suite.profiles]
    rows = {}
    if "agent" in who:
        rows["agent"] = [{**n, **flight_metrics(fly(agent, p))}
                         for n, p in zip(named, suite.profiles, strict=True)]
    if "pid" in who:
        gains, label = load_pid_gains(args)
        rows["pid"] = [{**n, **flight_metrics(fly_controller(PID(gains), env, name))}
                       for n, (env, name) in zip(named, envs, strict=True)]
    summaries = {k: suite_summary(r) for k, r in rows.items()}
    if args.json:
        first = who[0]
        data = {"suite": suite.name, "description": suite.description, "agent": agent_name(agent),
                "controller": "both" if len(who) > 1 else first,
                "profiles": rows[first], "summary": summaries[first],
                "aircraft": agent.spec.aircraft}
        if "pid" in who:
            pid = {"gains_file": args.gains, "gains": gains.to_dict()}
            if first == "pid":
                data.update(pid)
            else:  # the agent's rows stay where they always were
                data["pid"] = {**pid, "profiles": rows["pid"], "summary": summaries["pid"]}
        print(json.dumps(data, indent=2))
        return 0
    if who == ("agent",):
        heading = agent_label(agent)
    elif who == ("pid",):
        heading = f"the PID baseline ({label}) in the environment of {agent_label(agent)}"
    else:
        heading = f"{agent_label(agent)} beside the PID baseline ({label}) in its environment"
    print(f"{heading} on suite {suite.name} ({len(suite.profiles)} profiles):")
    print(suite_table([p.name for p in suite.profiles], who, rows, summaries))
    return 0


def suite_table(names: list[str], who: tuple[str, ...], rows: dict, summaries: dict) -> str:
    """One row per profile, then the mean and worst (and per class of shape, where the suite
    has classes); for two controllers each figure has a column per controller, side by
    side."""
    from xrlflight.flights.suites import SUITE_COLUMNS

    classes = summaries[who[0]].get("by_class", {})
    width = max(len(n) for n in [*names, *(f"worst {c} (999)" for c in classes)]) + 2
    cell = 14 if len(who) == 1 else 9
    envelope = {None: "none", False: "inside", True: "OUTSIDE"}

    def cells(values: list[dict]) -> str:
        return "".join(
            ("-" if v[k] is None else f"{v[k]:.3f}").rjust(cell)
            for k, _, _ in SUITE_COLUMNS for v in values
        )

    lines = []
    if len(who) == 1:
        lines.append("profile".ljust(width) + "".join(h.rjust(cell) for _, h, _ in SUITE_COLUMNS)
                     + "  envelope")
    else:
        lines.append(" " * width + "".join(h.rjust(cell * len(who)) for _, h, _ in SUITE_COLUMNS))
        lines.append("profile".ljust(width) + "".join(k.rjust(cell) for _ in SUITE_COLUMNS
                                                      for k in who)
                     + "  envelope (" + "/".join(who) + ")")
    for i, name in enumerate(names):
        per = [rows[k][i] for k in who]
        lines.append(name.ljust(width) + cells(per) + "  "
                     + "/".join(envelope[r["outside_envelope"]] for r in per))
    lines.append("mean".ljust(width) + cells([summaries[k]["mean"] for k in who]))
    lines.append("worst".ljust(width) + cells([summaries[k]["worst"] for k in who]))
    for shape_class, first in summaries[who[0]].get("by_class", {}).items():
        per = [first] + [summaries[k]["by_class"][shape_class] for k in who[1:]]
        label = f"{shape_class} ({first['profiles']})"
        lines.append(f"mean {label}".ljust(width) + cells([s["mean"] for s in per]))
        lines.append(f"worst {label}".ljust(width) + cells([s["worst"] for s in per]))
    counts = [summaries[k]["outside_envelope_count"] for k in who]
    if len(who) == 1:
        lines.append(f"outside the envelope: {counts[0]} of {len(names)} profiles")
    else:
        said = ", ".join(f"{k} {c}" for k, c in zip(who, counts, strict=True))
        lines.append(f"outside the envelope: {said} of {len(names)} profiles")
    return "\n".join(lines)
