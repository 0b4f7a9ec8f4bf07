"""The agent's error bounds, measured against simulation on flights of its training family.

For every horizon the agent can explain (its learned manoeuvre horizons and the one-step
comparison), `measure_bounds` flies profiles of the agent's own training family (never an
evaluation profile) and verifies them in the expected mode. Over every comparison of the plan
with an alternative it then finds, for the total difference and for each reward type's, the
smallest size tau such that among the comparisons whose learned difference is at least tau in
size, the learned sign disagrees with the simulated one on at most a share `alpha` (a
selective-prediction threshold: below it the agent's sign cannot be trusted to that level).
A difference smaller than its threshold lies within the agent's uncertainty: the comparison is
marked uncertain (total) or the type unresolved (flights/manoeuvre_values.py).

A type's threshold over every comparison is not yet one over the comparisons that *name* it:
MSX names a type where the other types leave the choice to it, and those are the comparisons
whose sign is hardest (the elevator-activity type of a policy that holds: 2 % of its signs
wrong overall, 17 % where named). So each type's threshold is then raised until, among the
stated comparisons naming it under every type's threshold, its sign is wrong on at most a share
`alpha` too, repeated until no threshold moves (they only rise, so this ends). The
`quantile` of the absolute errors is recorded beside, for reading. `calibrate_agent` writes
the bounds into the agent file's metadata (atomically), so every command that loads the
agent reads them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from xrlflight.envs import registry, shapes
from xrlflight.envs.references import resolve_profiles
from xrlflight.explain import THESIS, stated_masks
from xrlflight.flights import manoeuvre_values
from xrlflight.flights.flight import fly
from xrlflight.flights.manoeuvre_values import ERROR_BOUNDS_KEY, horizon_key
from xrlflight.flights.truth_metrics import comparisons
from xrlflight.flights.verify import verify_flight
from xrlflight.runs import checkpoint
from xrlflight.runs.agent_file import TrainedAgent

MAX_PROFILES = 256  # a bound on the work asked for (each profile is one verified flight)
MAX_ROUNDS = 50  # raising the named thresholds; each round raises one at least, or ends


def training_profiles(agent: TrainedAgent, count: int):
    """The first `count` profiles of the agent's training references (its family)."""
    if not agent.spec.references:
        raise ValueError(f"the {agent.spec.name} environment flies no reference profiles")
    field = registry.entry(agent.config.env).reference_field
    cfg = agent.config.env_config
    if getattr(cfg, field) == shapes.SHAPES:  # drawn within the aircraft's limits: its env
        profiles = shapes.training_profiles(cfg, registry.make_env(agent.config.env, cfg))
    else:
        profiles = resolve_profiles(getattr(cfg, field), getattr(cfg, "family", None))
    return profiles[: max(1, count)]


def sign_threshold(predicted: np.ndarray, verified: np.ndarray, alpha: float) -> float | None:
    """The smallest tau >= 0 such that the comparisons with |predicted| >= tau have a sign
    different from `verified` on at most a share alpha; None where no tau qualifies (the
    agent's sign is never trusted to that level)."""
    size = np.abs(np.asarray(predicted, float)).ravel()
    wrong = (np.sign(np.round(predicted, 9)) != np.sign(np.round(verified, 9))).ravel()
    levels, inverse = np.unique(-size, return_inverse=True)  # distinct sizes, largest first
    n_at = np.bincount(inverse, minlength=levels.size)
    wrong_at = np.bincount(inverse, weights=wrong, minlength=levels.size)
    rate = np.cumsum(wrong_at) / np.cumsum(n_at)  # over every comparison of size >= level
    ok = np.flatnonzero(rate <= alpha)
    return None if ok.size == 0 else float(-levels[ok[-1]])


def named_thresholds(pred: np.ndarray, real: np.ndarray, scale: np.ndarray,
                     spread: np.ndarray, spread_total: np.ndarray, tau: list,
                     alpha: float) -> list:
    """`tau` (per type, then the total, as `sign_threshold` found them) with each type's
    threshold raised until its sign is wrong on at most a share `alpha` of the stated
    comparisons naming it (module doc). pred, real and spread [K, C], scale and spread_total
    [K]: the learned and simulated differences of K comparisons, the alarm's yardstick and the
    ensemble's spread (zero without one)."""
    tau = list(tau)
    n_types = pred.shape[1]
    for _ in range(MAX_ROUNDS):
        b_types, b_total = manoeuvre_values.bound_sizes(
            {"per_type": tau[:-1], "total": tau[-1]}, n_types)
        uncertain, unresolved = manoeuvre_values.within_bounds(
            pred, spread, spread_total, b_types, b_total)
        m = stated_masks(pred, scale=scale, options=THESIS, uncertain=uncertain,
                         unresolved=unresolved)
        named = (m.plus | m.minus) & m.stated[:, None]
        new = list(tau)
        for c in range(n_types):
            if tau[c] is None or not named[:, c].any():
                continue
            size = np.abs(pred[named[:, c], c])
            t = sign_threshold(pred[named[:, c], c], real[named[:, c], c], alpha)
            if t is None:
                new[c] = None
            elif (size < t).any():  # a bound leaves unresolved what is within it
                new[c] = max(tau[c], float(size[size < t].max()))
        if new == tau:
            return tau
        tau = new
    raise RuntimeError(f"the named thresholds did not settle in {MAX_ROUNDS} rounds")


def measure_bounds(agent: TrainedAgent, *, profiles: int = 8, continuations: int = 8,
                   alpha: float = 0.02, quantile: float = 0.9, seed: int = 0) -> dict:
    """The error bounds of every horizon of `agent` (module doc), as stored in its file."""
    if not 1 <= profiles <= MAX_PROFILES:
        raise ValueError(f"--profiles must be between 1 and {MAX_PROFILES}, got {profiles}")
    for name, x in (("--alpha", alpha), ("--quantile", quantile)):
        if not 0 < x < 1:
            raise ValueError(f"{name} must lie strictly between 0 and 1, got {x}")
    # bounds first unset: the errors are those of the raw learned values
    raw = dataclasses.replace(
        agent, meta={k: v for k, v in agent.meta.items() if k != ERROR_BOUNDS_KEY}
    )
    flights = [fly(raw, p) for p in training_profiles(agent, profiles)]
    out = {}
    for horizon in (None, *agent.horizons_s):
        pred, real, scale, spread, spread_total = [], [], [], [], []
        for flight in flights:
            learned = manoeuvre_values.learned(raw, flight, horizon)
            v = verify_flight(raw, flight, mode="expected", continuations=continuations,
                              seed=seed, horizon_s=horizon, learned=learned)
            steps, alts, d_pred, s_pred = comparisons(v.predicted, v.greedy)
            d_real = comparisons(v.realised, v.greedy)[2]
            for d, into in ((d_pred, pred), (d_real, real)):
                into.append(np.concatenate([d, d.sum(-1, keepdims=True)], -1))
            scale.append(s_pred)  # the alarm's yardstick, of the learned values
            spread.append(learned.spread[: flight.n_steps][steps, alts])
            spread_total.append(learned.spread_total[: flight.n_steps][steps, alts])
        pred, real = np.concatenate(pred), np.concatenate(real)  # [K, C + 1]: types, total
        tau = [sign_threshold(pred[:, c], real[:, c], alpha) for c in range(pred.shape[1])]
        overall = tau[:-1]
        tau = named_thresholds(pred[:, :-1], real[:, :-1], np.concatenate(scale),
                               np.concatenate(spread), np.concatenate(spread_total), tau, alpha)
        err = np.quantile(np.abs(pred - real), quantile, axis=0)
        out[horizon_key(horizon)] = {
            "per_type": tau[:-1],
            "total": tau[-1],
            "per_type_over_all_comparisons": overall,
            "abs_error_quantile_per_type": [float(e) for e in err[:-1]],
            "abs_error_quantile_total": float(err[-1]),
            "comparisons": int(pred.shape[0]),
        }
    return {
        "method": "sign threshold, named",
        "alpha": alpha,
        "quantile": quantile,
        "profiles": [f.reference for f in flights],
        "continuations": continuations,
        "seed": seed,
        "q_names": list(agent.q_names),
        "horizons": out,
    }


def calibrate_agent(path: str | Path, bounds: dict) -> Path:
    """Rewrite the agent file at `path` with `bounds` in its metadata (arrays unchanged)."""
    path = Path(path)
    arrays, meta = checkpoint.read_npz(path, checkpoint.AGENT_FORMAT)
    meta = {**meta, ERROR_BOUNDS_KEY: bounds}
    return checkpoint.save_arrays(path, arrays, meta)
