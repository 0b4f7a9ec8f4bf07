"""The pitch-tracking task, written once, over an aircraft.

The task (the thesis's, SPEC sections 2-3): elevator increments as actions; an observation of
the pitch error and the longitudinal state about the trim (and, for "tracking", the flight
plan ahead); three reward types (pitch tracking, load factor, altitude: `citation_rewards`);
reference profiles (`references`). It is the same on every aircraft. An aircraft
(`Aircraft`) is what differs: its trim, one step of its dynamics under an elevator
deflection, its outputs and whether its flight has ended. The Citation 500 and any other
linear model about a trim are `linear_aircraft`; the nonlinear JSBSim aircraft are
`jsbsim_pitch`.

One unit system: the task works in SI and radians, as deviations from the aircraft's trim
(outputs y = [q rad/s, V m/s, alpha rad, theta rad, h m, n g, gamma rad], `citation_model`'s
order); the configuration and the readout a person reads are in degrees and absolute values.

A pitch environment's parameters are `PitchParams` (the task's arrays, and the aircraft's
own parameters in `aircraft`) and its state `PitchState` (the aircraft's own state in
`plant`): every pitch environment shares `reset`, `step`, `physical` and `observe` here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.common.plotting import PALETTE
from xrlflight.envs import elevator_command as command
from xrlflight.envs import shapes as shape_refs
from xrlflight.envs.citation_rewards import (
    RewardConfig,
    RewardParams,
    altitude_text,
    check_reward_config,
    load_text,
    reward_vector,
)
from xrlflight.envs.core import check_task_numbers
from xrlflight.envs.reference_preview import (  # noqa: F401  (re-exported)
    PREVIEW_STEP_SCALE_DEG,
    flight_plan,
    flight_plan_names,
    lookahead,
    lookahead_names,
    lookahead_steps,
)
from xrlflight.envs.references import (
    ReferenceFamily,
    ReferenceProfile,
    change_tables,
)
from xrlflight.envs.spec import EnvSpec, Limit, RewardType, Series

REWARD_NAMES = ("theta tracking", "load factor", "altitude")
REWARD_KEYS = ("theta", "n", "h")
ACTION_DELTAS_DEG = (-0.1, 0.0, 0.1)
OBS_NAMES = ("theta_error", "q", "V", "alpha", "theta", "h", "n", "delta_e")
# Observations: "thesis" is the 8 components above; "tracking" adds what an autopilot knows of
# its flight plan: the time to go and a preview of the coming reference changes.
# "lookahead" adds the time to go and theta_ref at fixed lead times ahead (any shape).
OBSERVATIONS = ("thesis", "tracking", "lookahead")
# One colour per reward type, used by every figure and the viewer.
REWARD_COLOURS = PALETTE[:3]
YQ, YV, YALPHA, YTHETA, YH, YN, YGAMMA = range(7)  # the outputs y (citation_model's order)


@dataclass(frozen=True)
class ObservationBounds:
    """The physical range mapped linearly onto [-1, 1] for each observation component (ours).

    Values outside are clipped. theta_error and q are about zero; V, alpha, theta, h, n and
    delta_e are absolute (trim plus deviation). The defaults cover what the Citation's
    scenarios reach with margin while keeping resolution near the limits that matter (h near
    1900 m, n near 0.7 g); an aircraft trimmed elsewhere gives its own.
    """

    theta_error_deg: tuple[float, float] = (-15.0, 15.0)
    q_deg_s: tuple[float, float] = (-10.0, 10.0)
    V_m_s: tuple[float, float] = (70.0, 110.0)
    alpha_deg: tuple[float, float] = (-5.0, 12.0)
    theta_deg: tuple[float, float] = (-15.0, 20.0)
    h_m: tuple[float, float] = (1800.0, 2200.0)
    n_g: tuple[float, float] = (0.0, 2.0)
    delta_e_deg: tuple[float, float] = (-10.0, 10.0)

    def as_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) in the core's units (rad, rad/s, m/s, m, g), in OBS_NAMES order."""
        vals = [getattr(self, f) for f in self.__dataclass_fields__]
        units = [
            np.deg2rad(1),
            np.deg2rad(1),
            1.0,
            np.deg2rad(1),
            np.deg2rad(1),
            1.0,
            1.0,
            np.deg2rad(1),
        ]
        low = np.array([v[0] * u for v, u in zip(vals, units, strict=True)])
        high = np.array([v[1] * u for v, u in zip(vals, units, strict=True)])
        return low, high


@dataclass(frozen=True)
class PitchTaskConfig:
    """The pitch task in the units a person reads: what every aircraft's configuration holds.

    An aircraft's configuration is this plus its own fields (`CitationConfig`: RK4 substeps
    and perturbations; the JSBSim ones: `sim`, the aircraft and its trim). `reference` names
    the reference profiles flown: "training" (the two training tasks, one drawn per episode),
    "family", "shapes" (steps, ramps, sinusoids, doublets and 3-2-1-1 inputs within the
    aircraft's limits, envs/shapes.py), "scenario-1", "scenario-2", or a profile file; code
    may also pass a ReferenceProfile or a list of names and profiles. The rewards' altitude
    thresholds and the observation bounds are absolute: an aircraft trimmed elsewhere sets its
    own defaults.
    """

    dt_s: float = 0.05  # agent step (20 Hz)
    episode_s: float = 30.0
    action_deltas_deg: tuple[float, ...] = ACTION_DELTAS_DEG
    # Elevator travel (ours, the thesis gives none): absolute deflection, deg. Saturation holds
    # the elevator at the stop; an increment past it does nothing.
    elevator_limits_deg: tuple[float, float] = (-15.0, 15.0)
    # The command (envs/elevator_command.py): "increments" (the actions above) or "rate", a
    # continuous elevator rate within +-elevator_rate_limit_deg_s (the spec's continuous_action)
    elevator_command: str = "increments"
    elevator_rate_limit_deg_s: float = 2.0
    obs_bounds: ObservationBounds = field(default_factory=ObservationBounds)
    reward: RewardConfig = field(default_factory=RewardConfig)
    reference: str = "training"
    # The random training family that reference "family" draws from.
    family: ReferenceFamily = field(default_factory=ReferenceFamily)
    # The family of shapes that reference "shapes" draws from (envs/shapes.py).
    shapes: shape_refs.ShapeFamily = field(default_factory=shape_refs.ShapeFamily)
    observation: str = "thesis"  # thesis | tracking
    # tracking: how many coming reference changes the preview shows, and how far ahead (s).
    preview_changes: int = 3
    preview_horizon_s: float = 10.0
    # lookahead: the lead times (s, whole steps) at which theta_ref ahead is shown.
    lookahead_s: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    # A fine reading of the pitch error, appended last: tanh(theta_error / fine_error_deg), so
    # that a tenth of a degree moves the input by a tenth rather than by 1/150 of its range
    # (the error's own component spans +-15 deg). 0: no such component.
    fine_error_deg: float = 0.0

    def __post_init__(self):
        check_task_numbers(self)  # before any array is built from them

    @property
    def max_steps(self) -> int:
        return int(round(self.episode_s / self.dt_s))

    def to_dict(self) -> dict:
        return asdict(self)


TASK_FIELDS = tuple(f.name for f in dataclasses.fields(PitchTaskConfig))


def task_of(config: PitchTaskConfig) -> PitchTaskConfig:
    """The task part of an aircraft's configuration (its PitchTaskConfig fields)."""
    return PitchTaskConfig(**{n: getattr(config, n) for n in TASK_FIELDS})


def on_aircraft(config: PitchTaskConfig, target_cls: type, **aircraft):
    """`config`'s task on another aircraft: a `target_cls` configuration (a PitchTaskConfig)
    with `config`'s task fields and the aircraft's own fields from `aircraft` (the target's
    defaults for any not given). How an agent moves to another aircraft.

    The task settings that are absolute values about a trim (the observation bounds, the
    rewards' altitude thresholds) follow the aircraft where `config` left them at its own
    aircraft's defaults, so that the task reads the same about the target's trim (nothing
    changes between aircraft with the same defaults, as the Citation and the T-37)."""
    if not (isinstance(config, PitchTaskConfig) and isinstance(target_cls, type)
            and issubclass(target_cls, PitchTaskConfig)):
        target = getattr(target_cls, "__name__", target_cls)
        raise ValueError(f"a pitch task moves between pitch tasks, not from "
                         f"{type(config).__name__} to {target}")
    task = {n: getattr(config, n) for n in TASK_FIELDS}
    own, target = type(config)(), target_cls(**aircraft)
    if config.obs_bounds == own.obs_bounds:
        task["obs_bounds"] = target.obs_bounds
    r, r0 = config.reward, own.reward
    if (r.h_limit_m, r.h_break_m) == (r0.h_limit_m, r0.h_break_m):
        task["reward"] = dataclasses.replace(r, h_limit_m=target.reward.h_limit_m,
                                             h_break_m=target.reward.h_break_m)
    return target_cls(**task, **aircraft)


def check_task(config: PitchTaskConfig) -> None:
    """ValueError naming the setting for task settings no aircraft can fly."""
    if config.dt_s <= 0 or config.episode_s < config.dt_s:
        raise ValueError("need dt_s > 0 and episode_s >= dt_s")
    for name in config.obs_bounds.__dataclass_fields__:
        b_lo, b_hi = getattr(config.obs_bounds, name)
        if not b_lo < b_hi:
            raise ValueError(f"obs_bounds.{name}: low must be below high, got {(b_lo, b_hi)}")
    if len(config.action_deltas_deg) < 2:
        raise ValueError("need at least two actions")
    if config.observation not in OBSERVATIONS:
        raise ValueError(
            f"observation must be one of {', '.join(OBSERVATIONS)}, got {config.observation!r}"
        )
    lookahead_steps(config.lookahead_s, config.dt_s)  # whole, distinct steps
    if config.preview_changes < 1 or config.preview_horizon_s <= 0:
        raise ValueError(
            "need preview_changes >= 1 and preview_horizon_s > 0, got "
            f"{config.preview_changes} and {config.preview_horizon_s:g}"
        )
    check_reward_config(config.reward)
    command.check_command(config)


@dataclass(frozen=True)
class Aircraft:
    """What the task needs of an aircraft: pure functions of its own state (`plant`) and
    parameters (`PitchParams.aircraft`), hashable (a static field of the parameters).

    initial(key, params) -> plant: the trim state (the key seeds its disturbances);
    advance(plant, delta_e_rad, step, params) -> plant: one agent step with the elevator at
        delta_e_rad (deviation from trim) from agent step `step`;
    outputs(plant, delta_e_rad, step, params) -> y [7]: absolute outputs (rad, m/s, m, g);
    deviations(plant, delta_e_rad, step, params) -> y [7]: the same as deviations from trim
        (kept apart: in float32, 90 m/s plus a deviation loses the deviation's low digits);
    live(plant, step, params) -> bool or None: whether a step still moves the aircraft
        (None: always; an ended flight stays where it ended and keeps its elevator);
    ended(plant) -> int32 or None: why the flight ended (0: flying; None: it never ends);
    extras(plant, params) -> dict: readout keys of its own (e.g. bank angle, end reason);
    sensor_noise(plant, step, params) -> [q rad/s, theta rad] or None: what its sensors add.
    """

    initial: Callable
    advance: Callable
    outputs: Callable
    deviations: Callable
    live: Callable = lambda plant, step, params: None
    ended: Callable = lambda plant: None
    extras: Callable = lambda plant, params: {}
    sensor_noise: Callable = lambda plant, step, params: None


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PitchParams:
    """The task's arrays in core units (built by `make_params`), the aircraft's own."""

    aircraft: Any  # the aircraft's parameters (a pytree its functions read)
    y_trim: jax.Array  # [7] trim outputs (absolute = y_trim + deviation)
    delta_e_trim_rad: jax.Array
    delta_e_min_rad: jax.Array  # absolute
    delta_e_max_rad: jax.Array
    action_deltas_rad: jax.Array  # [num_actions]
    obs_scale: jax.Array  # [8]: obs = clip(dev * obs_scale + obs_offset, -1, 1), dev from trim
    obs_offset: jax.Array  # [8]
    theta_ref_rad: jax.Array  # [num_profiles, max_steps + 1], relative to trim pitch
    # The steps at which each profile's reference changes, ascending, padded with a step past
    # the end; and the new value there (rad, relative to trim). Read by the preview.
    change_step: jax.Array  # int32 [num_profiles, max_changes]
    change_value_rad: jax.Array  # [num_profiles, max_changes]
    reward: RewardParams
    envelope_low: jax.Array  # [len(envelope_keys)], in the readout's units
    envelope_high: jax.Array
    terminate_outside_envelope: jax.Array  # bool scalar
    model: Aircraft = field(metadata=dict(static=True))
    envelope_keys: tuple[str, ...] = field(metadata=dict(static=True))
    max_steps: int = field(metadata=dict(static=True))
    dt_s: float = field(metadata=dict(static=True))
    observation: str = field(default="thesis", metadata=dict(static=True))
    preview_changes: int = field(default=0, metadata=dict(static=True))
    preview_horizon_s: float = field(default=10.0, metadata=dict(static=True))
    lookahead_steps: tuple[int, ...] = field(default=(), metadata=dict(static=True))
    # The elevator command and the activity weight (envs/elevator_command.py)
    elevator_command: str = field(default="increments", metadata=dict(static=True))
    rate_limit_deg_s: float = field(default=2.0, metadata=dict(static=True))
    activity_per_deg_s: float = field(default=0.0, metadata=dict(static=True))
    fine_error_rad: float = field(default=0.0, metadata=dict(static=True))  # 0: none

    @property
    def num_profiles(self) -> int:
        return int(self.theta_ref_rad.shape[0])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PitchState:
    plant: Any  # the aircraft's own state
    delta_e_rad: jax.Array  # elevator deviation from trim
    step: jax.Array  # int32 agent step count, 0 at reset
    profile: jax.Array  # int32 index into params.theta_ref_rad


def make_params(
    config: PitchTaskConfig, aircraft: Aircraft, aircraft_params, y_trim: np.ndarray,
    delta_e_trim_rad: float, envelope: tuple, reference=None, dtype=None,
    terminate_outside_envelope: bool = False,
) -> PitchParams:
    """The task's parameters on an aircraft trimmed at `y_trim` (outputs, absolute) with the
    elevator at `delta_e_trim_rad`; `envelope`: the aircraft's `spec.Bound`s (checked each
    step where `terminate_outside_envelope`); reference: other than the config's own."""
    check_task(config)
    lo, hi = config.elevator_limits_deg
    if not lo < np.rad2deg(delta_e_trim_rad) < hi:
        raise ValueError(f"elevator_limits_deg {config.elevator_limits_deg} must contain trim "
                         f"(the trim elevator {np.rad2deg(delta_e_trim_rad):.3f} deg)")
    chosen = config.reference if reference is None else reference
    shapes = None  # "shapes" draws within this aircraft's limits
    if isinstance(chosen, str) and chosen == shape_refs.SHAPES:
        shapes = shape_refs.for_task(config.shapes, config.reward, y_trim[[YV, YH, YTHETA]],
                                     envelope)
    profiles = shape_refs.resolve(chosen, config.family, shapes)
    n = config.max_steps
    refs = np.stack([np.deg2rad(p.sample(config.dt_s, n)) for p in profiles])
    change_step, change_value = change_tables(refs)
    low, high = config.obs_bounds.as_arrays()
    # Normalise deviations from trim, not absolute values (see Aircraft.deviations). The trim
    # of theta_error is 0.
    trim_obs = np.array([0.0, *np.asarray(y_trim)[[YQ, YV, YALPHA, YTHETA, YH, YN]],
                         delta_e_trim_rad])
    obs_scale = 2.0 / (high - low)
    obs_offset = (trim_obs - low) * obs_scale - 1.0
    dtype = dtype or jnp.result_type(float)  # float32 unless x64
    f = lambda a: jnp.asarray(a, dtype=dtype)  # noqa: E731
    return PitchParams(
        aircraft=aircraft_params,
        y_trim=f(y_trim),
        delta_e_trim_rad=f(delta_e_trim_rad),
        delta_e_min_rad=f(np.deg2rad(lo)),
        delta_e_max_rad=f(np.deg2rad(hi)),
        action_deltas_rad=f(np.deg2rad(np.asarray(config.action_deltas_deg))),
        obs_scale=f(obs_scale),
        obs_offset=f(obs_offset),
        theta_ref_rad=f(refs),
        change_step=jnp.asarray(change_step, jnp.int32),
        change_value_rad=f(change_value),
        reward=RewardParams.from_config(config.reward),
        envelope_low=f([b.low for b in envelope]),
        envelope_high=f([b.high for b in envelope]),
        terminate_outside_envelope=jnp.asarray(terminate_outside_envelope, bool),
        model=aircraft,
        envelope_keys=tuple(b.key for b in envelope),
        max_steps=n,
        dt_s=float(config.dt_s),
        observation=config.observation,
        preview_changes=config.preview_changes if config.observation == "tracking" else 0,
        preview_horizon_s=float(config.preview_horizon_s),
        lookahead_steps=(lookahead_steps(config.lookahead_s, config.dt_s)
                         if config.observation == "lookahead" else ()),
        elevator_command=config.elevator_command,
        rate_limit_deg_s=float(config.elevator_rate_limit_deg_s),
        activity_per_deg_s=float(config.reward.activity_per_deg_s),
        fine_error_rad=float(np.deg2rad(config.fine_error_deg)),
    )


# ---- pure functions of the task ------------------------------------------------------------


def theta_ref_at(state: PitchState, params: PitchParams) -> jax.Array:
    """theta_ref (rad, absolute) at the state's step."""
    k = jnp.minimum(state.step, params.max_steps)
    return params.theta_ref_rad[state.profile, k] + params.y_trim[YTHETA]


def outputs(state: PitchState, params: PitchParams) -> jax.Array:
    """The aircraft's absolute outputs y [7] in the state."""
    return params.model.outputs(state.plant, state.delta_e_rad, state.step, params)


def physical(state: PitchState, params: PitchParams) -> dict[str, jax.Array]:
    """Everything a person reads, absolute, in degrees / SI (a dict of scalars)."""
    y = outputs(state, params)
    deg = 180.0 / jnp.pi
    theta_ref = theta_ref_at(state, params)
    return {
        "t_s": state.step * params.dt_s,
        "theta_deg": y[YTHETA] * deg,
        "theta_ref_deg": theta_ref * deg,
        "theta_error_deg": (theta_ref - y[YTHETA]) * deg,
        "q_deg_s": y[YQ] * deg,
        "V_m_s": y[YV],
        "alpha_deg": y[YALPHA] * deg,
        "h_m": y[YH],
        "n_g": y[YN],
        "gamma_deg": y[YGAMMA] * deg,
        "delta_e_deg": (state.delta_e_rad + params.delta_e_trim_rad) * deg,
        **params.model.extras(state.plant, params),
    }


def envelope_violations(state: PitchState, params: PitchParams) -> jax.Array:
    """[len(envelope)] bool: True where the state's readout is outside that bound (or not
    finite), in the envelope's order. Reads the state only: rewards and dynamics ignore it."""
    p = physical(state, params)
    v = jnp.stack([jnp.asarray(p[k], params.envelope_low.dtype) for k in params.envelope_keys])
    return ~((v >= params.envelope_low) & (v <= params.envelope_high))


def observe(state: PitchState, params: PitchParams) -> jax.Array:
    """The observation in [-1, 1]: the thesis's 8 components [theta_error, q, V, alpha, theta,
    h, n, delta_e], and for "tracking" the flight plan after them (`flight_plan`), for
    "lookahead" the reference ahead (`lookahead`; envs/reference_preview.py); last, where
    `fine_error_deg` is set, tanh(theta_error / fine_error_deg) of the error the sensors give
    (read back from the first component, exact inside its bounds)."""
    thesis = _thesis_observation(state, params)
    parts = [thesis]
    if params.observation != "thesis":
        ahead = lookahead if params.observation == "lookahead" else flight_plan
        parts.append(ahead(state, params))
    if params.fine_error_rad > 0:
        error_rad = (thesis[0] - params.obs_offset[0]) / params.obs_scale[0]
        parts.append(jnp.tanh(error_rad / params.fine_error_rad)[None])
    return parts[0] if len(parts) == 1 else jnp.concatenate(parts)


def decode_observation(obs: jax.Array, params: PitchParams) -> dict[str, jax.Array]:
    """The thesis components of an observation back in absolute units (deg, deg/s, m/s, m, g):
    what a controller that reads the same sensors as the agent sees (exact unless clipped)."""
    dev = (obs[..., :8] - params.obs_offset) / params.obs_scale
    y0 = params.y_trim
    deg = 180.0 / jnp.pi
    return {
        "theta_error_deg": dev[..., 0] * deg,
        "q_deg_s": (dev[..., 1] + y0[YQ]) * deg,
        "V_m_s": dev[..., 2] + y0[YV],
        "alpha_deg": (dev[..., 3] + y0[YALPHA]) * deg,
        "theta_deg": (dev[..., 4] + y0[YTHETA]) * deg,
        "h_m": dev[..., 5] + y0[YH],
        "n_g": dev[..., 6] + y0[YN],
        "delta_e_deg": (dev[..., 7] + params.delta_e_trim_rad) * deg,
    }


def _thesis_observation(state: PitchState, params: PitchParams) -> jax.Array:
    y_dev = params.model.deviations(state.plant, state.delta_e_rad, state.step, params)
    theta_error = (
        params.theta_ref_rad[state.profile, jnp.minimum(state.step, params.max_steps)]
        - (y_dev[YTHETA])
    )
    dev = jnp.stack(
        [theta_error, y_dev[YQ], y_dev[YV], y_dev[YALPHA], y_dev[YTHETA], y_dev[YH], y_dev[YN],
         state.delta_e_rad]
    )
    noise = params.model.sensor_noise(state.plant, state.step, params)
    if noise is not None:  # what the sensors report; rewards and readout keep the truth
        q_n, theta_n = noise
        dev = dev.at[0].add(-theta_n).at[1].add(q_n).at[4].add(theta_n)
    obs = jnp.clip(dev * params.obs_scale + params.obs_offset, -1.0, 1.0)
    if params.model.ended(state.plant) is not None:  # a diverged state ends the flight anyway
        obs = jnp.where(jnp.isfinite(obs), obs, 0.0)
    return obs


def reset(key: jax.Array, params: PitchParams) -> tuple[PitchState, jax.Array]:
    """Start at trim on a profile drawn uniformly from params.theta_ref_rad; the key also
    seeds the episode's disturbances."""
    n_profiles = params.theta_ref_rad.shape[0]
    profile = jax.random.randint(key, (), 0, n_profiles, dtype=jnp.int32)
    return reset_to_profile(profile, params, key)


def reset_to_profile(
    profile, params: PitchParams, key: jax.Array | None = None
) -> tuple[PitchState, jax.Array]:
    """Start at trim on a given profile index (key: seeds the disturbances; None: key 0)."""
    state = PitchState(
        plant=params.model.initial(jax.random.PRNGKey(0) if key is None else key, params),
        delta_e_rad=jnp.zeros((), params.y_trim.dtype),
        step=jnp.zeros((), jnp.int32),
        profile=jnp.asarray(profile, jnp.int32),
    )
    return state, observe(state, params)


def step(key: jax.Array, state: PitchState, action: jax.Array, params: PitchParams):
    """One agent step: move the elevator by the action's increment or rate (saturated;
    `elevator_command`), step the aircraft, reward the new state. Returns (state, obs,
    reward[C], terminated, truncated). The episode's end is a truncation; the aircraft's end
    (`Aircraft.ended`: a diverged JSBSim flight) and, with `terminate_outside_envelope`, a
    state outside the envelope are terminal."""
    del key  # disturbances draw from the state's own key stream (citation_disturbances)
    de_abs = state.delta_e_rad + params.delta_e_trim_rad + command.elevator_change_rad(action,
                                                                                     params)
    de_abs = jnp.clip(de_abs, params.delta_e_min_rad, params.delta_e_max_rad)
    delta_e = de_abs - params.delta_e_trim_rad
    plant = params.model.advance(state.plant, delta_e, state.step, params)
    live = params.model.live(state.plant, state.step, params)
    if live is not None:  # an ended flight keeps its elevator
        delta_e = jnp.where(live, delta_e, state.delta_e_rad)
    new = PitchState(plant=plant, delta_e_rad=delta_e, step=state.step + 1,
                     profile=state.profile)
    y = outputs(new, params)
    theta_error = theta_ref_at(new, params) - y[YTHETA]
    reward = reward_vector(theta_error, y[YN], y[YH], params.reward)
    reward = command.with_activity(reward, state.delta_e_rad, delta_e, params)
    truncated = new.step >= params.max_steps
    terminated = params.terminate_outside_envelope & jnp.any(envelope_violations(new, params))
    ended = params.model.ended(new.plant)
    if ended is not None:
        reward = jnp.where(jnp.isfinite(reward), reward, 0.0)
        terminated = terminated | (ended != 0)
    return new, observe(new, params), reward, terminated, truncated


batched_step = jax.vmap(step, in_axes=(0, 0, 0, None))
batched_reset = jax.vmap(reset, in_axes=(0, None))


def action_names(config: PitchTaskConfig) -> tuple[str, ...]:
    """"-0.1 deg", "0 deg", "+0.1 deg" for the thesis increments."""
    return tuple(f"{d:+g} deg" if d else "0 deg" for d in config.action_deltas_deg)


def with_reference(config: PitchTaskConfig, reference: str | ReferenceProfile | list | None):
    return config if reference is None else dataclasses.replace(config, reference=reference)


def make_spec(config: PitchTaskConfig, *, name: str, title: str, envelope: tuple,
              fixed_length: bool = True, max_batch: int | None = None,
              aircraft: str = "") -> EnvSpec:
    """The pitch task's spec on an aircraft (its name, title, envelope); the reward ranges
    follow from its RewardConfig, the limits from its reward thresholds."""
    command.check_command(config)  # the spec is built before the parameters
    r = config.reward
    mag = max(r.magnification, 1.0)  # the worst step pays the magnified penalty
    worst = r.gradual_cap if r.shape == "gradual" else 1.0
    obs_names = OBS_NAMES
    if config.observation == "tracking":
        obs_names = OBS_NAMES + flight_plan_names(config.preview_changes)
    elif config.observation == "lookahead":
        obs_names = OBS_NAMES + lookahead_names(config.lookahead_s)
    if config.fine_error_deg > 0:
        obs_names = (*obs_names, "theta_error_fine")
    theta, load, alt = REWARD_NAMES
    extra = {} if max_batch is None else {"max_batch": max_batch}
    return EnvSpec(
        name=name,
        title=title,
        action_names=action_names(config),
        action_values=tuple(float(d) for d in config.action_deltas_deg),
        action_unit="deg",
        obs_names=obs_names,
        reward_types=(
            RewardType(theta, REWARD_COLOURS[0], -mag, 0.0,
                       "pitch tracking: -|theta error| / 30 deg, clipped to [-1, 0]"),
            RewardType(load, REWARD_COLOURS[1], mag * worst * min(r.n_penalty, 0.0), 0.0,
                       load_text(r)),
            RewardType(alt, REWARD_COLOURS[2], mag * worst * min(r.h_penalty, 0.0), 0.0,
                       altitude_text(r)),
            *filter(None, [command.activity_type(config)]),
        ),
        continuous_action=command.continuous_action(config),
        max_steps=config.max_steps,
        fixed_length=fixed_length,
        dt_s=float(config.dt_s),
        series=(
            Series("theta_deg", "pitch angle θ", "deg"),
            Series("theta_ref_deg", "pitch reference θ_ref", "deg", theta, follows="theta_deg"),
            Series("q_deg_s", "pitch rate q", "deg/s"),
            Series("n_g", "load factor n", "g"),
            Series("h_m", "altitude h", "m"),
            Series("delta_e_deg", "elevator δe", "deg"),
            Series("gamma_deg", "flight-path angle γ", "deg"),
        ),
        limits=(
            Limit("n_min_g", "n_g", r.n_min_g, "load-factor band", load),
            Limit("n_max_g", "n_g", r.n_max_g, "load-factor band", load),
            Limit("h_limit_m", "h_m", r.h_limit_m, "altitude floor", alt),
            Limit("h_break_m", "h_m", r.h_break_m, f"rewards x{r.magnification:g} at or above",
                  alt),
        ),
        state_keys=(
            "theta_deg", "theta_ref_deg", "q_deg_s", "n_g", "h_m", "delta_e_deg", "gamma_deg",
            "alpha_deg", "V_m_s",
        ),
        references=True,
        envelope=envelope,
        control_key="delta_e_deg",
        aircraft=aircraft,
        **extra,
    )
