"""The nonlinear JSBSim aircraft as an aircraft of the pitch task (default: the Cessna T-37).

The task is `pitch_task`'s (actions, observation, rewards, references); the aircraft is a
JSBSim one, stepped on the host. It is a `FunctionalEnv` like any other: the pure
`reset`/`step`/`physical` run inside compiled code, and the aircraft's step reaches the
simulator on the host (`jsbsim_sim`) through one host call per step (`host_call`, a leaner
`jax.pure_callback`; a vmapped batch shares it). What the call needs is in the state: the
elevator history since the trim names the aircraft's state exactly, so a host that does not
hold that state re-simulates it (JSBSim cannot copy a state); results depend only on the
inputs, as a pure host function must. The compiled trainer (checkpoints, exact
resume), the one rollout, `explain`, `verify` and the report therefore fly it unchanged.

A flight ends (terminated) on a non-finite state, ground contact or a stall; the aircraft's
state's `end` says which (`jsbsim_sim.END_REASONS`). `make_entry` makes the registry entry of
another JSBSim aircraft (`c172p`).
"""

from __future__ import annotations

import atexit
import functools
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs import jsbsim_sim as sim
from xrlflight.envs import pitch_gym, pitch_task
from xrlflight.envs.citation_continuations import make_continuations
from xrlflight.envs.core import EnvEntry, FunctionalEnv
from xrlflight.envs.host_call import host_call
from xrlflight.envs.pitch_task import PitchParams, PitchState, PitchTaskConfig, with_reference
from xrlflight.envs.spec import Bound, EnvSpec

NAME = "jsbsim"
NUM_READOUT = len(sim.READOUT_KEYS)
_DEG = np.pi / 180.0
# The task's outputs (pitch_task: q, V, alpha, theta, h, n, gamma) from the readout, and the
# factor that takes each to the task's units (deg -> rad).
_OUT_INDEX = (sim.R_Q, sim.R_V, sim.R_ALPHA, sim.R_THETA, sim.R_H, sim.R_N, sim.R_GAMMA)
_OUT_SCALE = (_DEG, 1.0, _DEG, _DEG, 1.0, 1.0, _DEG)


@dataclass(frozen=True)
class JSBSimPitchConfig(PitchTaskConfig):
    """The pitch task (`pitch_task.PitchTaskConfig`) on a nonlinear JSBSim aircraft, plus:

    sim: the aircraft, its trim condition and what is held (`jsbsim_sim.SimConfig`; the
    rewards' altitude thresholds are absolute: 1900 m, 1915 m below the default trim
    altitude of 2000 m).
    load_limits_g: the envelope's load-factor bound (the T-37's limit loads, -3 .. +6.67 g).
    workers: JSBSim processes that step a batch of aircraft in parallel (1: in this process).
    A batch is what a vmapped step holds: the rollouts of verification, the seeds of a group.
    """

    sim: sim.SimConfig = field(default_factory=sim.SimConfig)
    load_limits_g: tuple[float, float] = (-3.0, 6.67)
    workers: int = 1


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class JSBSimParams:
    """The aircraft's own parameters (`PitchParams.aircraft`)."""

    trim_readout: jax.Array  # [NUM_READOUT] the trim readout (absolute, READOUT_KEYS units)
    sim_key: str = field(metadata=dict(static=True))
    workers: int = field(metadata=dict(static=True))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class JSBSimPlant:
    history_deg: jax.Array  # float32 [max_steps] the elevator (absolute deg) of each step taken
    y: jax.Array  # float32 [NUM_READOUT] the readout's deviation from trim
    end: jax.Array  # int32 index into jsbsim_sim.END_REASONS (0: flying)


JSBSimState = PitchState  # with a JSBSimPlant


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
    pitch_task.check_task(config)
    if isinstance(config.workers, bool) or not isinstance(config.workers, int) or \
            config.workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {config.workers!r}")


@functools.lru_cache(maxsize=16)
def host_cache(sim_key: str) -> sim.SimCache:
    """This process's simulators of one configuration (built on first use)."""
    return sim.SimCache(sim.SimConfig.from_key(sim_key))


def trim_outputs(trim: np.ndarray) -> np.ndarray:
    """The task's outputs y [7] (rad, m/s, m, g) of a readout (READOUT_KEYS units)."""
    return np.asarray(trim, float)[list(_OUT_INDEX)] * np.asarray(_OUT_SCALE)


def make_params(config: JSBSimPitchConfig | None = None, reference=None) -> PitchParams:
    config = config or JSBSimPitchConfig()
    check_config(config)
    key = config.sim.key()
    trim = host_cache(key).trim_readout
    e_lo, e_hi = sim.elevator_range_deg(config.sim)
    lo, hi = config.elevator_limits_deg
    if lo < e_lo - 1e-6 or hi > e_hi + 1e-6:
        raise ValueError(
            f"elevator_limits_deg {config.elevator_limits_deg} exceed the {config.sim.aircraft}'s "
            f"elevator travel [{e_lo:.2f}, {e_hi:.2f}] deg"
        )
    aircraft = JSBSimParams(trim_readout=jnp.asarray(trim, jnp.float32), sim_key=key,
                            workers=config.workers)
    return pitch_task.make_params(
        config, AIRCRAFT, aircraft, trim_outputs(trim), float(np.deg2rad(trim[sim.R_DE])),
        envelope(config), reference, dtype=jnp.float32,
    )


# ---- the host step ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=16)
def host_pool(sim_key: str, workers: int) -> sim.SimPool:
    """This process's pool of JSBSim worker processes for one configuration (closed at exit)."""
    pool = sim.SimPool(sim.SimConfig.from_key(sim_key), workers)
    atexit.register(pool.close)
    return pool


# The host call takes one array and returns one (`host_call`: pure_callback's own cost, per
# operand and result, was about half of a step's host time on one core with four and two).
# Operand [..., max_steps + 3]: the elevator history (deg), then the step index, the elevator
# of this step (deg) and skip (1: no simulation), all float32 (exact for steps below 2**24).
# Result [..., NUM_READOUT + 1]: the readout's deviation from trim, then the end reason.
_STEP, _ELEVATOR, _SKIP = -3, -2, -1


@functools.lru_cache(maxsize=16)
def _host_step(sim_key: str, workers: int = 1):
    def step(packed):
        packed = np.asarray(packed, np.float32)
        batch = packed.shape[:-1]
        p = packed.reshape(-1, packed.shape[-1])
        cache = host_cache(sim_key)
        trim = cache.trim_readout
        out = np.zeros((p.shape[0], NUM_READOUT + 1), np.float32)
        first: dict[bytes, int] = {}  # one simulation per distinct (history, elevator)
        todo, owner = [], {}
        for i, row in enumerate(p):
            if row[_SKIP]:
                continue
            history, d = row[: int(row[_STEP])], row[_ELEVATOR]
            owner[i] = first.setdefault(history.tobytes() + d.tobytes(), i)
            if owner[i] == i:
                todo.append((i, history, d))
        if workers > 1 and len(todo) > 1:
            results = host_pool(sim_key, workers).advance(todo)
        else:
            results = [cache.advance(hh, dd) for _, hh, dd in todo]
        for (i, _, _), (readout, code) in zip(todo, results, strict=True):
            out[i, :NUM_READOUT], out[i, NUM_READOUT] = readout - trim, code
        for i, j in owner.items():
            out[i] = out[j]
        return out.reshape(*batch, NUM_READOUT + 1)

    return step


def simulate(plant: JSBSimPlant, step, delta_e_deg: jax.Array, skip: jax.Array,
             params: JSBSimParams):
    """(readout deviation [NUM_READOUT], end reason) after one step at delta_e_deg, computed on
    the host (`jsbsim_sim.SimCache`); skipped (zeros) where `skip`. Under `vmap` the batch
    shares one host call (the K seeds of a trainer, the rollouts of a verification)."""
    f32 = jnp.float32
    packed = jnp.concatenate([
        plant.history_deg,
        jnp.stack([jnp.asarray(step, f32), jnp.asarray(delta_e_deg, f32), jnp.asarray(skip, f32)]),
    ])
    out = host_call(_host_step(params.sim_key, params.workers), packed, NUM_READOUT + 1)
    return out[:NUM_READOUT], out[NUM_READOUT].astype(jnp.int32)


# ---- the aircraft's pure functions (pitch_task.Aircraft) -------------------------------------


def _initial(key, params: PitchParams) -> JSBSimPlant:
    """The trim state (no simulation needed: the trim readout is in the params)."""
    del key
    return JSBSimPlant(history_deg=jnp.zeros(params.max_steps, jnp.float32),
                       y=jnp.zeros(NUM_READOUT, jnp.float32), end=jnp.zeros((), jnp.int32))


def _live(plant: JSBSimPlant, step, params: PitchParams) -> jax.Array:
    return (plant.end == 0) & (step < params.max_steps)


def _advance(plant: JSBSimPlant, delta_e_rad, step, params: PitchParams) -> JSBSimPlant:
    de_deg = jnp.asarray((delta_e_rad + params.delta_e_trim_rad) * (180.0 / jnp.pi),
                         jnp.float32)
    skip = ~_live(plant, step, params)
    y_new, end_new = simulate(plant, step, de_deg, skip, params.aircraft)
    k = jnp.minimum(step, params.max_steps - 1)
    return JSBSimPlant(
        history_deg=jnp.where(skip, plant.history_deg, plant.history_deg.at[k].set(de_deg)),
        y=jnp.where(skip, plant.y, y_new),
        end=jnp.where(skip, plant.end, end_new),
    )


def _deviations(plant: JSBSimPlant, delta_e_rad, step, params: PitchParams) -> jax.Array:
    return plant.y[jnp.asarray(_OUT_INDEX)] * jnp.asarray(_OUT_SCALE, jnp.float32)


def _outputs(plant: JSBSimPlant, delta_e_rad, step, params: PitchParams) -> jax.Array:
    return params.y_trim + _deviations(plant, delta_e_rad, step, params)


def _extras(plant: JSBSimPlant, params: PitchParams) -> dict:
    t = params.aircraft.trim_readout
    return {"phi_deg": t[sim.R_PHI] + plant.y[sim.R_PHI],
            "h_agl_m": t[sim.R_AGL] + plant.y[sim.R_AGL], "end_reason": plant.end}


AIRCRAFT = pitch_task.Aircraft(initial=_initial, advance=_advance, outputs=_outputs,
                               deviations=_deviations, live=_live, ended=lambda p: p.end,
                               extras=_extras)
reset_to_profile = pitch_task.reset_to_profile
reset, step, physical = pitch_task.reset, pitch_task.step, pitch_task.physical
decode_observation = pitch_task.decode_observation


def envelope(config: JSBSimPitchConfig) -> tuple[Bound, ...]:
    """Where the nonlinear aircraft flies: below its stall and within its limit loads."""
    c = config.sim
    return (
        Bound("alpha_deg", c.alpha_min_deg, c.stall_alpha_deg, "deg",
              f"angle of attack within the {c.aircraft}'s usable range (below the stall)"),
        Bound("n_g", config.load_limits_g[0], config.load_limits_g[1], "g",
              f"load factor within the {c.aircraft}'s limit loads"),
    )


def make_spec(config: JSBSimPitchConfig | None = None, name: str = NAME) -> EnvSpec:
    """The pitch task's spec on this aircraft (from the configuration alone: no simulation)."""
    config = config or JSBSimPitchConfig()
    c = config.sim
    return pitch_task.make_spec(
        config, name=name,
        title=(f"pitch tracking on the JSBSim {c.aircraft} (nonlinear, trimmed at "
               f"{c.h_m:g} m, {c.V_m_s:g} m/s)"),
        envelope=envelope(config), fixed_length=False,
        max_batch=sim.CACHE_CAPACITY * config.workers,  # batch i steps in worker i % workers
        aircraft=f"JSBSim {c.aircraft} (nonlinear, trimmed at {c.h_m:g} m, {c.V_m_s:g} m/s)",
    )


# The Gymnasium face (envs.gym): the task's profile option, the end reason in words.
GYM_FACE = pitch_gym.pitch_face(
    profile=pitch_gym.profile_reset(pitch_task.reset_to_profile),
    end_reason=lambda state: end_reason_text(state.plant.end),
    extra_info=lambda state, readout: {"end_reason": end_reason_text(readout["end_reason"])},
    render=pitch_gym.jsbsim_line,
)


def make_entry(name: str, config_cls: type) -> EnvEntry:
    """The registry entry of the pitch task on a nonlinear JSBSim aircraft (its defaults in
    `config_cls`, a JSBSimPitchConfig)."""
    spec = functools.partial(make_spec, name=name)

    def make(config=None, reference=None) -> FunctionalEnv:
        config = with_reference(config or config_cls(), reference)
        return FunctionalEnv(spec=spec(config), reset=reset, step=step, physical=physical,
                             params=make_params(config), config=config,
                             sensed=decode_observation)

    return EnvEntry(name=name, config_cls=config_cls, make=make, spec=spec,
                    reference_field="reference", continuations=make_continuations,
                    gym=GYM_FACE)


def end_reason_text(code) -> str:
    return sim.END_REASONS[int(code)]


ENTRY = make_entry(NAME, JSBSimPitchConfig)
make_jsbsim_env = ENTRY.make
