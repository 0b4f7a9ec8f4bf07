"""The functional environment interface every compiled training loop flies on.

An environment is a bundle of pure functions over frozen, pytree-registered dataclasses, in
the manner of Gymnax:

    state, obs = reset(key, params)
    state, obs, reward, terminated, truncated = step(key, state, action, params)

`reward` is a float32 vector with one entry per reward type (the MO-Gymnasium convention).
`terminated` marks a true end (no bootstrap); `truncated` marks a time limit (bootstrap).
Neither function resets automatically: the training loop decides what happens at an end.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax

ResetFn = Callable[[jax.Array, Any], tuple[Any, jax.Array]]
StepFn = Callable[
    [jax.Array, Any, jax.Array, Any], tuple[Any, jax.Array, jax.Array, jax.Array, jax.Array]
]


@dataclass(frozen=True)
class FunctionalEnv:
    """A functional environment: its pure reset/step, its parameters and its shape.

    Attributes:
        name: a short identifier, e.g. "citation-pitch".
        reset: `reset(key, params) -> (state, obs)`.
        step: `step(key, state, action, params) -> (state, obs, reward[C], terminated, truncated)`.
        params: the environment parameters passed to reset and step (a pytree).
        obs_dim: length of the (flat, float32) observation vector.
        num_actions: number of discrete actions.
        reward_names: one display name per reward type, in reward-vector order.
        max_steps: the episode time limit in agent steps.
    """

    name: str
    reset: ResetFn
    step: StepFn
    params: Any
    obs_dim: int
    num_actions: int
    reward_names: tuple[str, ...]
    max_steps: int

    @property
    def num_rewards(self) -> int:
        return len(self.reward_names)
