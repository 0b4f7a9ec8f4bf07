"""A fixed-capacity circular replay buffer as a pytree of arrays (jit- and scan-friendly)."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Replay:
    obs: jax.Array  # [N, obs_dim] float32
    action: jax.Array  # [N] int32
    reward: jax.Array  # [N, C] float32
    next_obs: jax.Array  # [N, obs_dim] float32
    next_action: jax.Array  # [N] int32, the action taken at next_obs (for SARSA targets)
    terminated: jax.Array  # [N] bool: true end, no bootstrap (time limits are not stored here)
    pos: jax.Array  # int32 next write index
    size: jax.Array  # int32 number of valid entries

    @property
    def capacity(self) -> int:
        return self.action.shape[0]


def init_replay(capacity: int, obs_dim: int, num_rewards: int) -> Replay:
    return Replay(
        obs=jnp.zeros((capacity, obs_dim), jnp.float32),
        action=jnp.zeros((capacity,), jnp.int32),
        reward=jnp.zeros((capacity, num_rewards), jnp.float32),
        next_obs=jnp.zeros((capacity, obs_dim), jnp.float32),
        next_action=jnp.zeros((capacity,), jnp.int32),
        terminated=jnp.zeros((capacity,), bool),
        pos=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
    )


def add(buf: Replay, obs, action, reward, next_obs, next_action, terminated, mask=None) -> Replay:
    """Write one transition at `pos`, overwriting the oldest when full.

    mask: optional bool scalar. Where False, `pos` and `size` stay as they are: the row at
    `pos` is written anyway but is not a transition of the buffer. It is either past the valid
    entries or the oldest one, which the next write replaces; a caller that masks a write
    does not sample until its next unmasked write (as the trainer, whose updates need an
    unmasked step). Writing unconditionally keeps the write in place: a read of the old row to
    keep it would make XLA copy the whole buffer.
    """
    i = buf.pos
    cap = buf.capacity
    advance = jnp.ones((), bool) if mask is None else mask
    return Replay(
        obs=buf.obs.at[i].set(obs),
        action=buf.action.at[i].set(action),
        reward=buf.reward.at[i].set(reward),
        next_obs=buf.next_obs.at[i].set(next_obs),
        next_action=buf.next_action.at[i].set(next_action),
        terminated=buf.terminated.at[i].set(terminated),
        pos=jnp.where(advance, (i + 1) % cap, i),
        size=jnp.where(advance, jnp.minimum(buf.size + 1, cap), buf.size),
    )


def sample(buf: Replay, key: jax.Array, batch_size: int) -> dict[str, jax.Array]:
    """A uniform minibatch (with replacement) from the valid entries."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    return {
        "obs": buf.obs[idx],
        "action": buf.action[idx],
        "reward": buf.reward[idx],
        "next_obs": buf.next_obs[idx],
        "next_action": buf.next_action[idx],
        "terminated": buf.terminated[idx],
    }
