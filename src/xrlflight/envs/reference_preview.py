"""What a pitch agent sees of its reference ahead: the parts of the observation after the
thesis's 8 components (`pitch_task.observe`).

Two views, each in [-1, 1] and each led by the time to go (1 at the start, 0 at the limit):

- "tracking" (`flight_plan`): the next `preview_changes` reference changes within
  `preview_horizon_s`, as (time until it, its size). Made for piecewise-constant levels: a
  ramp or a sinusoid changes every step, so three slots see 0.15 s ahead and sizes of
  hundredths of a degree.
- "lookahead" (`lookahead`): theta_ref a fixed lead time ahead minus theta_ref now, for each
  lead in `lookahead_s`, over PREVIEW_STEP_SCALE_DEG. Any shape reads the same way: a step as
  a jump between two leads, a ramp as offsets growing with the lead (its rate), a sinusoid as
  its coming swing. After the time limit the reference reads as its last value.

Pure functions of the task's state and parameters (`params.theta_ref_rad [profiles, n + 1]`,
`change_step`, `change_value_rad`; `params.lookahead_steps` static).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

# A previewed change's size, or a lead's offset, is normalised by this (deg): the largest step
# of the family.
PREVIEW_STEP_SCALE_DEG = 10.0


def _time_to_go(k: jax.Array, params) -> jax.Array:
    return jnp.reshape(1.0 - k / params.max_steps, (1,))


def flight_plan(state, params) -> jax.Array:
    """What an autopilot knows of its reference ahead, each in [-1, 1]:

    - time to go: 1 at the start, 0 at the time limit (linear);
    - for each of the next `preview_changes` reference changes within `preview_horizon_s`:
      the time until it (0 now .. 1 at the horizon) and its size, the new theta_ref minus
      the current one over PREVIEW_STEP_SCALE_DEG (clipped). A change not in view (none
      left, or beyond the horizon) reads as (1, 0): far away, no change.
    """
    k = jnp.minimum(state.step, params.max_steps)
    steps = params.change_step[state.profile]
    first = jnp.searchsorted(steps, k, side="right")
    idx = jnp.minimum(first + jnp.arange(params.preview_changes), steps.shape[0] - 1)
    in_range = (first + jnp.arange(params.preview_changes)) < steps.shape[0]
    until_s = (steps[idx] - k) * params.dt_s
    seen = in_range & (steps[idx] <= params.max_steps) & (until_s <= params.preview_horizon_s)
    now = params.theta_ref_rad[state.profile, k]
    size = (params.change_value_rad[state.profile, idx] - now) / jnp.deg2rad(
        PREVIEW_STEP_SCALE_DEG
    )
    t_feature = jnp.where(seen, until_s / params.preview_horizon_s, 1.0)
    s_feature = jnp.where(seen, jnp.clip(size, -1.0, 1.0), 0.0)
    pairs = jnp.stack([t_feature, s_feature], axis=-1).reshape(-1)
    return jnp.concatenate([_time_to_go(k, params), pairs]).astype(params.obs_scale.dtype)


def flight_plan_names(preview_changes: int) -> tuple[str, ...]:
    pairs = [(f"change{i}_in", f"change{i}_size") for i in range(1, preview_changes + 1)]
    return ("time_to_go", *(n for pair in pairs for n in pair))


def lookahead(state, params) -> jax.Array:
    """[1 + len(lookahead_steps)]: the time to go, then for each lead L (steps)
    (theta_ref[k + L] - theta_ref[k]) / PREVIEW_STEP_SCALE_DEG, clipped to [-1, 1], with the
    index held at the time limit."""
    k = jnp.minimum(state.step, params.max_steps)
    leads = jnp.asarray(params.lookahead_steps, jnp.int32)
    ahead = jnp.minimum(k + leads, params.max_steps)
    refs = params.theta_ref_rad[state.profile]
    offset = (refs[ahead] - refs[k]) / jnp.deg2rad(PREVIEW_STEP_SCALE_DEG)
    return jnp.concatenate([_time_to_go(k, params), jnp.clip(offset, -1.0, 1.0)]).astype(
        params.obs_scale.dtype
    )


def lookahead_names(lookahead_s: tuple[float, ...]) -> tuple[str, ...]:
    return ("time_to_go", *(f"theta_ref_in_{s:g}s" for s in lookahead_s))


def lookahead_steps(lookahead_s: tuple[float, ...], dt_s: float) -> tuple[int, ...]:
    """Each lead in whole steps; a lead that is not a positive whole number of steps, or a
    repeat, is refused."""
    steps = []
    for s in lookahead_s:
        n = round(s / dt_s)
        if n < 1 or abs(n * dt_s - s) > 1e-6 * max(1.0, s):
            raise ValueError(f"lookahead_s: {s:g} s is not a positive whole number of "
                             f"{dt_s:g} s steps")
        steps.append(int(n))
    if not steps or len(set(steps)) != len(steps):
        raise ValueError(f"lookahead_s needs distinct leads, got {tuple(lookahead_s)}")
    return tuple(steps)
