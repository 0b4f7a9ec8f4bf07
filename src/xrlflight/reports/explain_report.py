"""The `xrlflight explain` report: a flight's decisions explained at chosen instants.

Given an agent, the flight it flew, the instants and the segments to explain and the options
(the thesis's two modifications), :func:`explain_flight` builds one plain dict (schema
``xrlflight-explain/1``, documented in docs/explain-command.md) that the text output, the JSON
output and the figures are all drawn from. Every number comes from :mod:`xrlflight.explain`;
nothing here redefines an explanation. Floats are reported unrounded (the library's float64
values), so the JSON agrees exactly with calling the library on the same flight.

Also here: the parsers of the command's arguments (times, segments, an action), so the viewer
and the CLI read the same syntax and give the same error messages.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from xrlflight.explain import (
    ALARM_REL_TOL,
    BOUNDARY_TOL,
    MSXOptions,
    comparison_sentence,
    drx_detail,
    explain_comparison,
    greedy_actions,
    q_bars,
)
from xrlflight.flights import manoeuvre_values
from xrlflight.flights.flight import Flight, fly
from xrlflight.runs.agent_file import TrainedAgent, agent_summary, shipped_name

SCHEMA = "xrlflight-explain/1"

# The instants the thesis explains (article IV.B and IV.C), used when --at is not given.
THESIS_INSTANTS_S = {"scenario-1": (2.5, 4.2, 12.0), "scenario-2": (18.6, 20.6)}

NON_DECOMPOSED_NOTE = (
    "this agent is not decomposed ({method}): it has one Q component, 'total', so its "
    "explanations can only show totals, not which reward type drives a decision"
)


@dataclass(frozen=True)
class ExplainOptions(MSXOptions):
    """How comparisons and DRX are computed: the MSX options (`explain.MSXOptions`, one
    record) with both thesis modifications on by default."""

    equal_reward_alarm: bool = True
    boundary_rule: bool = True
    alarm_rel_tol: float = ALARM_REL_TOL
    boundary_tol: float = BOUNDARY_TOL

    def compare(self, q, a1: int, a2: int, **confidence):
        """`explain_comparison` of a1 against a2 on q [actions, C] under these options
        (`confidence`: its unresolved, uncertain and uncertainty arguments)."""
        return explain_comparison(q, a1, a2, options=self, **confidence)


# ---- argument parsing ----------------------------------------------------------------------

_NUMBER = r"(?:\d+(?:\.\d*)?|\.\d+)"
_SEGMENT = re.compile(rf"^\s*({_NUMBER})\s*-\s*({_NUMBER})\s*$")


def parse_times(text: str) -> tuple[float, ...]:
    """'18.6,20.6' -> (18.6, 20.6). Times in seconds, finite and >= 0, at least one."""
    items = [s.strip() for s in str(text).split(",")]
    if not any(items):
        raise ValueError("--at needs at least one time in seconds, e.g. --at 18.6,20.6")
    out = []
    for item in items:
        if not item:
            raise ValueError(f"--at {text!r}: empty time between commas")
        try:
            t = float(item)
        except ValueError:
            raise ValueError(f"--at {text!r}: {item!r} is not a time in seconds") from None
        if not math.isfinite(t):
            raise ValueError(f"--at {text!r}: {item!r} is not a finite time")
        if t < 0:
            raise ValueError(f"--at {text!r}: time {t:g} s is before the flight starts (0 s)")
        out.append(t)
    return tuple(out)


def parse_segments(text: str) -> tuple[tuple[float, float], ...]:
    """'0-5,5-15' -> ((0.0, 5.0), (5.0, 15.0)): 'a-b' in seconds, comma separated, a < b.

    Only the syntax and a < b are checked here; :func:`segment_steps` checks a segment
    against a flight.
    """
    items = [s.strip() for s in str(text).split(",")]
    if not any(items):
        raise ValueError("--segments needs at least one segment 'a-b' in seconds, e.g. 0-5,5-15")
    out = []
    for item in items:
        m = _SEGMENT.match(item)
        if not m:
            raise ValueError(
                f"--segments: bad segment {item!r}; write START-END in seconds, comma "
                "separated, e.g. --segments 0-5,5-15,15-30"
            )
        a, b = float(m.group(1)), float(m.group(2))
        if not a < b:
            raise ValueError(
                f"--segments: segment {item!r} must start before it ends ({a:g} >= {b:g})"
            )
        out.append((a, b))
    return tuple(out)


def segment_steps(flight: Flight, t_start_s: float, t_end_s: float) -> tuple[int, int]:
    """Decision indices [first, end) with t_start <= t_k < t_end, checked against the flight."""
    duration = flight.n_steps * flight.dt_s
    label = f"{t_start_s:g}-{t_end_s:g} s"
    if not 0 <= t_start_s < t_end_s:
        raise ValueError(f"segment {label}: need 0 <= start < end")
    if t_end_s > duration + 1e-9:
        raise ValueError(
            f"segment {label} ends after the flight (it lasts {duration:g} s, decisions at "
            f"0..{(flight.n_steps - 1) * flight.dt_s:g} s)"
        )
    # t_k = k * dt; the small margin keeps a boundary on the decision grid on its grid point.
    first = max(0, math.ceil(t_start_s / flight.dt_s - 1e-6))
    end = min(flight.n_steps, math.ceil(t_end_s / flight.dt_s - 1e-6))
    if end <= first:
        raise ValueError(f"segment {label} holds no decision (decisions every {flight.dt_s:g} s)")
    return first, end


def _normalise_name(name: str) -> str:
    return " ".join(str(name).lower().replace("°", " deg").split())


# Other spellings of a unit that an action value may be written with (after _normalise_name).
_UNIT_ALIASES = {"deg": ("deg", "degree", "degrees")}


def _unit_of_names(action_names: Sequence[str]) -> str | None:
    """The unit every action name ends with ('-0.1 deg', '0 deg' -> 'deg'), else None."""
    units = set()
    for name in action_names:
        m = re.fullmatch(rf"[+-]?{_NUMBER}\s*(\S+)", _normalise_name(name))
        if not m:
            return None
        units.add(m.group(1))
    return units.pop() if len(units) == 1 else None


def parse_action(
    text: str,
    action_names: Sequence[str],
    action_values: Sequence[float] | None = None,
    unit: str | None = None,
) -> int:
    """An action given as its index or its name -> its index.

    A plain unsigned integer ('0', '1', '2') is an index. Anything else is a name: the action's
    name ('-0.1 deg', case and spacing free) or, when ``action_values`` (the physical value of
    each action, in ``unit``; the environment's ``spec.action_values`` and
    ``spec.action_unit``) are given, a number with an optional unit ('-0.1', '+0.1', '0.1',
    '0 deg', '0.0' for values in deg). Without ``unit``, the unit is the one every action name
    ends with, if they share one. So '--vs 0' is index 0; the 0 deg action is '0 deg', '0.0'
    or index 1.
    """
    raw = str(text).strip()
    n = len(action_names)
    listing = ", ".join(f"{i} = {name!r}" for i, name in enumerate(action_names))
    if re.fullmatch(r"\d+", raw):
        idx = int(raw)
        if idx >= n:
            raise ValueError(f"no action index {idx}; the actions are {listing}")
        return idx
    key = _normalise_name(raw)
    for i, name in enumerate(action_names):
        if key == _normalise_name(name):
            return i
    if action_values is not None:
        unit = _normalise_name(unit) if unit else _unit_of_names(action_names)
        number = key
        if unit:
            spellings = "|".join(re.escape(u) for u in _UNIT_ALIASES.get(unit, (unit,)))
            number = re.sub(rf"\s*(?:{spellings})$", "", key)
        try:
            value = float(number)
        except ValueError:
            value = None
        if value is not None and math.isfinite(value):
            for i, v in enumerate(action_values):
                if abs(float(v) - value) <= 1e-9:
                    return i
    raise ValueError(f"no action named {raw!r}; the actions are {listing}")


def action_values(agent: TrainedAgent) -> tuple[float, ...] | None:
    """The physical value of each of the agent's actions (in ``agent.spec.action_unit``; the
    elevator increments in deg for the Citation), or None when its environment gives none."""
    values = agent.spec.action_values
    return None if values is None else tuple(float(v) for v in values)


def parse_agent_action(text: str, agent: TrainedAgent) -> int:
    """:func:`parse_action` with the agent's action names, values and unit (its spec's)."""
    spec = agent.spec
    return parse_action(text, agent.action_names, action_values(agent), spec.action_unit)


# ---- the report ----------------------------------------------------------------------------


def _floats(x) -> list:
    """A nested list of plain Python floats from an array."""
    return np.asarray(x, dtype=np.float64).tolist()


def _lsum(values) -> float:
    """Left-to-right float sum, the order the library sums the types in."""
    total = 0.0
    for v in values:
        total += float(v)
    return total


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def agent_noun(spec) -> str:
    """Who decides, for the sentences: "the autopilot" where the environment flies an aircraft
    (its spec names one), "the agent" in any other (CliffWorld, Lunar Lander, a user's own)."""
    return "the autopilot" if getattr(spec, "aircraft", "") else "the agent"


def _names(idx: Sequence[int], names: Sequence[str]) -> list[str]:
    return [names[int(i)] for i in idx]


def explain_instant(
    q_state, t_requested_s: float, t_s: float, step: int, state: dict, q_names: Sequence[str],
    action_names: Sequence[str], vs: int | None = None, options: ExplainOptions | None = None,
    q_realised=None, *, chosen: int | None = None, uncertain=None, unresolved=None,
    uncertainty: float | None = None, horizon: str | None = None,
    decider: str = "the autopilot",
) -> dict:
    """The report of one decision: q_state [A, C] of the state at t_s (decision ``step``).

    state: the reported quantities of that state, {key: value} in report order (the keys of
    the environment's ``spec.state_keys`` that the flight records). For a manoeuvre
    explanation (flights/manoeuvre_values.py) q_state holds the plan's value at `chosen` and
    each held alternative's elsewhere; uncertain [A] / unresolved [A, C] / uncertainty are the
    agent's uncertainty and `horizon` names the manoeuvre ('1 s'). decider: who decides,
    in the sentences ("the autopilot" on an aircraft, "the agent" elsewhere: `agent_noun`).
    """
    options = options or ExplainOptions()
    q_state = np.asarray(q_state, dtype=np.float64)
    bars = q_bars(q_state)
    greedy = int(greedy_actions(q_state)) if chosen is None else int(chosen)
    n_actions = q_state.shape[0]
    if vs is not None and int(vs) == greedy:
        raise ValueError(
            f"--vs {action_names[greedy]!r}: at t = {t_s:g} s that is the greedy action itself; "
            "name another action to compare with (or leave --vs out to compare with all)"
        )
    others = [int(vs)] if vs is not None else [a for a in range(n_actions) if a != greedy]
    comparisons = []
    for other in others:
        c = options.compare(
            q_state, greedy, other,
            unresolved=None if unresolved is None else unresolved[other],
            uncertain=False if uncertain is None else bool(uncertain[other]),
            uncertainty=uncertainty,
        )
        comparisons.append(
            {
                "vs_action": other,
                "vs_action_name": action_names[other],
                "rdx": list(c.delta),
                "rdx_sum": _lsum(c.delta),
                "msx_plus": _names(c.plus, q_names),
                "msx_minus": _names(c.minus, q_names),
                "msx_plus_idx": [int(i) for i in c.plus],
                "msx_minus_idx": [int(i) for i in c.minus],
                "alarm": bool(c.alarm),
                "totals": list(c.totals),
                "preferred": bool(c.preferred),
                "disadvantage": float(c.disadvantage),
                "just_insufficient": float(c.just_insufficient),
                "boundary_added": None if c.boundary_added is None else q_names[c.boundary_added],
                "boundary_added_idx": None if c.boundary_added is None else int(c.boundary_added),
                "scale": float(c.scale),
                "uncertain": bool(c.uncertain),
                "unresolved": _names(c.unresolved, q_names),
                "stated": not (c.alarm or c.uncertain),
                "sentence": comparison_sentence(c, t_s, action_names, q_names, horizon=horizon,
                                                agent=decider),
            }
        )
        if q_realised is not None:
            comparisons[-1].update(_realised_fields(q_realised, greedy, other, c, q_names, options))
    return {
        "t_requested_s": float(t_requested_s),
        "t_s": float(t_s),
        "step": int(step),
        "greedy_action": greedy,
        "greedy_action_name": action_names[greedy],
        "q": _floats(bars.values),
        "q_total": _floats(bars.totals),
        "state": {k: float(v) for k, v in state.items()},
        "comparisons": comparisons,
    }


def _realised_fields(q_realised, greedy: int, other: int, predicted, q_names, options) -> dict:
    """The realised RDX / MSX+ beside the predicted ones, and whether they contradict it."""
    from xrlflight.flights.verify_report import contradiction

    real = options.compare(np.asarray(q_realised, np.float64), greedy, other)
    why = contradiction(predicted.delta, real.delta, predicted.plus, bool(predicted.alarm), q_names,
                        predicted.uncertain)
    return {
        "rdx_realised": list(real.delta),
        "msx_plus_realised": _names(real.plus, q_names),
        "contradicted": why is not None,
        "contradiction": why,
    }


def explain_segment(
    q_segment,
    t_start_s: float,
    t_end_s: float,
    first: int,
    end: int,
    q_names: Sequence[str],
    options: ExplainOptions | None = None,
    label: str = "",
    **manoeuvre,
) -> dict:
    """DRX of decisions [first, end) (q_segment [end - first, A, C]); `manoeuvre`: drx_detail's
    chosen, uncertain and unresolved of a manoeuvre explanation."""
    options = options or ExplainOptions()
    r = drx_detail(q_segment, options=options, **manoeuvre)
    return {
        "label": label,
        "t_start_s": float(t_start_s),
        "t_end_s": float(t_end_s),
        "first_step": int(first),
        "end_step": int(end),
        "steps": int(r.n_steps),
        "counts": {name: int(c) for name, c in zip(q_names, r.counts, strict=True)},
        "shares": {name: float(s) for name, s in zip(q_names, r.shares, strict=True)},
        "n_comparisons": int(r.n_comparisons),
        "n_alarms": int(r.n_alarms),
        "n_empty": int(r.n_empty),
    }


def roman(k: int) -> str:
    """1 -> 'I', 4 -> 'IV' (segment labels as in the thesis's DRX figures)."""
    out = ""
    for value, sym in ((1000, "M"), (900, "CM"), (500, "D"), (400, "CD"), (100, "C"),
                       (90, "XC"), (50, "L"), (40, "XL"), (10, "X"), (9, "IX"), (5, "V"),
                       (4, "IV"), (1, "I")):
        while k >= value:
            out += sym
            k -= value
    return out


def _step_of(flight: Flight, t: float) -> int:
    """The decision nearest time t (Flight.step_at), with the error message of --at."""
    try:
        return flight.step_at(float(t))
    except ValueError as err:
        raise ValueError(f"--at {float(t):g}: {err}") from None


def _notes(decomposed: bool, method: str, instants: Sequence[dict], flight: Flight,
           action_names: Sequence[str]) -> list[str]:
    """The report's notes: not decomposed, and every instant where the flight's float32 argmax
    differs from the float64 greedy action."""
    notes = []
    if not decomposed:
        notes.append(NON_DECOMPOSED_NOTE.format(method=method))
    continuous = np.ndim(flight.action) > 1  # command vectors: its own is always taken
    for inst in instants if not continuous else ():
        flown = int(flight.action[inst["step"]])
        if flown != inst["greedy_action"]:
            notes.append(
                f"at t = {inst['t_s']:g} s the flight took {action_names[flown]!r} (float32 "
                f"argmax) but the float64 totals favour {inst['greedy_action_name']!r}: the "
                "two are tied to round-off"
            )
    return notes


def explain_flight(
    agent: TrainedAgent,
    flight: Flight,
    times_s: Sequence[float],
    *,
    segments: Sequence[tuple[float, float]] = (),
    vs: int | None = None,
    options: ExplainOptions | None = None,
    reference: str | None = None,
    verification=None,
    horizon_s: float | str | None = "default",
) -> dict:
    """The whole report (schema ``xrlflight-explain/1``) for a recorded flight.

    horizon_s: the manoeuvre compared (flights/manoeuvre_values.py): seconds, None for the
    thesis's one-step comparison, "default" for the agent's own (its configured horizon, or
    one step for an agent without manoeuvre heads). A `verification` must be of the same
    horizon.

    times_s: the requested instants; each maps to the nearest decision (Flight.step_at).
    segments: (t_start, t_end) pairs in seconds; DRX over decisions t_start <= t_k < t_end.
    vs: compare the greedy action with this action only (an error where it is the greedy
    one); None compares with every other action.
    reference: how the user named the reference (default: the flight's profile name).
    verification: a FlightVerification of this flight; adds realised RDX and MSX+ and a
    contradiction flag to every comparison.
    """
    options = options or ExplainOptions()
    if not times_s:
        raise ValueError("give at least one time to explain")
    q_names = tuple(agent.q_names)
    if horizon_s == "default":
        horizon_s = manoeuvre_values.default_horizon(agent)
    values = manoeuvre_values.learned(agent, flight, horizon_s)
    # a continuous agent's candidates are its plan and held commands (values.names)
    action_names = tuple(values.names or agent.action_names)
    if values.names is None and flight.q.shape[-2:] != (len(action_names), len(q_names)):
        raise ValueError(
            f"the flight's Q-values have shape {flight.q.shape[-2:]} (actions, components) but "
            f"the agent names {len(action_names)} actions and {len(q_names)} components"
        )
    if vs is not None and not 0 <= int(vs) < len(action_names):
        raise ValueError(f"--vs: no action index {vs}")

    if verification is not None and verification.horizon_s != horizon_s:
        raise ValueError("the verification is of another horizon than the explanation")
    unc = manoeuvre_values.uncertainty(agent, values)
    label = None if horizon_s is None else manoeuvre_values.horizon_name(horizon_s, None)
    state_keys = [key for key in agent.spec.state_keys if key in flight.physical]
    # the one-step comparison of a discrete agent: its greedy action is its choice
    own_choice = horizon_s is None and values.names is None
    instants = []
    for t in times_s:
        k = _step_of(flight, t)
        state = {key: flight.physical[key][k] for key in state_keys}
        instants.append(
            explain_instant(
                values.q[k],
                float(t),
                float(flight.t_s[k]),
                k,
                state,
                q_names,
                action_names,
                vs=vs,
                options=options,
                q_realised=None if verification is None else verification.realised[k],
                chosen=None if own_choice else int(values.chosen[k]),
                uncertain=unc.comparison[k] if unc.comparison.any() else None,
                unresolved=unc.types[k] if unc.types.any() else None,
                uncertainty=_finite(unc.bound_total),
                horizon=label,
                decider=agent_noun(agent.spec),
            )
        )
        if horizon_s is not None:
            instants[-1]["spread"] = _floats(values.spread[k])
        if values.commands is not None:  # what the actor commanded, in the action's unit
            space = agent.spec.continuous_action
            own = [float(v) for v in values.commands[k, 0]]
            instants[-1]["command"] = {
                "values": own, "unit": space.unit,
                "text": ", ".join(f"{v:+.3g} {space.unit}" for v in own)}

    segs = []
    for i, (a, b) in enumerate(segments, start=1):
        first, end = segment_steps(flight, float(a), float(b))
        manoeuvre = {} if own_choice else {
            "chosen": values.chosen[first:end], "uncertain": unc.comparison[first:end],
            "unresolved": unc.types[first:end]}
        segs.append(
            explain_segment(values.q[first:end], a, b, first, end, q_names, options,
                            label=roman(i), **manoeuvre)
        )

    summary = agent_summary(agent)
    notes = _notes(agent.decomposed, summary["method"], instants, flight, action_names)
    return {
        "schema": SCHEMA,
        "agent": {
            "path": None if agent.path is None else str(agent.path),
            # what a person calls it: a shipped agent's name, else its path
            "name": shipped_name(agent.path) or (None if agent.path is None else str(agent.path)),
            "method": summary["method"],
            "decomposed": bool(agent.decomposed),
            "aircraft": agent.spec.aircraft or None,  # the model flown (the spec's words)
            "seed": summary.get("seed"),
            "episodes": summary.get("episodes"),
            "env_steps": summary.get("env_steps"),
            "version": summary.get("version"),
            "created": summary.get("created"),
        },
        "reference": {
            "name": flight.reference,
            "given_as": str(reference) if reference is not None else flight.reference,
            "duration_s": float(flight.n_steps * flight.dt_s),
            "dt_s": float(flight.dt_s),
            "n_decisions": int(flight.n_steps),
        },
        "reward_names": list(agent.reward_names),
        "q_names": list(q_names),
        "action_names": list(action_names),
        "limits": agent.spec.limit_values(),
        "options": options.to_dict()
        | {
            "vs_action": None if vs is None else int(vs),
            "vs_action_name": None if vs is None else action_names[int(vs)],
        },
        "verified": verification is not None,
        "horizon": {
            "key": manoeuvre_values.horizon_key(horizon_s),
            "seconds": float(flight.dt_s) if horizon_s is None else float(horizon_s),
            "steps": int(values.horizon_steps),
            "name": manoeuvre_values.horizon_name(horizon_s, flight.dt_s),
            "learned": list(agent.horizons_s),
            # the calibrated bounds (docs/manoeuvres.md); null where the agent is not
            # calibrated, or where no size of difference made its sign trustworthy
            "calibrated": unc.bound_types is not None,
            "uncertainty_total": _finite(unc.bound_total),
            "uncertainty_per_type": (None if unc.bound_types is None
                                     else [_finite(b) for b in unc.bound_types]),
        },
        "instants": instants,
        "segments": segs,
        "notes": notes,
        "figures": [],
    }


def at_instants(report: dict, flight: Flight, times_s: Sequence[float]) -> dict:
    """The report of ``times_s`` taken from a report that explains their decisions already.

    ``report`` is an :func:`explain_flight` report of ``flight`` whose instants include the
    decision nearest each time (e.g. one per decision). The result equals
    ``explain_flight(agent, flight, times_s, ...)`` with the same other arguments, without
    computing anything again: each time maps to its nearest decision (Flight.step_at), whose
    entry is copied with ``t_requested_s`` set to the time asked for; the notes are those of
    the chosen instants. Nothing of ``report`` is shared with the result.
    """
    if not times_s:
        raise ValueError("give at least one time to explain")
    by_step = {inst["step"]: inst for inst in report["instants"]}
    instants = []
    for t in times_s:
        k = _step_of(flight, t)
        if k not in by_step:
            raise ValueError(f"--at {float(t):g}: the report does not explain decision {k}")
        inst = copy.deepcopy(by_step[k])
        inst["t_requested_s"] = float(t)
        instants.append(inst)
    out = {key: copy.deepcopy(value) for key, value in report.items() if key != "instants"}
    out["instants"] = instants
    ag = report["agent"]
    out["notes"] = _notes(ag["decomposed"], ag["method"], instants, flight,
                          report["action_names"])
    return {key: out[key] for key in report}


def explain(
    agent: TrainedAgent, reference: str, times_s: Sequence[float] | None = None, **kwargs
) -> tuple[Flight, dict]:
    """Fly ``agent`` through ``reference`` and explain it (times default to the thesis's)."""
    flight = fly(agent, reference)
    if times_s is None:
        times_s = default_times(flight.reference)
    return flight, explain_flight(agent, flight, times_s, reference=reference, **kwargs)


def default_times(reference_name: str) -> tuple[float, ...]:
    """The thesis's instants for a built-in scenario; an error for other references."""
    if reference_name not in THESIS_INSTANTS_S:
        raise ValueError(
            f"give --at TIMES for reference {reference_name!r} (only the built-in scenarios "
            f"have default instants: {', '.join(THESIS_INSTANTS_S)})"
        )
    return THESIS_INSTANTS_S[reference_name]
