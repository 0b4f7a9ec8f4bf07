"""Gymnasium faces of the functional cores (their ids are registered by envs.registration).

`CitationPitchEnv` calls the same jitted `reset`/`step` as the compiled trainer, then converts
to numpy. It follows MO-Gymnasium's vector-reward convention: the reward is a float32 array
(one entry per reward type), with `reward_space`, `reward_dim` and, ours, `reward_names`.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import jax
import numpy as np
from gymnasium import spaces

from xrlflight.envs import citation
from xrlflight.envs.core import checked_config, checked_options
from xrlflight.envs.references import ReferenceProfile
from xrlflight.envs.registration import CITATION_ID, CLIFFWORLD_ID, register_envs  # noqa: F401

# CITATION_ID, CLIFFWORLD_ID and register_envs are re-exported from envs.registration (the
# "gymnasium.envs" plugin entry point in pyproject.toml names xrlflight.envs.gym:register_envs).

_jit_reset = jax.jit(citation.reset)
_jit_reset_to = jax.jit(citation.reset_to_profile)
_jit_step = jax.jit(citation.step)
_jit_violations = jax.jit(citation.envelope_violations)


def checked_action(action, space: spaces.Discrete, names) -> int:
    """`action` as an int, or a ValueError that lists the actions by index and name."""
    if isinstance(action, np.ndarray) and action.shape == ():
        action = action.item()
    bad = isinstance(action, bool | np.bool_) or not isinstance(action, int | np.integer)
    if bad or not space.contains(int(action)):
        raise ValueError(
            f"invalid action {action!r}: expected an integer in [0, {space.n}) "
            f"({', '.join(f'{i}: {n}' for i, n in enumerate(names))})"
        )
    return int(action)


class StateError(ValueError):
    """The simulation reached a NaN or infinite state."""


class CitationPitchEnv(gym.Env):
    """Pitch tracking on the linear Citation 500 model (SPEC sections 1-3).

    Args:
        reference: "scenario-1", "scenario-2", "training" (one of the training tasks drawn per
            episode), a profile file path, a ReferenceProfile, or a list of these.
        config: a `citation.CitationConfig` (defaults: the thesis task; its `perturbations`
            fly the robustness cases of docs/robustness.md).
        render_mode: None or "ansi" (a one-line text readout of the aircraft).

    Step returns (obs[8] float32 in [-1, 1], reward[3] float32, terminated, truncated at 30 s,
    info) where info holds "reward_sum", the absolute physical outputs (theta_deg,
    theta_ref_deg, q_deg_s, V_m_s, alpha_deg, h_m, n_g, gamma_deg, delta_e_deg, t_s),
    "outside_envelope" (bool: the state is outside the model's envelope, `citation.ENVELOPE`)
    and "envelope_violations" (the keys of the bounds it is outside). `terminated` is False
    unless the config sets `terminate_outside_envelope`, which ends the episode there.
    `reset(options={"profile": i})` starts on profile i (an integer) of the reference list.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 20}

    def __init__(
        self,
        reference: str | Path | ReferenceProfile | list = "training",
        config: citation.CitationConfig | None = None,
        render_mode: str | None = None,
    ):
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.config = checked_config(config, citation.CitationConfig)
        self.params = citation.make_params(self.config, reference)
        self.render_mode = render_mode
        # Gymnasium keeps its registry entry in `spec`; what the task is lives in `env_spec`.
        self.env_spec = citation.make_spec(self.config)
        self.reward_names = self.env_spec.reward_names
        self.action_names = self.env_spec.action_names
        self.reward_dim = self.env_spec.num_rewards
        self.action_space = spaces.Discrete(self.env_spec.num_actions)
        self.observation_space = spaces.Box(
            -1.0, 1.0, shape=(self.env_spec.obs_dim,), dtype=np.float32
        )
        low, high = self.env_spec.reward_bounds()
        self.reward_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self._state: citation.CitationState | None = None
        self._terminated = False

    @property
    def num_profiles(self) -> int:
        return int(self.params.theta_ref_rad.shape[0])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        options = checked_options(options, ("profile",))
        super().reset(seed=seed)
        self._terminated = False
        if "profile" in options:
            idx = profile_index(options["profile"])
            if not 0 <= idx < self.num_profiles:
                raise ValueError(f"profile index {idx} out of range [0, {self.num_profiles})")
            # A key for the disturbances' noise and turbulence, drawn only where there are any
            # (so the generator's stream, and the profiles later resets draw, stay as before).
            key = self._draw_key() if self.params.disturbance.random else None
            self._state, obs = _jit_reset_to(idx, self.params, key)
        else:
            self._state, obs = _jit_reset(self._draw_key(), self.params)
        return np.asarray(obs, np.float32), self._info(np.zeros(3, np.float32))

    def _draw_key(self) -> jax.Array:
        return jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1)))

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = checked_action(action, self.action_space, self.action_names)
        if bool(self._state.step >= self.params.max_steps):
            raise RuntimeError("the episode has ended (truncated at the time limit); call reset()")
        if self._terminated:
            raise RuntimeError(
                "the episode has ended (terminated outside the model's envelope); call reset()"
            )
        check_finite(self._state)
        state, obs, reward, terminated, truncated = _jit_step(
            None, self._state, int(action), self.params
        )
        check_finite(state, when="after the step")
        self._state = state
        self._terminated = bool(terminated)
        reward = np.asarray(reward, np.float32)
        return (
            np.asarray(obs, np.float32),
            reward,
            bool(terminated),
            bool(truncated),
            self._info(reward),
        )

    def _info(self, reward: np.ndarray) -> dict:
        info = {k: float(v) for k, v in citation.physical(self._state, self.params).items()}
        info["reward_sum"] = float(np.sum(reward))
        outside = np.asarray(_jit_violations(self._state, self.params))
        info["outside_envelope"] = bool(outside.any())
        info["envelope_violations"] = [
            k for k, o in zip(citation.ENVELOPE_KEYS, outside, strict=True) if o
        ]
        return info

    @property
    def state(self) -> citation.CitationState:
        """The current core state (for copying, verification and explanation)."""
        return self._state

    def set_state(self, state: citation.CitationState) -> None:
        """Continue from a copy of a core state (checked for NaN and infinity)."""
        check_finite(state)
        self._state = state

    def render(self):
        if self.render_mode != "ansi" or self._state is None:
            return None
        p = self._info(np.zeros(3))
        return (
            f"t={p['t_s']:5.2f}s theta={p['theta_deg']:6.2f} (ref {p['theta_ref_deg']:6.2f}) deg "
            f"q={p['q_deg_s']:6.2f} deg/s n={p['n_g']:5.3f} g h={p['h_m']:7.1f} m "
            f"de={p['delta_e_deg']:6.2f} deg"
        )


def profile_index(value) -> int:
    """A profile index from `reset(options={"profile": ...})`: an integer, not a bool, a float
    or a string (1.7 or "1" is refused rather than read as 1)."""
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iu":
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(
            f"options['profile'] must be an integer profile index, got {value!r} "
            f"({type(value).__name__})"
        )
    return int(value)


def check_finite(state: citation.CitationState, when: str = "") -> None:
    """Raise StateError naming the components if the state holds NaN or infinity."""
    x = np.asarray(state.x)
    bad = [n for n, v in zip(citation.model.STATE_NAMES, x, strict=True) if not np.isfinite(v)]
    if not np.isfinite(np.asarray(state.delta_e_rad)):
        bad.append("delta_e")
    if bad:
        where = f" {when}" if when else ""
        raise StateError(f"non-finite aircraft state{where} in {', '.join(bad)}: x = {x.tolist()}")


register_envs()
