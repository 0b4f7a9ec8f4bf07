"""One Gymnasium face for every `FunctionalEnv` (its ids are registered by envs.registration).

`FunctionalGymEnv` reads only the environment's spec (actions, reward types, observation
range, envelope, length) and calls its pure functions, jitted, the same ones the compiled
trainer calls; what an environment adds (reset options, state checks, end reasons, extra info,
its text rendering) comes from its registry entry (`EnvEntry.gym`, a `gym_face.GymFace`).

Rewards follow MO-Gymnasium by default (`reward="vector"`): `step` returns the float32 vector
(one entry per reward type), with `reward_space`, `reward_dim` and, ours, `reward_names`.
`reward="sum"` returns their sum, a float, for learners that take one reward. Either way
`info` holds the vector (`reward_vector`), the named components (`reward_components`) and the
sum (`reward_sum`), besides the environment's readout.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import jax
import numpy as np
from gymnasium import spaces

from xrlflight.envs import registry
from xrlflight.envs.core import FunctionalEnv, checked_config, checked_options
from xrlflight.envs.gym_face import GymFace, StateError, profile_index  # noqa: F401
from xrlflight.envs.registration import (  # noqa: F401
    CITATION_ID,
    CLIFFWORLD_ID,
    JSBSIM_ID,
    register_envs,
)
from xrlflight.envs.spec import Bound, EnvSpec

# StateError and profile_index are re-exported from envs.gym_face; the ids and register_envs
# from envs.registration (the "gymnasium.envs" plugin entry point in pyproject.toml names
# xrlflight.envs.gym:register_envs).

REWARD_MODES = ("vector", "sum")
RENDER_MODES = ("ansi",)


@functools.cache
def _jitted(fn):
    """One compiled function per environment function, shared by every instance."""
    return jax.jit(fn)


@functools.cache
def _keyed_step(step):
    """`step` on the wrapper's own key stream, split inside the compiled call."""

    @jax.jit
    def run(key, state, action, params):
        key, sub = jax.random.split(key)
        return (key, *step(sub, state, action, params))

    return run


def action_space(spec: EnvSpec) -> spaces.Space:
    """The Gymnasium action space of a spec: a Box of the bounds of its continuous action
    (`EnvSpec.continuous_action`; an environment that offers both was configured for it, as
    the pitch task's "rate" command), else Discrete over its named actions."""
    if spec.continuous_action is None:
        return spaces.Discrete(spec.num_actions)
    c = spec.continuous_action
    return spaces.Box(np.asarray(c.low, np.float32), np.asarray(c.high, np.float32),
                      dtype=np.float32)


def checked_action(action, space: spaces.Space, names: tuple[str, ...] = ()):
    """`action` as the core takes it (an int for Discrete, a float array for Box), or a
    ValueError naming what is wrong and what is expected."""
    if isinstance(space, spaces.Discrete):
        return _discrete_action(action, space, names)
    if isinstance(space, spaces.Box):
        return _box_action(action, space)
    raise TypeError(f"no action handling for a {type(space).__name__} action space")


def _discrete_action(action, space: spaces.Discrete, names: tuple[str, ...]) -> int:
    if isinstance(action, np.ndarray) and action.shape == ():
        action = action.item()
    bad = isinstance(action, bool | np.bool_) or not isinstance(action, int | np.integer)
    if bad or not space.contains(int(action)):
        start, n = int(space.start), int(space.n)
        listed = ", ".join(f"{i}: {name}" for i, name in enumerate(names, start=start))
        raise ValueError(
            f"invalid action {action!r}: an action must be an integer in [{start}, {start + n})"
            + (f" ({listed})" if listed else "")
        )
    return int(action)


def _box_action(action, space: spaces.Box) -> np.ndarray:
    expected = (f"an action must be a finite number array of shape {space.shape} within "
                f"[{space.low.tolist()}, {space.high.tolist()}]")
    given = np.asarray(action) if not isinstance(action, str) else None
    if given is None or given.dtype.kind not in "iuf":
        raise ValueError(f"invalid action {action!r}: {expected}")
    value = given.astype(space.dtype)
    if value.shape != space.shape or not np.all(np.isfinite(value)) or not space.contains(value):
        raise ValueError(f"invalid action {action!r}: {expected}")
    return value


def _scalar(value):
    """A readout value as a Python scalar (bool, int or float) or list."""
    value = np.asarray(value)
    if value.shape != ():
        return value.tolist()
    if value.dtype.kind == "b":
        return bool(value)
    return int(value) if value.dtype.kind in "iu" else float(value)


def envelope_violations(readout: dict, envelope: tuple[Bound, ...]) -> list[str]:
    """The keys of the envelope bounds the readout is outside (a value not finite is outside),
    compared in float32 as the compiled core compares them."""
    out = []
    for b in envelope:
        v = np.float32(readout[b.key])
        if not (np.float32(b.low) <= v <= np.float32(b.high)):
            out.append(b.key)
    return out


def _check_modes(render_mode, reward) -> None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
    if reward not in REWARD_MODES:
        raise ValueError(
            f"reward must be 'vector' (one entry per reward type, MO-Gymnasium) or 'sum' (their "
            f"sum, one float), got {reward!r}"
        )


class FunctionalGymEnv(gym.Env):
    """A `FunctionalEnv` with the Gymnasium API (and MO-Gymnasium's reward conventions).

    Args:
        env: the functional environment (spec, pure functions, params).
        face: what the environment adds (`gym_face.GymFace`; default: nothing).
        render_mode: None or "ansi" (a text readout).
        reward: "vector" (the reward vector, MO-Gymnasium) or "sum" (its sum, a float).

    `step` returns (obs float32 within the spec's `obs_range`, reward, terminated, truncated,
    info); info holds the readout (`env.physical`, absolute, with units in the keys),
    "reward_sum", "reward_vector", "reward_components" ({reward type: value}), for an
    environment with an envelope "outside_envelope" (bool) and "envelope_violations" (keys),
    and the face's extras. After an end, `step` refuses until `reset`; after `close`, both do.
    """

    def __init__(self, env: FunctionalEnv, face: GymFace | None = None,
                 render_mode: str | None = None, reward: str = "vector"):
        _check_modes(render_mode, reward)
        self.functional = env
        self.face = face or GymFace()
        spec = env.spec
        fps = self.face.render_fps or (1.0 / spec.dt_s if spec.dt_s else None)
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": fps}
        self.render_mode = render_mode
        self.reward_mode = reward
        # Gymnasium keeps its registry entry in `spec`; what the task is lives in `env_spec`.
        self.env_spec = spec
        self.config = env.config
        self.params = env.params
        self.reward_names = spec.reward_names
        self.action_names = spec.action_names
        self.reward_dim = spec.num_rewards
        self.action_space = action_space(spec)
        low, high = spec.obs_range
        self.observation_space = spaces.Box(low, high, shape=(spec.obs_dim,), dtype=np.float32)
        r_low, r_high = spec.reward_bounds()
        self.reward_space = spaces.Box(low=r_low, high=r_high, dtype=np.float32)
        self._options = {o.name: o for o in self.face.reset_options}
        self._reset = _jitted(env.reset)
        self._step = _keyed_step(env.step)
        self._physical = _jitted(env.physical)
        self._state = None
        self._key = None
        self._ended: str | None = None  # why the episode ended, once it has
        self._closed = False

    # ---- the Gymnasium API -------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open()
        options = checked_options(options, tuple(self._options))
        if len(options) > 1:
            raise ValueError(f"reset(options=...): give one of {', '.join(map(repr, options))}")
        super().reset(seed=seed)
        drawn = []

        def draw_key():
            drawn.append(jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1))))
            return drawn[-1]

        if options:
            ((name, value),) = options.items()
            state, obs = self._options[name].start(self.params, value, draw_key)
        else:
            state, obs = self._reset(draw_key(), self.params)
        # The steps' keys: a stream of their own from the episode's key (0 where none was drawn).
        self._key = jax.random.fold_in(drawn[0] if drawn else jax.random.PRNGKey(0), 1)
        self._state, self._ended = state, None
        return np.asarray(obs, np.float32), self._info(np.zeros(self.reward_dim, np.float32))

    def step(self, action):
        self._check_open()
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = checked_action(action, self.action_space, self.action_names)
        if self._ended is not None:
            raise RuntimeError(f"the episode has ended ({self._ended}); call reset()")
        check = self.face.check_state
        if check is not None:
            check(self._state, "")
        self._key, state, obs, reward, terminated, truncated = self._step(
            self._key, self._state, action, self.params
        )
        if check is not None:
            check(state, "after the step")
        self._state = state
        terminated, truncated = bool(terminated), bool(truncated)
        if terminated:
            why = self.face.end_reason
            self._ended = why(state) if why is not None else "terminated"
        elif truncated:
            self._ended = "truncated at the time limit"
        vector = np.asarray(reward, np.float32)
        info = self._info(vector)
        out = vector if self.reward_mode == "vector" else info["reward_sum"]
        return np.asarray(obs, np.float32), out, terminated, truncated, info

    def render(self) -> str | None:
        """The "ansi" text of the state (the face's, or a line of the spec's state keys);
        None with render_mode None (Gymnasium's rule)."""
        if self.render_mode != "ansi":
            return None
        readout = None if self._state is None else self._readout()
        if self.face.render_ansi is not None:
            return self.face.render_ansi(readout)
        if readout is None:
            return None
        keys = self.env_spec.state_keys or tuple(readout)
        return " ".join(f"{k}={readout[k]:.4g}" if isinstance(readout[k], float)
                        else f"{k}={readout[k]}" for k in keys)

    def close(self) -> None:
        """No step or reset after this (what the environment holds is given up)."""
        if not self._closed and self.face.close is not None:
            self.face.close(self.functional)
        self._closed = True
        self._state = None
        super().close()

    # ---- the core state -------------------------------------------------------------------

    @property
    def state(self):
        """The current core state (for copying, verification and explanation)."""
        return self._state

    def set_state(self, state) -> None:
        """Continue from a copy of a core state (checked by the face's `check_state`)."""
        self._check_open()
        if self.face.check_state is not None:
            self.face.check_state(state, "")
        self._state, self._ended = state, None

    # ---- helpers ------------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the environment is closed; make a new one")

    def _readout(self) -> dict:
        values = jax.device_get(self._physical(self._state, self.params))
        return {k: _scalar(v) for k, v in values.items()}

    def _info(self, vector: np.ndarray) -> dict:
        readout = self._readout()
        info = dict(readout)
        info["reward_sum"] = float(np.sum(vector))
        info["reward_vector"] = vector.copy()
        info["reward_components"] = {
            n: float(v) for n, v in zip(self.reward_names, vector, strict=True)
        }
        if self.env_spec.envelope:
            outside = envelope_violations(readout, self.env_spec.envelope)
            info["outside_envelope"] = bool(outside)
            info["envelope_violations"] = outside
        if self.face.extra_info is not None:
            info.update(self.face.extra_info(self._state, readout))
        return info


def make(env_name: str, *, reference=None, config=None, render_mode: str | None = None,
         reward: str = "vector") -> FunctionalGymEnv:
    """The registered environment `env_name` (`envs.registry`) with the Gymnasium API.

    reference: the reference to fly (for an environment with references; default: the
    configuration's own); config: its configuration, or a dict of its settings (default: its
    defaults); render_mode and reward as for `FunctionalGymEnv`. The Gymnasium ids
    (`xrlflight/CitationPitch-v0`, ...) name this function with their environment's name.
    """
    _check_modes(render_mode, reward)  # before an environment (a simulator) is built
    entry = registry.entry(env_name)
    config = checked_config(config, entry.config_cls)
    if reference is not None:
        config = registry.with_reference(env_name, config, reference)
    return FunctionalGymEnv(entry.make(config), face=entry.gym, render_mode=render_mode,
                            reward=reward)


register_envs()
