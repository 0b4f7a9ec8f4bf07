"""What an agent believes about manoeuvres along a flight, and how sure it may be of it.

An explanation at horizon h compares, at decision k, the agent's plan (its greedy policy from
s_k, whose first action is the one it took) with holding each other action a for h seconds
and then following the plan. The values are laid out as the one-step Q-values are, [k, a, C],
so every explanation function reads them unchanged: at the chosen action the plan's value
V_c(s_k), at every other action V_c(s_k) - D_c(s_k, a, h), D the agent's learned gap
(agents/drdqn/manoeuvres.py), held to the sign of the type's reward range (a penalty type's value is
never positive). The horizon None is the thesis's comparison, one step (a taken once,
then the plan): the one-step Q-values themselves.

Honest confidence: a comparison is *uncertain* when its total difference lies within the
agent's own uncertainty, and a reward type is *unresolved* in it when its difference does;
the uncertainty is the larger of an error bound measured against simulation on training-
family flights (`calibrate`, stored in the agent file) and, for an ensemble, `SPREAD_Z`
times the spread of its members. An uncertain comparison is not stated as a reason; an
unresolved type is never named in MSX.

A continuous command (SAC-D) has no list of actions: its candidates are its plan (index 0,
the actor's command, taken) and commands held for h (`held_commands`, `DEFAULT_COMMANDS`
in the action's unit, within its bounds): the elevator held (0 deg/s) and moved at -1 and
+1 deg/s, i.e. by 1 deg over the default 1 s. The same candidates at every horizon, the
one-step comparison included (each taken once, its value the critics').
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ERROR_BOUNDS_KEY = "manoeuvre_error_bounds"  # agent meta: calibrate()'s bounds by horizon
STEP_KEY = "step"  # the one-step comparison's key and name
SPREAD_Z = 2.0  # an ensemble's difference is uncertain within 2 standard deviations
# A continuous agent's alternatives, held: commands in the action's unit (a rate: 0 holds
# the elevator; +-1 deg/s move it 1 deg over the default 1 s horizon).
DEFAULT_COMMANDS = (0.0, -1.0, 1.0)


def horizon_key(horizon_s: float | None) -> str:
    return STEP_KEY if horizon_s is None else f"{horizon_s:g}"


def horizon_name(horizon_s: float | None, dt_s: float | None) -> str:
    """How outputs name a horizon: '1 s', or 'one step (0.05 s)' for the thesis's."""
    if horizon_s is None:
        return "one step" + ("" if dt_s is None else f" ({dt_s:g} s)")
    return f"{horizon_s:g} s"


def parse_horizon(text: str | float | None) -> float | None:
    """--horizon: seconds (a positive number), or 'step' for the one-step comparison."""
    if text is None or (isinstance(text, str) and text.strip().lower() == STEP_KEY):
        return None
    try:
        h = float(text)
    except (TypeError, ValueError):
        raise ValueError(
            f"--horizon {text!r}: give seconds (e.g. --horizon 1) or 'step' for the "
            "one-step comparison"
        ) from None
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"--horizon {text!r}: a horizon must be a positive number of seconds")
    return h


def default_horizon(agent) -> float | None:
    """The agent's default explanation horizon: its configured one, else its longest, else
    the one-step comparison (an agent without manoeuvre heads)."""
    if not agent.horizons_s:
        return None
    configured = agent.config.agent.manoeuvres.default_horizon_s
    return configured if configured is not None else max(agent.horizons_s)


def check_horizon(agent, horizon_s: float | None) -> None:
    """ValueError naming the agent's horizons unless it has learned values at `horizon_s`."""
    if horizon_s is None or horizon_s in agent.horizons_s:
        return
    have = ", ".join(f"{h:g}" for h in agent.horizons_s)
    raise ValueError(
        f"--horizon {horizon_s:g}: the agent has learned no manoeuvre values at {horizon_s:g} s "
        + (f"(its horizons: {have} s, or 'step')" if have else
           "(it has no manoeuvre heads: only 'step', the one-step comparison; train one with "
           "agent.manoeuvres.horizons_s, docs/manoeuvres.md)")
    )


@dataclass(frozen=True)
class ManoeuvreValues:
    """The agent's values along a flight at one horizon, [n + 1, A, C] (see module doc)."""

    q: np.ndarray  # [n + 1, A, C]
    spread: np.ndarray  # [n + 1, A, C] ensemble standard deviation (0 at the plan, 1 member)
    spread_total: np.ndarray  # [n + 1, A] that of the total difference
    chosen: np.ndarray  # [n + 1] the plan's first action
    horizon_s: float | None
    horizon_steps: int
    # a continuous agent's candidates [n + 1, A, d] (its plan's command first); None: discrete
    commands: np.ndarray | None = None
    names: tuple[str, ...] | None = None  # a continuous agent's candidates' names


def held_commands(space, commands=DEFAULT_COMMANDS) -> np.ndarray:
    """[len(commands), d]: each alternative command (the action's unit, every dimension the
    same) within the bounds of `space`."""
    values = np.array([[c] * space.dim for c in commands], np.float64)
    return np.clip(values, np.asarray(space.low), np.asarray(space.high))


def candidate_names(space, commands=DEFAULT_COMMANDS) -> tuple[str, ...]:
    """Names of a continuous agent's candidates: "command" (the plan's own), then each held
    command in the action's unit ("0 deg/s": the elevator held)."""
    return ("command", *(" ".join(f"{v:+g}" if v else "0" for v in row) + f" {space.unit}"
                         for row in held_commands(space, commands)))


def _learned_continuous(agent, flight, horizon_s, commands) -> ManoeuvreValues:
    obs = np.asarray(flight.obs, np.float32)
    space = agent.spec.continuous_action
    own = np.asarray(agent.act(obs), np.float64)[:, None, :]  # [n + 1, 1, d]
    held = np.broadcast_to(held_commands(space, commands), (own.shape[0], len(commands),
                                                            space.dim))
    cands = np.concatenate([own, held], axis=1)  # the plan's command first
    names = candidate_names(space, commands)
    chosen = np.zeros(own.shape[0], int)
    q = np.asarray(agent.q(obs, cands.astype(np.float32)), np.float64)  # one step each
    if horizon_s is None:
        zeros = np.zeros_like(q)
        return ManoeuvreValues(q, zeros, zeros[..., 0], chosen, None, 1, cands, names)
    gaps = np.asarray(agent.plan_gaps(obs, horizon_s, cands.astype(np.float32)),
                      np.float64)  # [n + 1, E, A, C]
    return _with_gaps(agent, q[:, 0], gaps, chosen, horizon_s, cands, names)


def _with_gaps(agent, value, gaps, chosen, horizon_s, commands=None, names=None):
    """The values V - D [n + 1, A, C] from the plan's value [n + 1, C] and the gaps."""
    rows = np.arange(value.shape[0])
    values = value[:, None, :] - gaps.mean(1)
    # a held manoeuvre earns what any action sequence can: a type whose rewards are never
    # positive (its range in the spec) has no positive value, and the reverse
    signs = np.asarray(agent.q_signs)
    values = np.where(signs < 0, np.minimum(values, 0.0), values)
    values = np.where(signs > 0, np.maximum(values, 0.0), values)
    values[rows, chosen] = value
    spread = gaps.std(1)
    spread_total = gaps.sum(-1).std(1)
    spread[rows, chosen] = 0.0
    spread_total[rows, chosen] = 0.0
    dt = float(agent.spec.dt_s or 1.0)
    return ManoeuvreValues(values, spread, spread_total, chosen, horizon_s,
                           int(round(horizon_s / dt)), commands, names)


def learned(agent, flight, horizon_s: float | None,
            commands=DEFAULT_COMMANDS) -> ManoeuvreValues:
    """The agent's manoeuvre values along `flight` (its recorded observations and Q);
    `commands`: a continuous agent's held alternatives (module doc)."""
    check_horizon(agent, horizon_s)
    if agent.continuous:
        return _learned_continuous(agent, flight, horizon_s, commands)
    q = np.asarray(flight.q, np.float64)
    chosen = np.concatenate([np.asarray(flight.action), [int(np.argmax(q[-1].sum(-1)))]])
    rows = np.arange(q.shape[0])
    if horizon_s is None:
        zeros = np.zeros_like(q)
        return ManoeuvreValues(q, zeros, zeros[..., 0], chosen, None, 1)
    gaps = np.asarray(agent.plan_gaps(np.asarray(flight.obs, np.float32), horizon_s),
                      np.float64)  # [n + 1, E, A, C]
    return _with_gaps(agent, q[rows, chosen], gaps, chosen, horizon_s)


@dataclass(frozen=True)
class Uncertainty:
    comparison: np.ndarray  # [n + 1, A] bool: the total difference is within the uncertainty
    types: np.ndarray  # [n + 1, A, C] bool: that type's difference is
    bound_total: float | None  # the calibrated bound of this horizon (None: not calibrated)
    bound_types: tuple[float, ...] | None


def error_bounds(agent, horizon_s: float | None) -> dict | None:
    """The calibrated bounds of `horizon_s` stored in the agent file, or None."""
    return (agent.meta.get(ERROR_BOUNDS_KEY) or {}).get("horizons", {}).get(
        horizon_key(horizon_s))


def bound_sizes(bounds: dict | None, n_types: int) -> tuple[np.ndarray, float]:
    """(per-type bounds [C], the total's) of a horizon's stored bounds; a bound of None (no
    size of difference made the agent's sign trustworthy) is infinite, no bounds are zero."""
    if bounds is None:
        return np.zeros(n_types), 0.0
    trust = lambda b: np.inf if b is None else float(b)  # noqa: E731
    b_types = np.array([trust(b) for b in bounds["per_type"]])
    if b_types.shape != (n_types,):
        raise ValueError(
            f"the agent file's {ERROR_BOUNDS_KEY} name {b_types.size} types, the agent "
            f"{n_types}: calibrate it again (xrlflight calibrate)"
        )
    return b_types, trust(bounds["total"])


def within_bounds(delta, spread, spread_total, b_types, b_total):
    """(comparison [...], types [..., C]): the differences delta [..., C] whose total, and
    each type's, lies within its bound or SPREAD_Z times the ensemble's spread."""
    delta = np.asarray(delta)
    comparison = np.abs(delta.sum(-1)) <= np.maximum(b_total, SPREAD_Z * spread_total)
    types = np.abs(delta) <= np.maximum(b_types, SPREAD_Z * np.asarray(spread))
    return comparison, types


def uncertainty(agent, values: ManoeuvreValues) -> Uncertainty:
    """Which comparisons and types lie within the agent's uncertainty (module doc); none for
    an agent with neither a calibration nor an ensemble."""
    q, chosen = values.q, values.chosen
    rows = np.arange(q.shape[0])
    delta = q[rows, chosen][:, None, :] - q  # [n + 1, A, C]
    bounds = error_bounds(agent, values.horizon_s)
    b_types, b_total = bound_sizes(bounds, q.shape[-1])
    comparison, types = within_bounds(delta, values.spread, values.spread_total, b_types,
                                      b_total)
    comparison[rows, chosen] = False
    types[rows, chosen] = False
    if bounds is None and not values.spread.any():
        comparison[:] = False
        types[:] = False
    return Uncertainty(
        comparison, types, None if bounds is None else b_total,
        None if bounds is None else tuple(float(b) for b in b_types),
    )
