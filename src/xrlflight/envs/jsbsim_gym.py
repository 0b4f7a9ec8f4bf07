"""The Gymnasium face of the JSBSim pitch task (`xrlflight/JSBSimPitch-v0`).

It calls the same jitted `reset`/`step` as every compiled loop (`jsbsim_pitch`), so a
Gymnasium user, the host-side training loop and the compiled rollout fly the same aircraft.
The reward is a float32 vector (MO-Gymnasium), `info` holds the absolute readout and, at a
termination, `end_reason` in words (non-finite state, ground contact, stall).
"""

from __future__ import annotations

import gymnasium as gym
import jax
import numpy as np
from gymnasium import spaces

from xrlflight.envs import jsbsim_pitch as jp
from xrlflight.envs.core import checked_config, checked_options
from xrlflight.envs.gym import checked_action, profile_index

_jit_reset = jax.jit(jp.reset)
_jit_reset_to = jax.jit(jp.reset_to_profile)
_jit_step = jax.jit(jp.step)


class JSBSimPitchEnv(gym.Env):
    """Pitch tracking on a nonlinear JSBSim aircraft (default: the T-37 at 2000 m, 90 m/s).

    Args:
        reference: as for `CitationPitchEnv` ("training", "scenario-1", "family", a file, ...).
        config: a `jsbsim_pitch.JSBSimPitchConfig` (the aircraft, its trim, the task).
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 20}

    def __init__(self, reference=None, config: jp.JSBSimPitchConfig | None = None,
                 render_mode: str | None = None):
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.render_mode = render_mode
        self._closed = False
        self.config = checked_config(config, jp.JSBSimPitchConfig)
        self.params = jp.make_params(self.config, reference)
        self.env_spec = jp.make_spec(self.config)
        self.reward_names = self.env_spec.reward_names
        self.action_names = self.env_spec.action_names
        self.reward_dim = self.env_spec.num_rewards
        self.action_space = spaces.Discrete(self.env_spec.num_actions)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(self.env_spec.obs_dim,),
                                            dtype=np.float32)
        low, high = self.env_spec.reward_bounds()
        self.reward_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self._state: jp.JSBSimState | None = None

    @property
    def num_profiles(self) -> int:
        return int(self.params.refs.theta_ref_rad.shape[0])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open()
        options = checked_options(options, ("profile",))
        super().reset(seed=seed)
        if "profile" in options:
            idx = profile_index(options["profile"])
            if not 0 <= idx < self.num_profiles:
                raise ValueError(f"profile index {idx} out of range [0, {self.num_profiles})")
            self._state, obs = _jit_reset_to(idx, self.params)
        else:
            key = jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1)))
            self._state, obs = _jit_reset(key, self.params)
        return np.asarray(obs, np.float32), self._info(np.zeros(3, np.float32))

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the environment is closed; make a new one")

    def close(self) -> None:
        """No step or reset after this (the simulator's state is given up)."""
        self._closed = True
        self._state = None
        super().close()

    def render(self) -> str | None:
        """One line of the state with render_mode "ansi"; None otherwise (Gymnasium's rule)."""
        if self.render_mode != "ansi" or self._state is None:
            return None
        p = self._info(np.zeros(3))
        return (f"t={p['t_s']:5.2f}s theta={p['theta_deg']:6.2f} (ref "
                f"{p['theta_ref_deg']:6.2f}) deg n={p['n_g']:5.3f} g h={p['h_m']:7.1f} m")

    def step(self, action):
        self._check_open()
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = checked_action(action, self.action_space, self.action_names)
        if int(self._state.end) != 0:
            raise RuntimeError(f"the flight has ended ({jp.end_reason_text(self._state.end)}); "
                               "call reset()")
        if int(self._state.step) >= self.params.max_steps:
            raise RuntimeError("the episode has ended (truncated at the time limit); call reset()")
        state, obs, reward, terminated, truncated = _jit_step(None, self._state, int(action),
                                                              self.params)
        self._state = state
        reward = np.asarray(reward, np.float32)
        return np.asarray(obs, np.float32), reward, bool(terminated), bool(truncated), \
            self._info(reward)

    def _info(self, reward: np.ndarray) -> dict:
        p = jp.physical(self._state, self.params)
        info = {k: float(v) for k, v in p.items() if k != "end_reason"}
        info["reward_sum"] = float(np.sum(reward))
        info["end_reason"] = jp.end_reason_text(self._state.end)
        return info

    @property
    def state(self) -> jp.JSBSimState:
        """The current state: its elevator history names the aircraft's state exactly."""
        return self._state
