"""The pitch-tracking task on the Citation 500: actions, observation, rewards, reset and step.

A pure functional core (Gymnax style): `reset(key, params)` and `step(key, state, action,
params)` on frozen pytree dataclasses, so the compiled training loop can jit, scan and vmap
them. The Gymnasium environment in `xrlflight.envs.gym` calls these same functions.

Units: the core works in SI and radians as deviations from trim (see `citation_model`); the
configuration and everything a person reads are in degrees and absolute values. The rewards
live in `citation_rewards` (their names are re-exported here).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.common.plotting import PALETTE
from xrlflight.envs import citation_disturbances as disturbances
from xrlflight.envs import citation_model as model
from xrlflight.envs.citation_continuations import make_continuations
from xrlflight.envs.citation_rewards import (  # noqa: F401
    REWARD_SHAPES,
    RewardConfig,
    RewardParams,
    altitude_text,
    check_reward_config,
    load_text,
    reward_vector,
)
from xrlflight.envs.core import EnvEntry, FunctionalEnv, check_task_numbers
from xrlflight.envs.references import (
    THETA_REF_LIMIT_DEG,
    ReferenceFamily,
    ReferenceProfile,
    change_tables,
    resolve_profiles,
)
from xrlflight.envs.spec import Bound, EnvSpec, Limit, RewardType, Series

REWARD_NAMES = ("theta tracking", "load factor", "altitude")
REWARD_KEYS = ("theta", "n", "h")
ACTION_DELTAS_DEG = (-0.1, 0.0, 0.1)
ACTION_NAMES = ("-0.1 deg", "0 deg", "+0.1 deg")
# One colour per reward type, used by every figure and the viewer.
REWARD_COLOURS = PALETTE[:3]
OBS_NAMES = ("theta_error", "q", "V", "alpha", "theta", "h", "n", "delta_e")
# Observations: "thesis" is the 8 components above; "tracking" adds what an autopilot knows of
# its flight plan: the time to go and a preview of the coming reference changes.
OBSERVATIONS = ("thesis", "tracking")
# A previewed change's size is normalised by this (deg): the largest step of the family.
PREVIEW_STEP_SCALE_DEG = 10.0

_T = model.TRIM
# The envelope (ours; docs/model-and-environment.md): where the linear model is trusted, on
# absolute readout values. The first three keep the terms the linearisation drops small: sin
# and cos of the pitch deviation (1 - cos 15 deg = 3.4%; the same 15 deg bounds theta_ref),
# the lift curve below the stall (3.2 + 5 = 8.2 deg), dynamic pressure ~ V^2 ((dV/V)^2 <= 4%).
# Altitude: ISA density within about 10% of trim. Load factor: the least limit manoeuvring loads
# FAR 25.337 allows a transport airframe (+2.5 g, -1 g); beyond them it is not the same aircraft.
ENVELOPE = (
    Bound("theta_deg", _T.theta_deg - THETA_REF_LIMIT_DEG, _T.theta_deg + THETA_REF_LIMIT_DEG,
          "deg", f"pitch angle within {THETA_REF_LIMIT_DEG:g} deg of trim (small angles)"),
    Bound("alpha_deg", _T.alpha_deg - 5.0, _T.alpha_deg + 5.0, "deg",
          "angle of attack within 5 deg of trim (linear lift, below the stall)"),
    Bound("V_m_s", 0.8 * _T.V_m_s, 1.2 * _T.V_m_s, "m/s",
          "airspeed within 20% of trim (dynamic pressure ~ V^2)"),
    Bound("h_m", _T.h_m - 1000.0, _T.h_m + 1000.0, "m",
          "altitude within 1000 m of trim (air density within about 10%)"),
    Bound("n_g", -1.0, 2.5, "g", "load factor within the limit loads -1 .. +2.5 g"),
)
ENVELOPE_KEYS = tuple(b.key for b in ENVELOPE)


@dataclass(frozen=True)
class ObservationBounds:
    """The physical range mapped linearly onto [-1, 1] for each observation component (ours).

    Values outside are clipped. theta_error and q are about zero; V, alpha, theta, h, n and
    delta_e are absolute (trim plus deviation). Chosen to cover what the scenarios reach with
    margin while keeping resolution near the limits that matter (h near 1900 m, n near 0.7 g).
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
class CitationConfig:
    """Everything that defines the pitch task, in the units a person reads.

    `reference` names the reference profiles flown: "training" (the two training tasks, one
    drawn per episode), "scenario-1", "scenario-2", or a profile file; code may also pass a
    ReferenceProfile or a list of names and profiles.
    """

    dt_s: float = 0.05  # agent step (20 Hz)
    substeps: int = 5  # RK4 substeps per agent step (100 Hz)
    episode_s: float = 30.0
    action_deltas_deg: tuple[float, ...] = ACTION_DELTAS_DEG
    # Elevator travel (ours, the thesis gives none): absolute deflection, deg. Saturation holds
    # the elevator at the stop; an increment past it does nothing.
    elevator_limits_deg: tuple[float, float] = (-15.0, 15.0)
    obs_bounds: ObservationBounds = field(default_factory=ObservationBounds)
    reward: RewardConfig = field(default_factory=RewardConfig)
    reference: str = "training"
    # The random training family that reference "family" draws from.
    family: ReferenceFamily = field(default_factory=ReferenceFamily)
    observation: str = "thesis"  # thesis | tracking
    # tracking: how many coming reference changes the preview shows, and how far ahead (s).
    preview_changes: int = 3
    preview_horizon_s: float = 10.0
    # End an episode (terminated, no bootstrap) at the first state outside ENVELOPE. The thesis
    # task has no terminal state (False): leaving the envelope is then only reported.
    terminate_outside_envelope: bool = False
    # Robustness cases (citation_disturbances; docs/robustness.md): the defaults change nothing.
    perturbations: disturbances.Perturbations = field(default_factory=disturbances.Perturbations)

    def __post_init__(self):
        check_task_numbers(self)  # before any array is built from them

    @property
    def max_steps(self) -> int:
        return int(round(self.episode_s / self.dt_s))

    def to_dict(self) -> dict:
        return asdict(self)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CitationParams:
    """Arrays the core needs, in core units. Built once by `make_params`."""

    phi: jax.Array  # [6, 6] state transition over one agent step
    gamma: jax.Array  # [6] input column over one agent step
    c: jax.Array  # [7, 6]
    d: jax.Array  # [7]
    y_trim: jax.Array  # [7] trim values of y (absolute = y_trim + y)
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
    envelope_low: jax.Array  # [len(ENVELOPE)], in the readout's units (ENVELOPE_KEYS order)
    envelope_high: jax.Array
    terminate_outside_envelope: jax.Array  # bool scalar
    disturbance: disturbances.DisturbanceParams
    max_steps: int = field(metadata=dict(static=True))
    dt_s: float = field(metadata=dict(static=True))
    observation: str = field(default="thesis", metadata=dict(static=True))
    preview_changes: int = field(default=0, metadata=dict(static=True))
    preview_horizon_s: float = field(default=10.0, metadata=dict(static=True))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CitationState:
    x: jax.Array  # [6] deviation from trim (q rad/s, V m/s, alpha rad, theta rad, h m, x_e m)
    delta_e_rad: jax.Array  # elevator deviation from trim
    step: jax.Array  # int32 agent step count, 0 at reset
    profile: jax.Array  # int32 index into params.theta_ref_rad
    # The disturbances' key and gust filter (citation_disturbances).
    disturbance: disturbances.DisturbanceState = field(
        default_factory=disturbances.DisturbanceState
    )


def make_params(
    config: CitationConfig | None = None,
    reference: str | ReferenceProfile | list | None = None,
) -> CitationParams:
    """Build the core's parameters from a configuration (and a reference other than its own)."""
    config = config or CitationConfig()
    _check_config(config)
    profiles = resolve_profiles(
        config.reference if reference is None else reference, config.family
    )
    n = config.max_steps
    refs = np.stack([np.deg2rad(p.sample(config.dt_s, n)) for p in profiles])
    change_step, change_value = change_tables(refs)
    a_mat, b_mat, d_mat = disturbances.perturbed_matrices(config.perturbations)
    phi, gam = model.discretise(config.dt_s, config.substeps, a_mat, b_mat)
    low, high = config.obs_bounds.as_arrays()
    # Normalise deviations from trim, not absolute values: in float32, 90 m/s + a deviation
    # would lose the deviation's low digits. The trim of theta_error is 0.
    y0 = model.TRIM.output_offsets()
    trim_obs = np.array(
        [
            0.0,
            y0[model.YQ],
            y0[model.YV],
            y0[model.YALPHA],
            y0[model.YTHETA],
            y0[model.YH],
            y0[model.YN],
            np.deg2rad(model.TRIM.delta_e_deg),
        ]
    )
    obs_scale = 2.0 / (high - low)
    obs_offset = (trim_obs - low) * obs_scale - 1.0
    f = lambda a: jnp.asarray(a, dtype=jnp.result_type(float))  # noqa: E731 float32 unless x64
    return CitationParams(
        phi=f(phi),
        gamma=f(gam[:, 0]),
        c=f(model.C),
        d=f(d_mat[:, 0]),
        y_trim=f(model.TRIM.output_offsets()),
        delta_e_trim_rad=f(np.deg2rad(model.TRIM.delta_e_deg)),
        delta_e_min_rad=f(np.deg2rad(config.elevator_limits_deg[0])),
        delta_e_max_rad=f(np.deg2rad(config.elevator_limits_deg[1])),
        action_deltas_rad=f(np.deg2rad(np.asarray(config.action_deltas_deg))),
        obs_scale=f(obs_scale),
        obs_offset=f(obs_offset),
        theta_ref_rad=f(refs),
        change_step=jnp.asarray(change_step, jnp.int32),
        change_value_rad=f(change_value),
        reward=RewardParams.from_config(config.reward),
        envelope_low=f([b.low for b in ENVELOPE]),
        envelope_high=f([b.high for b in ENVELOPE]),
        terminate_outside_envelope=jnp.asarray(config.terminate_outside_envelope, bool),
        disturbance=disturbances.make_disturbance_params(
            config.perturbations, a_mat, config.dt_s, config.substeps, f
        ),
        max_steps=n,
        dt_s=float(config.dt_s),
        observation=config.observation,
        preview_changes=config.preview_changes if config.observation == "tracking" else 0,
        preview_horizon_s=float(config.preview_horizon_s),
    )


def _check_config(config: CitationConfig) -> None:
    lo, hi = config.elevator_limits_deg
    trim = model.TRIM.delta_e_deg
    if not lo < trim < hi:
        raise ValueError(
            f"elevator_limits_deg {config.elevator_limits_deg} must contain trim {trim}"
        )
    if config.dt_s <= 0 or config.substeps < 1 or config.episode_s < config.dt_s:
        raise ValueError("need dt_s > 0, substeps >= 1 and episode_s >= dt_s")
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
    if config.preview_changes < 1 or config.preview_horizon_s <= 0:
        raise ValueError(
            "need preview_changes >= 1 and preview_horizon_s > 0, got "
            f"{config.preview_changes} and {config.preview_horizon_s:g}"
        )
    check_reward_config(config.reward)
    if not isinstance(config.terminate_outside_envelope, bool | np.bool_):
        raise ValueError(
            "terminate_outside_envelope must be true or false, got "
            f"{config.terminate_outside_envelope!r}"
        )


# ---- pure functions of the task ------------------------------------------------------------


def outputs(x: jax.Array, delta_e_rad: jax.Array, params: CitationParams) -> jax.Array:
    """Absolute outputs y = y_trim + C x + D u: [q rad/s, V m/s, alpha, theta, h m, n g, gamma]."""
    return params.y_trim + params.c @ x + params.d * delta_e_rad


def theta_ref_at(state: CitationState, params: CitationParams) -> jax.Array:
    """theta_ref (rad, absolute) at the state's step."""
    k = jnp.minimum(state.step, params.max_steps)
    return params.theta_ref_rad[state.profile, k] + params.y_trim[model.YTHETA]


def state_outputs(state: CitationState, params: CitationParams) -> jax.Array:
    """`outputs` of a state, the load factor with the gust's lift (citation_disturbances)."""
    y = outputs(state.x, state.delta_e_rad, params)
    return disturbances.with_gust_outputs(
        y, state.disturbance, state.step, params.dt_s, params.disturbance
    )


def physical(state: CitationState, params: CitationParams) -> dict[str, jax.Array]:
    """Everything a person reads, absolute, in degrees / SI (a dict of scalars)."""
    y = state_outputs(state, params)
    deg = 180.0 / jnp.pi
    theta_ref = theta_ref_at(state, params)
    return {
        "t_s": state.step * params.dt_s,
        "theta_deg": y[model.YTHETA] * deg,
        "theta_ref_deg": theta_ref * deg,
        "theta_error_deg": (theta_ref - y[model.YTHETA]) * deg,
        "q_deg_s": y[model.YQ] * deg,
        "V_m_s": y[model.YV],
        "alpha_deg": y[model.YALPHA] * deg,
        "h_m": y[model.YH],
        "n_g": y[model.YN],
        "gamma_deg": y[model.YGAMMA] * deg,
        "delta_e_deg": (state.delta_e_rad + params.delta_e_trim_rad) * deg,
    }


def envelope_violations(state: CitationState, params: CitationParams) -> jax.Array:
    """[len(ENVELOPE)] bool: True where the state's readout is outside that bound (or not
    finite), in ENVELOPE_KEYS order. Reads the state only: rewards and dynamics ignore it."""
    p = physical(state, params)
    v = jnp.stack([jnp.asarray(p[k], params.envelope_low.dtype) for k in ENVELOPE_KEYS])
    return ~((v >= params.envelope_low) & (v <= params.envelope_high))


def observe(state: CitationState, params: CitationParams) -> jax.Array:
    """The observation in [-1, 1]: the thesis's 8 components [theta_error, q, V, alpha, theta,
    h, n, delta_e], and for "tracking" the flight plan after them (`flight_plan`)."""
    thesis = _thesis_observation(state, params)
    if params.observation == "thesis":
        return thesis
    return jnp.concatenate([thesis, flight_plan(state, params)])


def flight_plan(state: CitationState, params: CitationParams) -> jax.Array:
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
    to_go = 1.0 - k / params.max_steps
    pairs = jnp.stack([t_feature, s_feature], axis=-1).reshape(-1)
    return jnp.concatenate([jnp.reshape(to_go, (1,)), pairs]).astype(params.obs_scale.dtype)


def flight_plan_names(preview_changes: int) -> tuple[str, ...]:
    pairs = [(f"change{i}_in", f"change{i}_size") for i in range(1, preview_changes + 1)]
    return ("time_to_go", *(n for pair in pairs for n in pair))


def decode_observation(obs: jax.Array, params: CitationParams) -> dict[str, jax.Array]:
    """The thesis components of an observation back in absolute units (deg, deg/s, m/s, m, g):
    what a controller that reads the same sensors as the agent sees (exact unless clipped)."""
    dev = (obs[..., :8] - params.obs_offset) / params.obs_scale
    y0 = params.y_trim
    deg = 180.0 / jnp.pi
    return {
        "theta_error_deg": dev[..., 0] * deg,
        "q_deg_s": (dev[..., 1] + y0[model.YQ]) * deg,
        "V_m_s": dev[..., 2] + y0[model.YV],
        "alpha_deg": (dev[..., 3] + y0[model.YALPHA]) * deg,
        "theta_deg": (dev[..., 4] + y0[model.YTHETA]) * deg,
        "h_m": dev[..., 5] + y0[model.YH],
        "n_g": dev[..., 6] + y0[model.YN],
        "delta_e_deg": (dev[..., 7] + params.delta_e_trim_rad) * deg,
    }


def _thesis_observation(state: CitationState, params: CitationParams) -> jax.Array:
    y_dev = params.c @ state.x + params.d * state.delta_e_rad
    y_dev = disturbances.with_gust_outputs(
        y_dev, state.disturbance, state.step, params.dt_s, params.disturbance
    )
    theta_error = (
        params.theta_ref_rad[state.profile, jnp.minimum(state.step, params.max_steps)]
        - (y_dev[model.YTHETA])
    )
    dev = jnp.stack(
        [
            theta_error,
            y_dev[model.YQ],
            y_dev[model.YV],
            y_dev[model.YALPHA],
            y_dev[model.YTHETA],
            y_dev[model.YH],
            y_dev[model.YN],
            state.delta_e_rad,
        ]
    )
    if params.disturbance.noisy:  # what the sensors report; rewards and readout keep the truth
        q_n, theta_n = disturbances.sensor_noise(state.disturbance, state.step, params.disturbance)
        dev = dev.at[0].add(-theta_n).at[1].add(q_n).at[4].add(theta_n)
    return jnp.clip(dev * params.obs_scale + params.obs_offset, -1.0, 1.0)


def reset(key: jax.Array, params: CitationParams) -> tuple[CitationState, jax.Array]:
    """Start at trim on a profile drawn uniformly from params.theta_ref_rad; the key also
    seeds the episode's disturbances."""
    n_profiles = params.theta_ref_rad.shape[0]
    profile = jax.random.randint(key, (), 0, n_profiles, dtype=jnp.int32)
    return reset_to_profile(profile, params, key)


def reset_to_profile(
    profile, params: CitationParams, key: jax.Array | None = None
) -> tuple[CitationState, jax.Array]:
    """Start at trim on a given profile index (key: seeds the disturbances; None: key 0)."""
    dtype = params.phi.dtype
    state = CitationState(
        x=jnp.zeros(6, dtype),
        delta_e_rad=jnp.zeros((), dtype),
        step=jnp.zeros((), jnp.int32),
        profile=jnp.asarray(profile, jnp.int32),
        disturbance=disturbances.initial_state(
            jax.random.PRNGKey(0) if key is None else key, params.disturbance
        ),
    )
    return state, observe(state, params)


def step(key: jax.Array, state: CitationState, action: jax.Array, params: CitationParams):
    """One 20 Hz agent step: increment the elevator (saturated), integrate, reward the new state.

    Returns (state, obs, reward[3], terminated, truncated). The 30 s end is a truncation. The
    thesis task has no terminal state (`terminated` is False); with
    `terminate_outside_envelope`, a state outside ENVELOPE is terminal.
    """
    del key  # the disturbances draw from the state's own key stream (citation_disturbances)
    de_abs = state.delta_e_rad + params.delta_e_trim_rad + params.action_deltas_rad[action]
    de_abs = jnp.clip(de_abs, params.delta_e_min_rad, params.delta_e_max_rad)
    delta_e = de_abs - params.delta_e_trim_rad
    x = params.phi @ state.x + params.gamma * delta_e
    x, dist = disturbances.advance(x, state.disturbance, state.step, params.dt_s,
                                   params.disturbance)
    new = CitationState(x=x, delta_e_rad=delta_e, step=state.step + 1, profile=state.profile,
                        disturbance=dist)
    y = state_outputs(new, params)
    theta_error = theta_ref_at(new, params) - y[model.YTHETA]
    reward = reward_vector(theta_error, y[model.YN], y[model.YH], params.reward)
    truncated = new.step >= params.max_steps
    terminated = params.terminate_outside_envelope & jnp.any(envelope_violations(new, params))
    return new, observe(new, params), reward, terminated, truncated


batched_step = jax.vmap(step, in_axes=(0, 0, 0, None))
batched_reset = jax.vmap(reset, in_axes=(0, None))


def action_names(config: CitationConfig) -> tuple[str, ...]:
    """"-0.1 deg", "0 deg", "+0.1 deg" for the thesis increments."""
    return tuple(f"{d:+g} deg" if d else "0 deg" for d in config.action_deltas_deg)


def make_spec(config: CitationConfig | None = None) -> EnvSpec:
    """The pitch task's spec; the reward ranges follow from its RewardConfig."""
    config = config or CitationConfig()
    r = config.reward
    mag = max(r.magnification, 1.0)  # the worst step pays the magnified penalty
    worst = r.gradual_cap if r.shape == "gradual" else 1.0
    obs_names = OBS_NAMES
    if config.observation == "tracking":
        obs_names = OBS_NAMES + flight_plan_names(config.preview_changes)
    theta, load, alt = REWARD_NAMES
    return EnvSpec(
        name="citation",
        title="pitch tracking on the Cessna Citation 500 (linear longitudinal model)",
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
        ),
        max_steps=config.max_steps,
        fixed_length=not config.terminate_outside_envelope,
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
        envelope=ENVELOPE,
        control_key="delta_e_deg",
    )


def make_citation_env(
    config: CitationConfig | None = None, reference: str | ReferenceProfile | list | None = None
) -> FunctionalEnv:
    """The pitch task as a FunctionalEnv bundle (reference: default the config's own)."""
    config = config or CitationConfig()
    if reference is not None:
        config = dataclasses.replace(config, reference=reference)
    return FunctionalEnv(
        spec=make_spec(config),
        reset=reset,
        step=step,
        physical=physical,
        params=make_params(config),
        config=config,
        sensed=decode_observation,
    )


ENTRY = EnvEntry(
    name="citation",
    config_cls=CitationConfig,
    make=make_citation_env,
    spec=make_spec,
    reference_field="reference",
    continuations=make_continuations,
)
