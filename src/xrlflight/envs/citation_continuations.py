"""Continuations of a pitch flight's reference: the futures its agent cannot tell apart.

For the pitch task (`pitch_task`) on every aircraft: its parameters hold the reference tables
(`PitchParams.theta_ref_rad`, `change_step`, `change_value_rad`).

An agent's observation determines the reference only up to some step ("known until"): with
the thesis observation, the current step (theta_error reads theta_ref now); with the tracking
observation, its flight plan shows up to `preview_changes` changes within `preview_horizon_s`,
so the reference is known `preview_horizon_s` ahead, or up to the last change it shows when
all `preview_changes` slots are taken (a further change may follow it at once); with the
lookahead observation, up to its longest lead (it reads theta_ref there; between the leads
the reference is not seen, and a flight whose reference moves between them is taken as known
there all the same: the continuations keep the flown values up to the longest lead). After that,
one recorded flight's reference is one draw of many: the right target of a Q-value is the
value averaged over the futures the agent was trained on, given what it saw
(`xrlflight.flights.verify`'s expected mode).

A continuation for decision i keeps the flown reference up to its known step and draws the
rest from the agent's training profiles (its configuration's `reference`):

- consistent draws (exact): the training profiles that agree with the flown reference up to
  the known step, taken in turn (with 2 consistent profiles and an even K, each is half the
  draws). The thesis agent on scenario 1 for t < 15 s: the 50/50 mixture of both scenarios.
  Used where the training set has fewer than K profiles and one agrees, or K or more agree.
- spliced draws (otherwise: a profile that is not itself a training profile, flown by an
  agent of the family, whose 4096 profiles stand for a continuous distribution): training
  profile p's changes after the known step, appended to the flown reference: theta_ref stays
  at its known value until p's first change after the known step, then follows p. The
  draws are the same K training profiles for every decision (common random numbers across
  actions and decisions). This keeps the family's levels and change times; it does not
  condition the number of changes on those already flown.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs.references import change_tables
from xrlflight.envs.shapes import training_profiles

# A training profile agrees with the flown reference to within this (float32 resolution of a
# reference; profile levels are 0.01 deg = 1.7e-4 rad apart at the finest).
MATCH_ATOL_RAD = 1e-6


@dataclass(frozen=True)
class Continuations:
    """K continuations of every decision of a flight, ready to roll out.

    params: the environment parameters holding every continuation's reference; states: the
    decisions' start states with their reference replaced (leaves [n, K, ...]): their
    observations equal the recorded ones; draw_id [n, K]: equal ids at one decision are the
    same continuation (roll it out once); exact [n]: the draws are training profiles
    consistent with the flight (True) or spliced (False); known_until_step [n].
    """

    params: Any
    states: Any
    draw_id: np.ndarray
    exact: np.ndarray
    known_until_step: np.ndarray


def known_until_step(steps: np.ndarray, change_step: np.ndarray, params) -> np.ndarray:
    """The last step whose theta_ref the observation at each decision step determines.

    steps [n]: decision steps; change_step [m]: the flown profile's change steps (ascending,
    padded past the end).
    """
    n_max = params.max_steps
    if params.observation == "lookahead":  # theta_ref is shown up to the longest lead
        return np.minimum(steps + max(params.lookahead_steps), n_max)
    if params.observation != "tracking":
        return np.minimum(steps, n_max)
    horizon = int(np.floor(params.preview_horizon_s / params.dt_s + 1e-9))
    real = change_step[change_step <= n_max]
    known = np.minimum(steps + horizon, n_max)
    for i, k in enumerate(steps):
        ahead = real[(real > k) & (real <= k + horizon)]
        if ahead.size >= params.preview_changes:  # every slot taken: known to the last one
            known[i] = ahead[params.preview_changes - 1]
    return known


def spliced(actual: np.ndarray, draw: np.ndarray, known: int) -> np.ndarray:
    """The flown reference up to step `known`, then `draw`'s changes after it."""
    out = actual.copy()
    out[known + 1 :] = actual[known]
    after = np.flatnonzero(np.diff(draw[known:]) != 0)  # draw changes at known + 1 + after
    if after.size:
        first = known + 1 + int(after[0])
        out[first:] = draw[first:]
    return out


@functools.lru_cache(maxsize=4)
def make_continuations(training_config):
    """The continuation function of an agent trained with `training_config` (its env
    config, with `reference` and `family`): `fn(env, states, k, seed) -> Continuations` for
    a flight of `env` whose decisions start in `states` (leaves [n, ...], with `step` and
    `profile`). Cached per configuration: the training profiles and their sampled bank are
    built once for every flight verified (a suite).
    """
    banks: dict[tuple[float, int], np.ndarray] = {}
    drawn: list = []  # the training profiles, resolved once ("shapes": the flight's aircraft)

    def continuations(env, states, k: int, seed: int = 0) -> Continuations:
        if k < 1:
            raise ValueError(f"the number of continuations must be at least 1, got {k}")
        if not drawn:
            drawn.append(training_profiles(training_config, env))
        training = drawn[0]
        params = env.params
        n_steps = params.max_steps
        grid = (float(params.dt_s), int(n_steps))
        if grid not in banks:
            banks[grid] = np.stack([np.deg2rad(p.sample(*grid)) for p in training]).astype(
                np.asarray(params.theta_ref_rad).dtype).astype(np.float64)
        bank = banks[grid]
        steps = np.asarray(states.step)
        profiles = np.asarray(states.profile)
        if np.unique(profiles).size != 1:
            raise ValueError("continuations are drawn for one flight (one reference profile)")
        table = np.asarray(params.theta_ref_rad, dtype=np.float64)
        actual = table[profiles[0]]
        change_step = np.asarray(params.change_step)[profiles[0]]
        known = known_until_step(steps, change_step, params)
        # training profile p agrees with the flown reference up to step kn iff it first
        # differs from it after kn
        differs = np.abs(bank - actual) > MATCH_ATOL_RAD
        first_diff = np.where(differs.any(1), differs.argmax(1), n_steps + 1)
        rng = np.random.default_rng(seed)
        picks = rng.choice(bank.shape[0], size=k, replace=bank.shape[0] < k)
        rows: list[np.ndarray] = []
        index: dict[bytes, int] = {}

        def row_of(ref: np.ndarray) -> int:
            key = ref.astype(np.float32).tobytes()
            if key not in index:
                index[key] = len(rows)
                rows.append(ref)
            return index[key]

        draw_id = np.zeros((steps.size, k), np.int64)
        exact = np.zeros(steps.size, bool)
        for i, kn in enumerate(known):
            agree = np.flatnonzero(first_diff > kn)
            # A training set smaller than K (the thesis's two scenarios) is conditioned on
            # exactly; a larger one (the family's bank) needs K agreeing profiles, else it is
            # a sample of a continuous family that no finite bank conditions on.
            if agree.size and (agree.size >= k or bank.shape[0] < k):
                exact[i] = True
                draws = [bank[agree[j % agree.size]] for j in range(k)]
            else:
                draws = [spliced(actual, bank[p], int(kn)) for p in picks]
            draw_id[i] = [row_of(d) for d in draws]
        refs = np.stack(rows)
        change_step_k, change_value_k = change_tables(refs)
        f = lambda a: jnp.asarray(a, dtype=params.theta_ref_rad.dtype)  # noqa: E731
        new_params = dataclasses.replace(
            params,
            theta_ref_rad=f(refs),
            change_step=jnp.asarray(change_step_k, jnp.int32),
            change_value_rad=f(change_value_k),
        )
        start = jax.tree_util.tree_map(
            lambda a: np.repeat(np.asarray(a)[:, None], k, axis=1), states
        )
        start = dataclasses.replace(start, profile=draw_id.astype(np.int32))
        return Continuations(new_params, start, draw_id, exact, known)

    return continuations
