"""The reward-vector bridge: a Gymnasium environment somebody else wrote, as a `FunctionalEnv`.

`--env` (a `TrainConfig.env`) names it as `gymnasium:ID`, `mo-gymnasium:ID` or
`package.module:Class` (a class made without arguments). Its reward types come from

- an MO-Gymnasium environment: the vector reward, its `reward_space` giving each type's
  bounds (names from `MO_NAMES` where known, else the environment's `reward_names`, else
  "reward i");
- any other environment: the named components of `info["reward_components"]` (a dict, the
  same names every step), checked on every step to sum to the scalar reward; bounds from the
  environment's `reward_bounds` ({name: (low, high)}) where it declares them, else unknown.

The environment runs on the host, reached from compiled code through `jax.pure_callback`
like the JSBSim aircraft: its state in compiled code is its episode's seed and its actions so
far (`HostState`), and `host_sim.HostSims` keeps the live environments that hold them, or
re-simulates one it does not hold. So the one compiled trainer (run folders, checkpoints,
exact resume), the rollout, `explain`, `verify` and the viewer take it unchanged; verification
first checks that an episode replays exactly (`replay_mismatch`). A face (`BridgeFace`) may
name its actions, observations and reward types, and give a readout and series in units
(`envs/lunar_lander.py`).
"""

from __future__ import annotations

import functools
import importlib
import json
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs.core import EnvEntry, FunctionalEnv
from xrlflight.envs.host_sim import HostSims
from xrlflight.envs.spec import ContinuousAction, EnvSpec, Limit, RewardType, Series

COMPONENTS_KEY = "reward_components"
SOURCES = ("gymnasium", "mo-gymnasium")  # and "package.module:Class"
SEED_SPACE = 2**30  # training episodes draw their seeds below this; evaluations use seeds above
SUM_TOLERANCE = 1e-6  # relative, on float64: the components' sum against the scalar reward
# Names of MO-Gymnasium's reward vectors (its environments do not name them).
MO_NAMES = {
    "mo-lunar-lander-v3": ("landing", "shaping", "main engine fuel", "side engine fuel"),
    "deep-sea-treasure-v0": ("treasure", "time"),
    "deep-sea-treasure-concave-v0": ("treasure", "time"),
    "deep-sea-treasure-mirrored-v0": ("treasure", "time"),
}
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
           "#999999")


class BridgeError(ValueError):
    """An environment the bridge cannot take; the message says what to do."""


@dataclass(frozen=True)
class BridgeConfig:
    """A bridged environment's settings. max_steps: the episode's time limit in steps (0: the
    environment's own, its `max_episode_steps`)."""

    max_steps: int = 0


@dataclass(frozen=True)
class BridgeFace:
    """What an environment module says about its bridged environment (all optional but make).

    make() -> the Gymnasium environment; title; action_names; obs_names; reward_types (in
    reward order: names, colours, per-step bounds, words); readout(obs) -> {key: value} in
    units (pure jnp, from the flat observation); series, limits, state_keys and dt_s as in
    `EnvSpec`; track: (x key, y key) of the readout, a path the viewer draws in the plane.
    """

    make: Callable
    title: str = ""
    action_names: tuple[str, ...] = ()
    obs_names: tuple[str, ...] = ()
    reward_types: tuple[RewardType, ...] = ()
    readout: Callable | None = None
    series: tuple[Series, ...] = ()
    limits: tuple[Limit, ...] = ()
    state_keys: tuple[str, ...] = ()
    dt_s: float | None = None
    track: tuple[str, str] | None = None
    # Given with the names above, the spec needs no probe (it is built at import, for presets)
    max_steps: int = 0
    obs_range: tuple[float, float] | None = None

    @property
    def complete(self) -> bool:
        return bool(self.action_names and self.obs_names and self.reward_types
                    and self.max_steps and self.obs_range)


# ---- the reward vector -------------------------------------------------------------------


def reward_vector(reward, info, names: tuple[str, ...], where: str) -> np.ndarray:
    """The reward vector [C] float32 of one step: a vector reward as is, or the components of
    `info[COMPONENTS_KEY]` in `names` order, checked to sum to the scalar reward."""
    r = np.asarray(reward, np.float64)
    if r.ndim == 1:
        if r.size != len(names):
            raise BridgeError(f"{where}: a reward vector of {r.size} entries, expected "
                              f"{len(names)} ({', '.join(names)})")
        return r.astype(np.float32)
    parts = info.get(COMPONENTS_KEY) if isinstance(info, dict) else None
    if parts is None:
        raise BridgeError(
            f"{where} gives a scalar reward and no info['{COMPONENTS_KEY}']: return a dict "
            "of named rewards that sum to the reward there (a wrapper), or use an environment "
            "with a vector reward (MO-Gymnasium)")
    if set(parts) != set(names):
        raise BridgeError(f"{where}: info['{COMPONENTS_KEY}'] names {sorted(parts)}, but the "
                          f"first step named {sorted(names)}: give the same names every step")
    vec = np.array([float(parts[n]) for n in names], np.float64)
    total = float(vec.sum())
    if not abs(total - float(r)) <= SUM_TOLERANCE * max(1.0, abs(float(r))):
        raise BridgeError(
            f"{where}: info['{COMPONENTS_KEY}'] sum to {total!r} but the reward is "
            f"{float(r)!r}: the components must add up to the reward on every step")
    return vec.astype(np.float32)


# ---- resolving a name --------------------------------------------------------------------


def is_bridge_name(name: str) -> bool:
    return ":" in name


def _maker(name: str) -> Callable:
    source, _, target = name.partition(":")
    if not target:
        raise BridgeError(f"environment {name!r}: give gymnasium:ID, mo-gymnasium:ID or "
                          "package.module:Class")
    if source in SOURCES:
        if source == "mo-gymnasium":
            try:
                import mo_gymnasium
            except ImportError:
                raise BridgeError(f"{name} needs MO-Gymnasium: pip install mo-gymnasium "
                                  "(or the project's test extra)") from None
            make = mo_gymnasium.make
        else:
            make = gym.make
        try:
            gym.spec(target)
        except gym.error.Error:
            raise BridgeError(
                f"unknown {source} environment {target!r}: give a registered id (list them "
                "with gymnasium.pprint_registry())") from None

        def made():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return make(target)

        return made
    try:
        cls = getattr(importlib.import_module(source), target)
    except (ImportError, AttributeError) as err:
        raise BridgeError(f"environment {name!r}: cannot import {target} from {source} "
                          f"({err}); give package.module:Class of an importable class") from None
    return cls


# ---- describing an environment -----------------------------------------------------------


@dataclass(frozen=True)
class Described:
    """What the bridge learned from one probe of an environment: its spec and the host side."""

    spec: EnvSpec
    make: Callable
    observe: Callable[[np.ndarray], np.ndarray]
    rewards: Callable
    action_shape: tuple[int, ...]  # () discrete; (dim,) continuous
    readout: Callable
    track: tuple[str, str] | None = None


def _observer(space, where: str) -> tuple[Callable, tuple[str, ...], tuple[float, float]]:
    if isinstance(space, gym.spaces.Discrete):
        n = int(space.n)
        eye = np.eye(n, dtype=np.float32)
        return (lambda o: eye[int(o) - int(space.start)],
                tuple(f"state {i}" for i in range(n)), (0.0, 1.0))
    if isinstance(space, gym.spaces.Box):
        dim = int(np.prod(space.shape))
        lo, hi = float(np.min(space.low)), float(np.max(space.high))
        return (lambda o: np.asarray(o, np.float32).reshape(-1),
                tuple(f"obs[{i}]" for i in range(dim)), (lo, hi) if lo < hi else (-1.0, 1.0))
    raise BridgeError(f"{where}: observation space {space} is not supported: give a Box or a "
                      "Discrete observation (a FlattenObservation wrapper flattens others)")


def _reward_types(env, reward, info, face: BridgeFace | None, target: str, where: str):
    u = env.unwrapped
    space = getattr(u, "reward_space", None)
    if np.ndim(reward) == 1:
        n = int(np.size(reward))
        names = MO_NAMES.get(target) or tuple(getattr(u, "reward_names", ()) or ())
        if len(names) != n:
            names = tuple(f"reward {i}" for i in range(n))
        if space is not None and getattr(space, "shape", None) == (n,):
            bounds = list(zip(np.asarray(space.low, float), np.asarray(space.high, float),
                              strict=True))
        else:
            bounds = [(-np.inf, np.inf)] * n
    else:
        parts = info.get(COMPONENTS_KEY) if isinstance(info, dict) else None
        if parts is None:
            reward_vector(reward, info, (), where)  # raises the error that says what to do
        names = tuple(parts)
        declared = dict(getattr(env, "reward_bounds", None) or {})
        bounds = [tuple(declared.get(n, (-np.inf, np.inf))) for n in names]
    if face is not None and face.reward_types:
        if tuple(r.name for r in face.reward_types) != names:
            raise BridgeError(f"{where}: the face's reward types do not match {names}")
        return face.reward_types, names
    types = tuple(
        RewardType(name, PALETTE[i % len(PALETTE)], float(lo), float(hi))
        for i, (name, (lo, hi)) in enumerate(zip(names, bounds, strict=True))
    )
    return types, names


def _spec(name, face, target, actions, obs_names, types, max_steps, continuous,
          obs_range) -> EnvSpec:
    return EnvSpec(
        name=name,
        title=(face.title if face and face.title else f"{target} (a Gymnasium environment on "
               "the host)"),
        action_names=actions,
        obs_names=face.obs_names if face and face.obs_names else obs_names,
        reward_types=types,
        max_steps=max_steps,
        fixed_length=False,
        dt_s=face.dt_s if face else None,
        series=face.series if face else (),
        limits=face.limits if face else (),
        state_keys=face.state_keys if face else (),
        max_batch=64,
        continuous_action=continuous,
        obs_range=obs_range,
    )


def face_spec(name: str, face: BridgeFace, config: BridgeConfig) -> EnvSpec:
    """The spec of a complete face (`BridgeFace.complete`), without making the environment."""
    return _spec(name, face, "", face.action_names, face.obs_names, face.reward_types,
                 config.max_steps or face.max_steps, None, face.obs_range)


def describe(name: str, config: BridgeConfig, face: BridgeFace | None = None) -> Described:
    """Probe the environment once (a reset and one step) and build its spec (module doc)."""
    make = face.make if face is not None else _maker(name)
    target = name.partition(":")[2]
    env = make()
    where = name
    try:
        observe, obs_names, obs_range = _observer(env.observation_space, where)
        space = env.action_space
        continuous = None
        if isinstance(space, gym.spaces.Discrete):
            n = int(space.n)
            actions = (face.action_names if face and face.action_names
                       else tuple(f"action {i}" for i in range(n)))
            probe_action, action_shape = 0, ()
        elif isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
            actions = ()
            continuous = ContinuousAction(tuple(f"a[{i}]" for i in range(space.shape[0])),
                                          tuple(map(float, space.low)),
                                          tuple(map(float, space.high)))
            probe_action, action_shape = np.zeros(space.shape, np.float32), space.shape
        else:
            raise BridgeError(f"{where}: action space {space} is not supported: give a "
                              "Discrete or a one-dimensional Box action space")
        env.reset(seed=0)
        _, reward, _, _, info = env.step(probe_action)
        types, names = _reward_types(env, reward, info, face, target, where)
        reward_vector(reward, info, names, where)
        limit = config.max_steps or getattr(env.spec, "max_episode_steps", None) or 0
        if limit < 1:
            raise BridgeError(f"{where} has no time limit: give env_config.max_steps")
    finally:
        env.close()
    rewards = lambda r, i: reward_vector(r, i, names, where)  # noqa: E731
    dim = len(obs_names)
    readout = (face.readout if face is not None and face.readout is not None
               else lambda obs: {f"obs_{i}": obs[i] for i in range(min(dim, 16))})
    spec = _spec(name, face, target, actions, obs_names, types, int(limit), continuous,
                 obs_range)
    if face is not None and face.complete and spec != face_spec(name, face, config):
        raise BridgeError(f"{where}: the environment does not match its face (actions, "
                          "observations, reward types or time limit)")
    return Described(spec, make, observe, rewards, tuple(action_shape), readout,
                     face.track if face else None)


# ---- the functional environment ----------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class HostParams:
    """Names the host's environments (a static key: `host`)."""

    key: str = field(metadata=dict(static=True))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class HostState:
    """A host environment's state, named by what made it (module doc)."""

    seed: jax.Array  # int32 the reset's seed
    step: jax.Array  # int32 steps taken
    history: jax.Array  # [max_steps] int32 actions (or [max_steps, dim] float32) taken
    obs: jax.Array  # float32 [obs_dim] the observation now
    over: jax.Array  # bool: the episode has ended


@dataclass
class Host:
    described: Described
    sims: HostSims


_FACES: dict[str, BridgeFace] = {}


@functools.lru_cache(maxsize=32)
def host(key: str) -> Host:
    """This process's host side of one bridged environment and configuration."""
    name, config = json.loads(key)
    d = describe(name, BridgeConfig(**config), _FACES.get(name))
    return Host(d, HostSims(d.make, d.observe, d.rewards))


def host_key(name: str, config: BridgeConfig) -> str:
    return json.dumps([name, asdict(config)])


def _host_reset(key: str):
    def reset(seed):
        sims = host(key).sims
        s = np.asarray(seed).reshape(-1)
        out = np.stack([sims.reset(int(x)) for x in s])
        return out.reshape(*np.shape(seed), -1)

    return reset


def _host_step(key: str, num_rewards: int):
    def step(seed, history, step, action, skip):
        h = host(key)
        batch = np.shape(step)
        seeds, steps = np.asarray(seed).reshape(-1), np.asarray(step).reshape(-1)
        skips = np.asarray(skip).reshape(-1)
        hist = np.asarray(history).reshape(steps.size, *np.shape(history)[len(batch):])
        acts = np.asarray(action).reshape(steps.size, *np.shape(action)[len(batch):])
        dim = len(h.described.spec.obs_names)
        obs = np.zeros((steps.size, dim), np.float32)
        rew = np.zeros((steps.size, num_rewards), np.float32)
        term = np.zeros(steps.size, bool)
        trunc = np.ones(steps.size, bool)
        for i in range(steps.size):
            if skips[i]:
                continue
            out = h.sims.advance(int(seeds[i]), hist[i, : steps[i]], acts[i])
            obs[i], rew[i], term[i], trunc[i] = out.obs, out.reward, out.terminated, out.truncated
        return (obs.reshape(*batch, dim), rew.reshape(*batch, num_rewards),
                term.reshape(batch), trunc.reshape(batch))

    return step


def make_functional(name: str, config: BridgeConfig) -> FunctionalEnv:
    key = host_key(name, config)
    d = host(key).described
    spec = d.spec
    dim, n_r, t_max = spec.obs_dim, spec.num_rewards, spec.max_steps
    hist_dtype = jnp.int32 if spec.discrete else jnp.float32

    def reset(rng, params: HostParams):
        return seeded_reset(jax.random.randint(rng, (), 0, SEED_SPACE, jnp.int32), params,
                            spec, d.action_shape)

    def step(rng, state: HostState, action, params: HostParams):
        del rng  # the host environment draws its own randomness from its seed
        skip = state.over | (state.step >= t_max)
        action = jnp.asarray(action, hist_dtype)
        shapes = (jax.ShapeDtypeStruct((dim,), jnp.float32),
                  jax.ShapeDtypeStruct((n_r,), jnp.float32),
                  jax.ShapeDtypeStruct((), bool), jax.ShapeDtypeStruct((), bool))
        obs, reward, term, trunc = jax.pure_callback(
            _host_step(params.key, n_r), shapes, state.seed, state.history, state.step,
            action, skip, vmap_method="broadcast_all")
        k = jnp.minimum(state.step, t_max - 1)
        trunc = (trunc | (state.step + 1 >= t_max)) & ~term
        new = HostState(
            seed=state.seed,
            step=jnp.where(skip, state.step, state.step + 1),
            history=jnp.where(skip, state.history, state.history.at[k].set(action)),
            obs=jnp.where(skip, state.obs, obs),
            over=state.over | skip | term | trunc,
        )
        return new, new.obs, jnp.where(skip, 0.0, reward), term & ~skip, trunc | skip

    def physical(state: HostState, params: HostParams):
        return {"step": state.step, **d.readout(state.obs)}

    env = FunctionalEnv(spec=spec, reset=reset, step=step, physical=physical,
                        params=HostParams(key), config=config)
    return env


def seeded_reset(seed, params: HostParams, spec: EnvSpec, action_shape=()):
    """(state, obs) of the episode of `seed` (traceable; evaluations give seeds at or above
    SEED_SPACE, which training never draws)."""
    obs = jax.pure_callback(_host_reset(params.key),
                            jax.ShapeDtypeStruct((spec.obs_dim,), jnp.float32), seed,
                            vmap_method="broadcast_all")
    dtype = jnp.int32 if spec.discrete else jnp.float32
    state = HostState(seed=jnp.asarray(seed, jnp.int32), step=jnp.zeros((), jnp.int32),
                      history=jnp.zeros((spec.max_steps, *action_shape), dtype), obs=obs,
                      over=jnp.zeros((), bool))
    return state, obs


def replay_mismatch(env: FunctionalEnv, seed: int, actions, observations) -> int | None:
    """The first step of an episode (seed, actions, observations [n + 1]) that a fresh
    re-simulation does not reproduce exactly, or None."""
    return host(env.params.key).sims.replay_mismatch(seed, actions, observations)


def entry_for(name: str, face: BridgeFace | None = None) -> EnvEntry:
    """The registry entry of a bridged environment (`gymnasium:ID`, ..., or a face's name)."""
    if face is not None:
        _FACES[name] = face
    else:
        _maker(name)  # an unknown id or class is refused here, in one line

    def spec(config: BridgeConfig) -> EnvSpec:
        if face is not None and face.complete:
            return face_spec(name, face, config)
        return host(host_key(name, config)).described.spec

    return EnvEntry(name=name, config_cls=BridgeConfig,
                    make=lambda config: make_functional(name, config), spec=spec)


def is_replayed(env: FunctionalEnv) -> bool:
    """Whether `env` is a bridged one (its states are re-simulated from seed and actions)."""
    return isinstance(env.params, HostParams)


def track_of(env: FunctionalEnv) -> tuple[str, str] | None:
    return host(env.params.key).described.track if is_replayed(env) else None
