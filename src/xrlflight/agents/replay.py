"""A fixed-capacity circular replay buffer as a pytree of arrays (jit- and scan-friendly).

Transitions of one environment are written in the order they happen, so the rows after a
sampled row are its episode's next steps until a row marked `episode_end`: that is what
n-step returns (`sample(..., n_step=n)`) read.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Replay:
    obs: jax.Array  # [N, obs_dim] float32
    action: jax.Array  # [N] int32 action indices, or [N, action_dim] float32 action vectors
    reward: jax.Array  # [N, C] float32
    next_obs: jax.Array  # [N, obs_dim] float32
    next_action: jax.Array  # like `action`: the action taken at next_obs (SARSA targets)
    terminated: jax.Array  # [N] bool: true end, no bootstrap (time limits are not stored here)
    episode_end: jax.Array  # [N] bool: the episode ended here (terminated or truncated)
    pos: jax.Array  # int32 next write index
    size: jax.Array  # int32 number of valid entries
    # [N] int32: for how many steps, this one included, the row's action was fixed before
    # the step (a held manoeuvre; 1 for a free decision). None: not recorded (no manoeuvre
    # heads learn from this buffer)
    hold_left: jax.Array | None = None
    # [N, C] float32: a frozen policy's values V_c of obs and next_obs, stored when acting
    # (they never change, so targets need no network pass). None: not stored
    value_obs: jax.Array | None = None
    value_next: jax.Array | None = None
    # [N] bool: the row's action was the greedy one (the plan's, for plan heads); None: not
    # recorded
    greedy: jax.Array | None = None

    @property
    def capacity(self) -> int:
        return self.action.shape[0]


def init_replay(capacity: int, obs_dim: int, num_rewards: int, holds: bool = False,
                values: bool = False, greedy: bool = False,
                action_dim: int | None = None) -> Replay:
    """An empty buffer; `holds`: also record each row's `hold_left`; `values`: also store a
    frozen policy's values (`value_obs`, `value_next`); `action_dim`: store float32 action
    vectors of that size (a continuous action space) instead of int32 indices."""
    if action_dim is None:
        action_shape, action_dtype = (capacity,), jnp.int32
    else:
        action_shape, action_dtype = (capacity, action_dim), jnp.float32
    return Replay(
        obs=jnp.zeros((capacity, obs_dim), jnp.float32),
        action=jnp.zeros(action_shape, action_dtype),
        reward=jnp.zeros((capacity, num_rewards), jnp.float32),
        next_obs=jnp.zeros((capacity, obs_dim), jnp.float32),
        next_action=jnp.zeros(action_shape, action_dtype),
        terminated=jnp.zeros((capacity,), bool),
        episode_end=jnp.zeros((capacity,), bool),
        pos=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
        hold_left=jnp.ones((capacity,), jnp.int32) if holds else None,
        value_obs=jnp.zeros((capacity, num_rewards), jnp.float32) if values else None,
        value_next=jnp.zeros((capacity, num_rewards), jnp.float32) if values else None,
        greedy=jnp.zeros((capacity,), bool) if greedy else None,
    )


def add(
    buf: Replay, obs, action, reward, next_obs, next_action, terminated, mask=None,
    episode_end=None, hold_left=None, values=None, greedy=None,
) -> Replay:
    """Write one transition at `pos`, overwriting the oldest when full.

    episode_end: the episode ended with this step (terminated or truncated at a time limit);
    default `terminated` (right for a caller without time limits). hold_left: the row's
    commitment (`Replay.hold_left`), for a buffer that records it; values: (V(obs),
    V(next_obs)) for a buffer that stores them; greedy: the action was the greedy one.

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
        episode_end=buf.episode_end.at[i].set(terminated if episode_end is None else episode_end),
        pos=jnp.where(advance, (i + 1) % cap, i),
        size=jnp.where(advance, jnp.minimum(buf.size + 1, cap), buf.size),
        hold_left=(
            None if buf.hold_left is None
            else buf.hold_left.at[i].set(1 if hold_left is None else hold_left)
        ),
        value_obs=None if buf.value_obs is None else buf.value_obs.at[i].set(values[0]),
        value_next=None if buf.value_next is None else buf.value_next.at[i].set(values[1]),
        greedy=None if buf.greedy is None else buf.greedy.at[i].set(
            False if greedy is None else greedy),
    )


def sample(
    buf: Replay, key: jax.Array, batch_size: int, n_step: int = 1, gamma: float = 1.0
) -> dict[str, jax.Array]:
    """A uniform minibatch (with replacement) from the valid entries.

    n_step > 1: each sampled row i starts an n-step transition over the rows i, i+1, ...,
    i+m-1 of its episode, m = min(n_step, steps to its episode's end, rows written after i
    + 1): "reward" is sum_j gamma^j r_(i+j) [B, C], "next_obs", "next_action" and
    "terminated" are those of row i+m-1, and "discount" [B] is gamma^m, the factor of the
    bootstrap (Sutton and Barto 2018, section 7.1; uncorrected for exploration, as in
    Rainbow, Hessel et al. 2018).
    """
    if n_step < 1:
        raise ValueError(f"n_step must be at least 1, got {n_step}")
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    if n_step > 1:
        return _n_step_batch(buf, idx, n_step, gamma)
    return {
        "obs": buf.obs[idx],
        "action": buf.action[idx],
        "reward": buf.reward[idx],
        "next_obs": buf.next_obs[idx],
        "next_action": buf.next_action[idx],
        "terminated": buf.terminated[idx],
    }


def _n_step_batch(buf: Replay, idx: jax.Array, n_step: int, gamma: float) -> dict[str, jax.Array]:
    cap = buf.capacity
    # rows from idx to the newest one (pos - 1), idx included: the most an n-step can read
    available = jnp.mod(buf.pos - 1 - idx, cap) + 1
    reward = jnp.zeros_like(buf.reward[idx])
    last = idx
    running = jnp.ones(idx.shape, bool)  # still inside the episode and the written rows
    m = jnp.zeros(idx.shape, jnp.int32)
    for j in range(n_step):
        row = jnp.mod(idx + j, cap)
        take = running & (j < available)
        reward = reward + jnp.where(take[:, None], gamma**j * buf.reward[row], 0.0)
        last = jnp.where(take, row, last)
        m = m + take
        running = take & ~buf.episode_end[row]
    return {
        "obs": buf.obs[idx],
        "action": buf.action[idx],
        "reward": reward,
        "next_obs": buf.next_obs[last],
        "next_action": buf.next_action[last],
        "terminated": buf.terminated[last],
        "discount": jnp.asarray(gamma, reward.dtype) ** m,
    }
