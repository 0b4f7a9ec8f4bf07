"""Robustness without retraining: fly controllers through perturbed aircraft and cost each case.

A case file (TOML; the shipped one is ``xrlflight/data/robustness/robustness.toml``) lists named
cases, each a set of `Perturbations` settings (`CitationConfig.perturbations`)::

    name = "robustness"
    description = "..."              # optional
    suite = "pitch-family"           # the evaluation suite whose profiles are flown
    baseline = "nominal"             # the case the others are costed against
    [[case]]
    name = "elevator-0.5"
    description = "..."              # optional
    elevator_effectiveness = 0.5     # any Perturbations field; the rest keep their defaults

Every controller flies every profile of the suite under every case; profile i is flown with
seed i by every controller and case, so noise and turbulence are the same realisations for all
of them (the state's key stream, `citation_disturbances`). Per flight: mean |theta error|, the
loss-of-control measure (`settled_error_max_deg`), the share of steps with n outside the
load-factor band, the lowest altitude and whether the flight left the model's envelope. Per
case: means and worsts over the profiles, and the cost against the baseline case.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xrlflight.common import config_io
from xrlflight.common.table_files import (
    TableFile,
    load_table_file,
    parse_table_file,
    shipped_names,
)
from xrlflight.envs.citation_disturbances import Perturbations, short_period
from xrlflight.envs.references import ReferenceProfile
from xrlflight.flights.evaluate import flight_metrics
from xrlflight.flights.flight import Flight, flight_env, fly, fly_controller
from xrlflight.runs.agent_file import TrainedAgent

CASE_FILE_KEYS = ("name", "description", "suite", "baseline", "case")
PACKAGE = "xrlflight.data.robustness"
SUITES_PACKAGE = "xrlflight.data.suites"
# No loss of control: after the first second of each reference step (of a shorter level: its
# first half; the start, from trim, counts as a step) |theta error| stays within this; a flight
# whose figures are not finite lost control.
LOSS_OF_CONTROL_DEG = 10.0
SETTLE_S = 1.0
# Every case flies every profile of the suite with every controller: more cases than this is a
# generated file gone wrong, not a study of this aircraft (the shipped file has 10).
MAX_CASES = 100


class CaseFileError(ValueError):
    """A case file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Case:
    name: str
    description: str
    perturbations: Perturbations


@dataclass(frozen=True)
class CaseSet:
    name: str
    description: str
    suite: str  # a shipped suite's name, or a suite file's path (resolved from the case file)
    baseline: str
    cases: tuple[Case, ...]

    def select(self, names: list[str] | None) -> CaseSet:
        """Only the cases named (in the file's order), always with the baseline."""
        if not names:
            return self
        known = [c.name for c in self.cases]
        unknown = [n for n in names if n not in known]
        if unknown:
            raise CaseFileError(f"unknown case {unknown[0]!r}; the cases are {', '.join(known)}")
        keep = set(names) | {self.baseline}
        return dataclasses.replace(self, cases=tuple(c for c in self.cases if c.name in keep))


def builtin_case_sets() -> tuple[str, ...]:
    return shipped_names(PACKAGE)


def load_case_set(name_or_path: str | Path) -> CaseSet:
    """A shipped case file by name ("robustness"), or a case file (.toml) by path (its
    `suite`, where a path, is relative to its folder)."""
    return _case_set(load_table_file(name_or_path, kind="case file", package=PACKAGE,
                                     keys=CASE_FILE_KEYS, error_cls=CaseFileError))


def parse_case_set(text: str, *, source: str = "<string>", folder: Path | None = None) -> CaseSet:
    return _case_set(parse_table_file(text, kind="case file", source=source,
                                      keys=CASE_FILE_KEYS, error_cls=CaseFileError,
                                      folder=folder))


def _case_set(table: TableFile) -> CaseSet:
    data, source = table.data, table.source
    for key in ("name", "suite", "baseline"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise CaseFileError(f"case file {source}: key {key!r} must be a non-empty string")
    if not isinstance(data.get("description", ""), str):
        raise CaseFileError(f"case file {source}: key 'description' must be a string")
    tables = data.get("case")
    if not isinstance(tables, list) or not tables:
        raise CaseFileError(f"case file {source}: no cases (give [[case]] tables)")
    if len(tables) > MAX_CASES:
        raise CaseFileError(f"case file {source}: {len(tables)} cases, more than the "
                            f"{MAX_CASES} allowed (each flies the whole suite)")
    cases = [_case(t, i, source) for i, t in enumerate(tables)]
    names = [c.name for c in cases]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise CaseFileError(f"case file {source}: case {dup!r} is listed twice")
    if data["baseline"] not in names:
        raise CaseFileError(
            f"case file {source}: key 'baseline' names {data['baseline']!r}, which is not a case"
        )
    suite = data["suite"]
    suite = suite if suite in shipped_names(SUITES_PACKAGE) else table.resolve(suite)
    return CaseSet(data["name"], data.get("description", ""), suite, data["baseline"],
                   tuple(cases))


def _case(table, i: int, source: str) -> Case:
    where = f"case file {source}: case[{i}]"
    if not isinstance(table, dict):
        raise CaseFileError(f"{where} must be a table")
    settings = dict(table)
    name = settings.pop("name", None)
    description = settings.pop("description", "")
    if not isinstance(name, str) or not name:
        raise CaseFileError(f"{where}: key 'name' must be a non-empty string")
    if not isinstance(description, str):
        raise CaseFileError(f"{where} ({name}): key 'description' must be a string")
    try:
        perturbations = config_io.from_dict(Perturbations, settings, prefix="perturbations.")
    except ValueError as err:
        raise CaseFileError(f"{where} ({name}): {err}") from None
    return Case(name, description, perturbations)


# ---- measures -------------------------------------------------------------------------------


def settled_error_max_deg(
    theta_ref_deg: np.ndarray, theta_error_deg: np.ndarray, dt_s: float,
    settle_s: float = SETTLE_S,
) -> float | None:
    """The largest |theta error| over the states late enough after the latest change of
    theta_ref: at least `settle_s` after it, or past the first half of its level where the
    level is shorter than 2 * settle_s (so a reference that changes every second or faster is
    checked too). The start counts as a change (the aircraft starts at trim, off the first
    level). None if no state is that late (a one-state flight)."""
    n = len(theta_ref_deg)
    settle_steps = int(round(settle_s / dt_s))
    k = np.arange(n)
    changes = np.flatnonzero(np.concatenate([[True], np.diff(theta_ref_deg) != 0]))
    lengths = np.diff(np.append(changes, n))  # states of each level
    exempt = np.maximum(1, np.minimum(settle_steps, lengths // 2))  # never the step itself
    level = np.searchsorted(changes, k, side="right") - 1
    late = k - changes[level] >= exempt[level]
    return float(np.max(np.abs(theta_error_deg[late]))) if late.any() else None


# The figures of a flight row; a non-finite one (a simulation that diverged) fails the flight.
FIGURES = ("theta_error_mean_deg", "theta_error_settled_max_deg", "load_factor_outside_share",
           "altitude_min_m")


def flight_row(flight: Flight) -> dict:
    """The robustness figures of one flight. A flight whose figures are not finite (the
    perturbed aircraft diverged) lost control: its figures are None and `non_finite` is set,
    never a healthy-looking NaN."""
    m = flight_metrics(flight)
    p = flight.physical
    diverged = not np.all(np.isfinite(p["theta_error_deg"][: flight.n_steps + 1]))
    settled = None if diverged else settled_error_max_deg(
        p["theta_ref_deg"], p["theta_error_deg"], flight.dt_s)
    row = {
        "name": flight.reference,
        "theta_error_mean_deg": m["theta_error_mean_deg"],
        "theta_error_settled_max_deg": settled,
        "load_factor_outside_share": m["load_factor_outside_share"],
        "altitude_min_m": m["altitude_min_m"],
        "outside_envelope": m["outside_envelope"],
    }
    diverged = diverged or any(
        isinstance(row[k], float) and not math.isfinite(row[k]) for k in FIGURES)
    if diverged:
        row.update(dict.fromkeys(FIGURES))
    row["non_finite"] = diverged
    row["control_lost"] = diverged or (settled is not None and settled > LOSS_OF_CONTROL_DEG)
    return row


def case_summary(rows: list[dict]) -> dict:
    """Means and worsts over the profiles, and how many lost control or left the envelope.
    A case with a diverged flight has no mean or worst (None): it failed."""
    failed = sum(r["non_finite"] for r in rows)

    def values(key):
        return [r[key] for r in rows if r[key] is not None]

    def agg(fn, key, **kw):
        return None if failed else fn(values(key), **kw)

    mean = {k: None if failed or not values(k) else float(np.mean(values(k))) for k in (
        "theta_error_mean_deg", "load_factor_outside_share", "altitude_min_m")}
    worst = {
        "theta_error_mean_deg": agg(max, "theta_error_mean_deg", default=None),
        "theta_error_settled_max_deg": agg(max, "theta_error_settled_max_deg", default=None),
        "load_factor_outside_share": agg(max, "load_factor_outside_share", default=None),
        "altitude_min_m": agg(min, "altitude_min_m", default=None),
    }
    return {
        "profiles": len(rows),
        "mean": mean,
        "worst": worst,
        "control_lost_count": sum(r["control_lost"] for r in rows),
        "non_finite_count": failed,
        "outside_envelope_count": sum(bool(r["outside_envelope"]) for r in rows),
    }


def case_cost(summary: dict, baseline: dict) -> dict:
    """What a case costs against the baseline: differences (case - baseline), and the mean
    |theta error| also as a ratio."""
    m, b = summary["mean"], baseline["mean"]
    mine, base = m["theta_error_mean_deg"], b["theta_error_mean_deg"]
    return {
        "theta_error_mean_deg": _difference(mine, base),
        "theta_error_mean_ratio": None if mine is None or not base else mine / base,
        "theta_error_settled_max_deg": _difference(
            summary["worst"]["theta_error_settled_max_deg"],
            baseline["worst"]["theta_error_settled_max_deg"],
        ),
        "load_factor_outside_share": _difference(m["load_factor_outside_share"],
                                                 b["load_factor_outside_share"]),
        "altitude_min_m": _difference(summary["worst"]["altitude_min_m"],
                                      baseline["worst"]["altitude_min_m"]),
    }


def _difference(a, b):
    return None if a is None or b is None else a - b


# ---- flying ---------------------------------------------------------------------------------

# A controller: fly(agent carrying the perturbed environment, profile, seed) -> Flight.
FlyFn = Callable[[TrainedAgent, ReferenceProfile, int], Flight]


@dataclass(frozen=True)
class Controller:
    name: str
    fly: FlyFn


def agent_controller(name: str = "agent") -> Controller:
    """The agent itself, flying greedily (`flights.flight.fly`)."""
    return Controller(name, lambda agent, profile, seed: fly(agent, profile, seed=seed))


def pid_controller(gains=None, name: str = "PID") -> Controller:
    """The PID baseline of `controllers.pid` (gains: default the shipped ones) in the agent's
    environment, reading the agent's sensors."""
    from xrlflight.controllers import pid

    gains = pid.shipped_gains() if gains is None else gains

    def fly_pid(agent, profile, seed):
        env, name_ = flight_env(agent, profile)
        return fly_controller(pid.PID(gains), env, name_, seed=seed)

    return Controller(name, fly_pid)


def perturbed(agent: TrainedAgent, perturbations: Perturbations) -> TrainedAgent:
    """The agent unchanged, its environment configuration flying `perturbations`."""
    config = agent.config.env_config
    hints = typing.get_type_hints(type(config)) if dataclasses.is_dataclass(config) else {}
    if hints.get("perturbations") is not Perturbations:
        raise ValueError(
            f"the {agent.spec.name} environment has no robustness cases "
            "(its configuration has no `perturbations`)"
        )
    env_config = dataclasses.replace(config, perturbations=perturbations)
    return dataclasses.replace(agent, config=agent.config.replace(env_config=env_config))


def evaluate_robustness(
    agent: TrainedAgent,
    case_set: CaseSet,
    profiles: list[ReferenceProfile],
    controllers: list[Controller],
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Every controller through every profile under every case: rows, summaries and costs."""
    results = []
    for case in case_set.cases:
        flown = perturbed(agent, case.perturbations)
        per = {}
        for c in controllers:
            if progress is not None:
                progress(f"{case.name}: {c.name}")
            rows = [flight_row(c.fly(flown, p, i)) for i, p in enumerate(profiles)]
            per[c.name] = {"summary": case_summary(rows), "profiles": rows}
        sp = short_period(case.perturbations)
        results.append({
            "name": case.name,
            "description": case.description,
            "perturbations": config_io.to_dict(case.perturbations),
            "short_period": {"natural_frequency_rad_s": sp.natural_frequency_rad_s,
                             "damping_ratio": sp.damping_ratio, "period_s": sp.period_s},
            "controllers": per,
        })
    base = next(r for r in results if r["name"] == case_set.baseline)
    for r in results:
        for name, res in r["controllers"].items():
            res["cost"] = case_cost(res["summary"], base["controllers"][name]["summary"])
    return {
        "cases_file": case_set.name,
        "baseline": case_set.baseline,
        "profiles": [p.name for p in profiles],
        "controllers": [c.name for c in controllers],
        "loss_of_control": {"limit_deg": LOSS_OF_CONTROL_DEG, "after_each_step_s": SETTLE_S},
        "cases": results,
    }


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def format_table(result: dict) -> str:
    """One row per case and controller: the figures, the cost against the baseline, the
    short period; then the loss-of-control verdict."""
    width = max(len(r["name"]) for r in result["cases"]) + 2
    cw = max(len(c) for c in result["controllers"]) + 2
    n = len(result["profiles"])
    heads = [("mean|err| deg", 14), ("cost", 16), ("worst mean", 11), ("max settled", 12),
             ("lost", 6), ("n outside", 10), ("cost", 10), ("h min m", 9), ("sp wn", 7),
             ("sp zeta", 8)]
    lines = ["case".ljust(width) + "ctrl".ljust(cw) + "".join(h.rjust(w) for h, w in heads)]
    lost = []
    for r in result["cases"]:
        for i, name in enumerate(result["controllers"]):
            res = r["controllers"][name]
            s, cost = res["summary"], res["cost"]
            baseline = r["name"] == result["baseline"]
            settled = s["worst"]["theta_error_settled_max_deg"]
            ratio = cost["theta_error_mean_ratio"]
            mean_cost = ("-" if baseline or cost["theta_error_mean_deg"] is None else
                         f"{cost['theta_error_mean_deg']:+.3f} ({100 * (ratio - 1):+.0f}%)"
                         if ratio is not None else f"{cost['theta_error_mean_deg']:+.3f}")
            cells = [
                _fmt(s["mean"]["theta_error_mean_deg"], ".3f"),
                mean_cost,
                _fmt(s["worst"]["theta_error_mean_deg"], ".3f"),
                _fmt(settled, ".2f"),
                f"{s['control_lost_count']}/{n}",
                _fmt(s["mean"]["load_factor_outside_share"], ".2%"),
                "-" if baseline or cost["load_factor_outside_share"] is None
                else f"{100 * cost['load_factor_outside_share']:+.2f}pp",
                _fmt(s["worst"]["altitude_min_m"], ".1f"),
                f"{r['short_period']['natural_frequency_rad_s']:.3f}" if i == 0 else "",
                f"{r['short_period']['damping_ratio']:.3f}" if i == 0 else "",
            ]
            first = r["name"] if i == 0 else ""
            lines.append(first.ljust(width) + name.ljust(cw)
                         + "".join(c.rjust(w) for c, (_, w) in zip(cells, heads, strict=True)))
            if s["control_lost_count"]:
                diverged = s.get("non_finite_count", 0)
                why = f"; {diverged} diverged: non-finite figures" if diverged else ""
                lost.append(f"{name} under {r['name']} ({s['control_lost_count']} of {n}{why})")
    lim = result["loss_of_control"]
    verdict = (
        f"loss of control (|theta error| above {lim['limit_deg']:g} deg later than "
        f"{lim['after_each_step_s']:g} s, or half a shorter level, after a reference step; or "
        "non-finite figures): "
        + ("; ".join(lost) if lost else "none, under every case")
    )
    return "\n".join([*lines, verdict])
