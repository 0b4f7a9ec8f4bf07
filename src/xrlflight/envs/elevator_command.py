"""The pitch task's elevator command and what it costs: the thesis's discrete increments or a
continuous rate command, and the optional elevator-activity reward type.

Two commands (`PitchTaskConfig.elevator_command`):

- "increments" (the default, the thesis's): an integer action picks one of
  `action_deltas_deg`, added to the elevator each step;
- "rate": a float action [1] is the elevator rate in deg/s, clipped to
  +-`elevator_rate_limit_deg_s` (default 2 deg/s, the largest increment 0.1 deg per 0.05 s
  step, so the three increments are the points -limit, 0, +limit of the continuous range).
  The spec's `continuous_action` says so. A rate task still takes the integer increments
  (the dtype decides, at trace time), so the PID baseline flies it exactly as before.

Either way the new deflection is saturated by `elevator_limits_deg`. A rate rather than a
position command: the actuator stays rate-limited as in the discrete task, the observation
(which holds the elevator) stays Markov, the discrete task is a special case of it, and the
activity penalty below is the command itself; a position command would let the elevator jump
across its travel in one step, and the linear model passes a deflection straight into the
load factor (its D term).

The activity type (`RewardConfig.activity_per_deg_s` > 0; off by default, so the shipped
tasks keep three types): r = -w |delta_e(t+1) - delta_e(t)| / dt_s in deg/s, on the step that
moved the elevator (after saturation: what the actuator did), never positive and not
magnified above the altitude break (it is actuator work, not a flight condition).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs.spec import ContinuousAction, RewardType

ELEVATOR_COMMANDS = ("increments", "rate")
ACTIVITY_NAME = "elevator activity"
ACTIVITY_COLOUR = "#8c564b"
RATE_NAME = "elevator rate"


def check_command(config) -> None:
    """ValueError naming the setting for a command or an activity weight that cannot be used."""
    if config.elevator_command not in ELEVATOR_COMMANDS:
        raise ValueError(f"elevator_command must be one of {', '.join(ELEVATOR_COMMANDS)}, got "
                         f"{config.elevator_command!r}")
    limit = config.elevator_rate_limit_deg_s
    if not (np.isfinite(limit) and limit > 0):
        raise ValueError(f"elevator_rate_limit_deg_s must be a finite number > 0, got {limit!r}")
    w = config.reward.activity_per_deg_s
    if not (np.isfinite(w) and w >= 0):
        raise ValueError(f"reward.activity_per_deg_s must be a finite number >= 0 (0: no "
                         f"activity type), got {w!r}")


def continuous_action(config) -> ContinuousAction | None:
    """The spec's continuous action of a "rate" task (the elevator rate, deg/s), else None."""
    if config.elevator_command != "rate":
        return None
    limit = float(config.elevator_rate_limit_deg_s)
    return ContinuousAction(names=(RATE_NAME,), low=(-limit,), high=(limit,), unit="deg/s")


def max_rate_deg_s(config) -> float:
    """The fastest the elevator can move in one step (deg/s): the rate limit, or the largest
    increment per step, whichever an action can ask."""
    inc = max(abs(d) for d in config.action_deltas_deg) / config.dt_s
    return max(inc, float(config.elevator_rate_limit_deg_s)) if config.elevator_command == "rate" \
        else inc


def activity_type(config) -> RewardType | None:
    """The activity reward type of the spec (its range from the fastest possible step), or None
    where the task has none."""
    w = config.reward.activity_per_deg_s
    if not w:
        return None
    return RewardType(ACTIVITY_NAME, ACTIVITY_COLOUR, -w * max_rate_deg_s(config), 0.0,
                      f"actuator work: -{w:g} per deg/s of elevator rate")


def elevator_change_rad(action, params) -> jax.Array:
    """The elevator change an action asks for in one step (rad, before saturation): the
    increment of an integer action, or rate x dt_s of a float action [1] (rate task only)."""
    action = jnp.asarray(action)
    if jnp.issubdtype(action.dtype, jnp.integer):
        return params.action_deltas_rad[action]
    if params.elevator_command != "rate":
        raise TypeError(
            f"this pitch task takes integer action indices (got a {action.dtype} action); "
            "give elevator_command = \"rate\" for a continuous elevator-rate command"
        )
    limit = params.rate_limit_deg_s
    rate_deg_s = jnp.clip(jnp.reshape(action, ()), -limit, limit)
    return (jnp.deg2rad(rate_deg_s) * params.dt_s).astype(params.action_deltas_rad.dtype)


def with_activity(reward: jax.Array, delta_e_old_rad, delta_e_new_rad, params) -> jax.Array:
    """The reward vector with the activity type appended where the task has one (module doc)."""
    if not params.activity_per_deg_s:
        return reward
    rate_deg_s = jnp.rad2deg(jnp.abs(delta_e_new_rad - delta_e_old_rad)) / params.dt_s
    r_act = (-params.activity_per_deg_s * rate_deg_s).astype(reward.dtype)
    return jnp.concatenate([reward, jnp.reshape(r_act, (1,))])
