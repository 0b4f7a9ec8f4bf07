"""The pitch-tracking task on a nonlinear JSBSim aircraft (default: the Cessna T-37).

The same task as `citation` (actions: elevator increments; the observation; the three reward
types of `citation_rewards`; the reference profiles and family of `references`) on a JSBSim
aircraft instead of the linear Citation 500 model. It is a `FunctionalEnv` like any other: the
pure `reset`/`step`/`physical` run inside compiled code, and `step` reaches the simulator on the
host through `jax.pure_callback` (`jsbsim_sim`). What a callback needs is in the state: the
elevator history since the trim names the aircraft's state exactly, so a host that does not
hold that state re-simulates it (JSBSim cannot copy a state); results depend only on the
inputs, as `pure_callback` requires. The compiled trainer (checkpoints, exact resume), the one
rollout, `explain`, `verify` and the report therefore fly it unchanged.

A flight ends (terminated) on a non-finite state, ground contact or a stall; the state's
`end` says which (`jsbsim_sim.END_REASONS`).
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs import citation, pitch_gym
from xrlflight.envs import jsbsim_sim as sim
from xrlflight.envs.citation import ObservationBounds
from xrlflight.envs.citation_continuations import make_continuations
from xrlflight.envs.citation_rewards import RewardConfig, RewardParams, reward_vector
from xrlflight.envs.core import EnvEntry, FunctionalEnv, carried_settings, check_task_numbers
from xrlflight.envs.references import ReferenceFamily
from xrlflight.envs.spec import Bound, EnvSpec

NAME = "jsbsim"
NUM_READOUT = len(sim.READOUT_KEYS)


@dataclass(frozen=True)
class JSBSimTaskConfig:
    """The pitch task on a JSBSim aircraft, in the units a person reads: what the nonlinear
    task (`JSBSimPitchConfig`) and its linearisation (`jsbsim_linear.JSBSimLinearConfig`)
    share.

    sim: the aircraft, its trim condition and what is held (`jsbsim_sim.SimConfig`). The other
    fields mean what they mean in `citation.CitationConfig`; the rewards' altitude thresholds
    are absolute (1900 m, 1915 m below the default trim altitude of 2000 m).
    """

    sim: sim.SimConfig = field(default_factory=sim.SimConfig)
    dt_s: float = 0.05
    episode_s: float = 30.0
    action_deltas_deg: tuple[float, ...] = citation.ACTION_DELTAS_DEG
    elevator_limits_deg: tuple[float, float] = (-15.0, 15.0)
    obs_bounds: ObservationBounds = field(default_factory=ObservationBounds)
    reward: RewardConfig = field(default_factory=RewardConfig)
    reference: str = "training"
    family: ReferenceFamily = field(default_factory=ReferenceFamily)
    observation: str = "thesis"
    preview_changes: int = 3
    preview_horizon_s: float = 10.0

    def __post_init__(self):
        check_task_numbers(self)  # before any array is built from them

    @property
    def max_steps(self) -> int:
        return int(round(self.episode_s / self.dt_s))


@dataclass(frozen=True)
class JSBSimPitchConfig(JSBSimTaskConfig):
    """The pitch task on the nonlinear JSBSim aircraft (`JSBSimTaskConfig`'s fields), plus:

    load_limits_g: the envelope's load-factor bound (the T-37's limit loads, -3 .. +6.67 g).
    workers: JSBSim processes that step a batch of aircraft in parallel (1: in this process).
    A batch is what a vmapped step holds: the rollouts of verification, the seeds of a group.
    """

    load_limits_g: tuple[float, float] = (-3.0, 6.67)
    workers: int = 1


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class JSBSimParams:
    y_trim: jax.Array  # [NUM_READOUT] the trim readout (absolute, READOUT_KEYS units)
    delta_e_trim_deg: jax.Array
    delta_e_min_deg: jax.Array
    delta_e_max_deg: jax.Array
    action_deltas_deg: jax.Array  # [num_actions]
    obs_scale: jax.Array  # [8] obs = clip(dev * obs_scale + obs_offset, -1, 1), dev from trim
    obs_offset: jax.Array
    # The reference tables and the rewards in core units, as the Citation task keeps them
    # (`citation.flight_plan` reads the preview from here).
    refs: citation.CitationParams
    sim_key: str = field(metadata=dict(static=True))
    workers: int = field(metadata=dict(static=True))
    max_steps: int = field(metadata=dict(static=True))
    dt_s: float = field(metadata=dict(static=True))
    observation: str = field(default="thesis", metadata=dict(static=True))

    @property
    def reward(self) -> RewardParams:
        return self.refs.reward


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class JSBSimState:
    history_deg: jax.Array  # float32 [max_steps] the elevator (absolute deg) of each step taken
    delta_e_deg: jax.Array  # float32 the elevator now (absolute deg)
    y: jax.Array  # float32 [NUM_READOUT] the readout's deviation from trim
    step: jax.Array  # int32
    profile: jax.Array  # int32
    end: jax.Array  # int32 index into jsbsim_sim.END_REASONS (0: flying)


def check_config(config: JSBSimPitchConfig) -> None:
    sim.check_config(config.sim)
    substeps = config.dt_s * config.sim.jsbsim_rate_hz
    if abs(substeps - config.sim.substeps) > 1e-9:
        raise ValueError(
            f"dt_s = {config.dt_s:g} s at JSBSim's {config.sim.jsbsim_rate_hz:g} Hz is "
            f"{substeps:g} JSBSim steps, but sim.substeps = {config.sim.substeps}"
        )
    lo, hi = config.elevator_limits_deg
    if not lo < hi:
        raise ValueError(f"elevator_limits_deg {config.elevator_limits_deg}: need low < high")
    # The task's other settings are the Citation task's: checked by its own checks.
    citation.make_params(_reference_config(config))
    if isinstance(config.workers, bool) or not isinstance(config.workers, int) or \
            config.workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {config.workers!r}")


def _reference_config(config: JSBSimPitchConfig, reference=None) -> citation.CitationConfig:
    # the Citation task's settings that hold the references and rewards (no elevator limits:
    # those are this aircraft's, checked in make_params)
    cc = carried_settings(config, citation.CitationConfig, exclude=("elevator_limits_deg",),
                          substeps=1)
    return cc if reference is None else dataclasses.replace(cc, reference=reference)


@functools.lru_cache(maxsize=16)
def host_cache(sim_key: str) -> sim.SimCache:
    """This process's simulators of one configuration (built on first use)."""
    return sim.SimCache(sim.SimConfig.from_key(sim_key))


def make_params(config: JSBSimPitchConfig | None = None, reference=None) -> JSBSimParams:
    config = config or JSBSimPitchConfig()
    check_config(config)
    key = config.sim.key()
    trim = host_cache(key).trim_readout
    e_lo, e_hi = sim.elevator_range_deg(config.sim)
    lo, hi = config.elevator_limits_deg
    de0 = trim[sim.R_DE]
    if not (lo < de0 < hi):
        raise ValueError(f"elevator_limits_deg {config.elevator_limits_deg} must contain the "
                         f"trim elevator {de0:.3f} deg")
    if lo < e_lo - 1e-6 or hi > e_hi + 1e-6:
        raise ValueError(
            f"elevator_limits_deg {config.elevator_limits_deg} exceed the {config.sim.aircraft}'s "
            f"elevator travel [{e_lo:.2f}, {e_hi:.2f}] deg"
        )
    b = config.obs_bounds
    low = np.array([getattr(b, f)[0] for f in b.__dataclass_fields__])
    high = np.array([getattr(b, f)[1] for f in b.__dataclass_fields__])
    trim_obs = np.array([0.0, trim[sim.R_Q], trim[sim.R_V], trim[sim.R_ALPHA], trim[sim.R_THETA],
                         trim[sim.R_H], trim[sim.R_N], de0])
    scale = 2.0 / (high - low)
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    refs = citation.make_params(_reference_config(config, reference))
    return JSBSimParams(
        y_trim=f32(trim),
        delta_e_trim_deg=f32(de0),
        delta_e_min_deg=f32(lo),
        delta_e_max_deg=f32(hi),
        action_deltas_deg=f32(config.action_deltas_deg),
        obs_scale=f32(scale),
        obs_offset=f32((trim_obs - low) * scale - 1.0),
        refs=refs,
        sim_key=key,
        workers=config.workers,
        max_steps=config.max_steps,
        dt_s=float(config.dt_s),
        observation=config.observation,
    )


# ---- the host step ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=16)
def host_pool(sim_key: str, workers: int) -> sim.SimPool:
    """This process's pool of JSBSim worker processes for one configuration (closed at exit)."""
    pool = sim.SimPool(sim.SimConfig.from_key(sim_key), workers)
    atexit.register(pool.close)
    return pool


@functools.lru_cache(maxsize=16)
def _host_step(sim_key: str, workers: int = 1):
    def step(history, step, delta_e_deg, skip):
        history = np.asarray(history)
        batch = np.shape(step)
        h = history.reshape(-1, history.shape[-1])
        k = np.asarray(step).reshape(-1)
        d = np.asarray(delta_e_deg).reshape(-1)
        s = np.asarray(skip).reshape(-1)
        cache = host_cache(sim_key)
        trim = cache.trim_readout
        y = np.zeros((k.size, NUM_READOUT), np.float32)
        end = np.zeros(k.size, np.int32)
        first: dict[bytes, int] = {}  # one simulation per distinct (history, elevator)
        todo, owner = [], {}
        for i in range(k.size):
            if s[i]:
                continue
            name = h[i, : k[i]].tobytes() + d[i].tobytes()
            owner[i] = first.setdefault(name, i)
            if owner[i] == i:
                todo.append((i, h[i, : k[i]], d[i]))
        if workers > 1 and len(todo) > 1:
            results = host_pool(sim_key, workers).advance(todo)
        else:
            results = [cache.advance(hh, dd) for _, hh, dd in todo]
        for (i, _, _), (out, code) in zip(todo, results, strict=True):
            y[i], end[i] = out - trim, code
        for i, j in owner.items():
            y[i], end[i] = y[j], end[j]
        return y.reshape(*batch, NUM_READOUT), end.reshape(batch)

    return step


def simulate(state: JSBSimState, delta_e_deg: jax.Array, skip: jax.Array, params: JSBSimParams):
    """(readout deviation [NUM_READOUT], end reason) after one step at delta_e_deg, computed on
    the host (`jsbsim_sim.SimCache`); skipped (zeros) where `skip`."""
    shapes = (
        jax.ShapeDtypeStruct((NUM_READOUT,), jnp.float32),
        jax.ShapeDtypeStruct((), jnp.int32),
    )
    return jax.pure_callback(
        _host_step(params.sim_key, params.workers), shapes, state.history_deg, state.step,
        jnp.asarray(delta_e_deg, jnp.float32), skip, vmap_method="broadcast_all",
    )


# ---- the pure functions of the task ----------------------------------------------------------


def absolute(state: JSBSimState, params: JSBSimParams) -> jax.Array:
    return params.y_trim + state.y


def theta_ref_rel_rad(state: JSBSimState, params: JSBSimParams) -> jax.Array:
    """theta_ref relative to the trim pitch (rad) at the state's step."""
    k = jnp.minimum(state.step, params.max_steps)
    return params.refs.theta_ref_rad[state.profile, k]


def physical(state: JSBSimState, params: JSBSimParams) -> dict[str, jax.Array]:
    y = absolute(state, params)
    theta_ref = theta_ref_rel_rad(state, params) * (180.0 / jnp.pi) + params.y_trim[sim.R_THETA]
    out = {"t_s": state.step * params.dt_s}
    for i, k in enumerate(sim.READOUT_KEYS):
        out[k] = y[i]
    out["theta_ref_deg"] = theta_ref
    out["theta_error_deg"] = theta_ref - y[sim.R_THETA]
    out["delta_e_deg"] = state.delta_e_deg
    out["end_reason"] = state.end
    return out


def observe(state: JSBSimState, params: JSBSimParams) -> jax.Array:
    """The Citation task's observation on this aircraft: [theta_error, q, V, alpha, theta, h,
    n, delta_e] mapped onto [-1, 1] over `obs_bounds`, then (tracking) the flight plan."""
    dev = state.y
    theta_error = theta_ref_rel_rad(state, params) * (180.0 / jnp.pi) - dev[sim.R_THETA]
    v = jnp.stack([theta_error, dev[sim.R_Q], dev[sim.R_V], dev[sim.R_ALPHA], dev[sim.R_THETA],
                   dev[sim.R_H], dev[sim.R_N], state.delta_e_deg - params.delta_e_trim_deg])
    obs = jnp.clip(v * params.obs_scale + params.obs_offset, -1.0, 1.0)
    obs = jnp.where(jnp.isfinite(obs), obs, 0.0)  # a diverged state ends the flight anyway
    if params.observation == "thesis":
        return obs
    plan = citation.flight_plan(state, params.refs)  # reads state.step and state.profile
    return jnp.concatenate([obs, plan.astype(obs.dtype)])


def decode_observation(obs: jax.Array, params: JSBSimParams) -> dict[str, jax.Array]:
    """The thesis components of an observation back in absolute units (exact unless clipped)."""
    dev = (obs[..., :8] - params.obs_offset) / params.obs_scale
    t = params.y_trim
    return {
        "theta_error_deg": dev[..., 0],
        "q_deg_s": dev[..., 1] + t[sim.R_Q],
        "V_m_s": dev[..., 2] + t[sim.R_V],
        "alpha_deg": dev[..., 3] + t[sim.R_ALPHA],
        "theta_deg": dev[..., 4] + t[sim.R_THETA],
        "h_m": dev[..., 5] + t[sim.R_H],
        "n_g": dev[..., 6] + t[sim.R_N],
        "delta_e_deg": dev[..., 7] + params.delta_e_trim_deg,
    }


def reset_to_profile(profile, params: JSBSimParams) -> tuple[JSBSimState, jax.Array]:
    """The trim state (no simulation needed: the trim readout is in the params)."""
    state = JSBSimState(
        history_deg=jnp.zeros(params.max_steps, jnp.float32),
        delta_e_deg=jnp.asarray(params.delta_e_trim_deg, jnp.float32),
        y=jnp.zeros(NUM_READOUT, jnp.float32),
        step=jnp.zeros((), jnp.int32),
        profile=jnp.asarray(profile, jnp.int32),
        end=jnp.zeros((), jnp.int32),
    )
    return state, observe(state, params)


def reset(key: jax.Array, params: JSBSimParams) -> tuple[JSBSimState, jax.Array]:
    n_profiles = params.refs.theta_ref_rad.shape[0]
    return reset_to_profile(jax.random.randint(key, (), 0, n_profiles, dtype=jnp.int32), params)


def step(key, state: JSBSimState, action, params: JSBSimParams):
    """One 20 Hz step: increment the elevator (saturated), step JSBSim, reward the new state.

    (state, obs, reward[3], terminated, truncated); terminated where the flight diverged
    (non-finite, ground contact, stall: `end`); a state that has ended is left as it is."""
    del key
    de = jnp.clip(state.delta_e_deg + params.action_deltas_deg[action],
                  params.delta_e_min_deg, params.delta_e_max_deg)
    skip = (state.end != 0) | (state.step >= params.max_steps)
    y_new, end_new = simulate(state, de, skip, params)
    k = jnp.minimum(state.step, params.max_steps - 1)
    new = JSBSimState(
        history_deg=jnp.where(skip, state.history_deg, state.history_deg.at[k].set(de)),
        delta_e_deg=jnp.where(skip, state.delta_e_deg, de),
        y=jnp.where(skip, state.y, y_new),
        step=state.step + 1,
        profile=state.profile,
        end=jnp.where(skip, state.end, end_new),
    )
    y = absolute(new, params)
    theta_error = theta_ref_rel_rad(new, params) - jnp.deg2rad(new.y[sim.R_THETA])
    reward = reward_vector(theta_error, y[sim.R_N], y[sim.R_H], params.reward)
    reward = jnp.where(jnp.isfinite(reward), reward, 0.0)
    return new, observe(new, params), reward, new.end != 0, new.step >= params.max_steps


def make_spec(config: JSBSimPitchConfig | None = None) -> EnvSpec:
    """The Citation task's spec with this aircraft's name, title and envelope (from the
    configuration alone: no simulation)."""
    config = config or JSBSimPitchConfig()
    base = citation.make_spec(_reference_config(config))
    c = config.sim
    envelope = (
        Bound("alpha_deg", c.alpha_min_deg, c.stall_alpha_deg, "deg",
              f"angle of attack within the {c.aircraft}'s usable range (below the stall)"),
        Bound("n_g", config.load_limits_g[0], config.load_limits_g[1], "g",
              f"load factor within the {c.aircraft}'s limit loads"),
    )
    return dataclasses.replace(
        base,
        name=NAME,
        title=(f"pitch tracking on the JSBSim {c.aircraft} (nonlinear, trimmed at "
               f"{c.h_m:g} m, {c.V_m_s:g} m/s)"),
        fixed_length=False,
        envelope=envelope,
        max_batch=sim.CACHE_CAPACITY * config.workers,  # batch i steps in worker i % workers
    )


def make_jsbsim_env(config: JSBSimPitchConfig | None = None, reference=None) -> FunctionalEnv:
    config = config or JSBSimPitchConfig()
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


def continuations(training_config):
    """The Citation task's continuations of the reference (its tables are in params.refs)."""
    return make_continuations(training_config, "refs")


def end_reason_text(code) -> str:
    return sim.END_REASONS[int(code)]


# The Gymnasium face: the task's profile option on this state, the end reason in words.
GYM_FACE = pitch_gym.pitch_face(
    profile=pitch_gym.profile_reset(lambda i, params, key: reset_to_profile(i, params),
                                    lambda params: params.refs.theta_ref_rad.shape[0]),
    end_reason=lambda state: end_reason_text(state.end),
    extra_info=lambda state, readout: {"end_reason": end_reason_text(state.end)},
    render=pitch_gym.jsbsim_line,
)

ENTRY = EnvEntry(
    name=NAME,
    config_cls=JSBSimPitchConfig,
    make=make_jsbsim_env,
    spec=make_spec,
    reference_field="reference",
    continuations=continuations,
    gym=GYM_FACE,
)
