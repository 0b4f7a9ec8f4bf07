"""Tabular drQ and drSARSA (thesis Algorithm 2.6, after Juozapaitis et al. 2019).

One table per reward type, ``q[c, s, a]``. After each step (s, a, r[C], s'), every type is
moved towards its own target with the same bootstrap action a':

    q[c, s, a] += alpha * (r[c] + gamma * q[c, s', a'] - q[c, s, a])

where a' = argmax_a sum_c q[c, s', a] for drQ and a' = the epsilon-greedy action drawn at s'
(the next action taken, unless the episode ends there) for drSARSA. A terminal s' gives no
bootstrap; a time-limit truncation does. Behaviour is epsilon-greedy on the summed table;
argmax ties go to the lowest action index.

Training is one compiled `lax.scan` over steps on a functional environment (`FunctionalEnv`)
with auto-reset inside, so it is deterministic for a seed. The observation must be a one-hot
vector over ``obs_dim`` states (as CliffWorld's is); the state index is its argmax.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs.core import FunctionalEnv

Algorithm = Literal["drq", "drsarsa"]


@dataclass(frozen=True)
class TabularConfig:
    """Training settings (defaults follow the thesis' CliffWorld run where it has one).

    Attributes:
        algorithm: "drq" (off-policy, greedy bootstrap) or "drsarsa" (on-policy).
        num_steps: environment steps to train for.
        gamma: discount factor.
        learning_rate: alpha, or its scale when `lr_decay_power` > 0.
        lr_decay_power: alpha = learning_rate / n(s, a) ** power, with n(s, a) the visit count
            of the pair being updated (this one included); 0 keeps alpha constant.
        epsilon_start: exploration rate of the first episode.
        epsilon_end: exploration rate from episode `epsilon_decay_episodes` on.
        epsilon_decay_episodes: episodes of linear decay from start to end (0: end at once).
    """

    algorithm: Algorithm = "drq"
    num_steps: int = 50_000
    gamma: float = 0.99
    learning_rate: float = 0.1
    lr_decay_power: float = 0.0
    epsilon_start: float = 0.9
    epsilon_end: float = 0.1
    epsilon_decay_episodes: int = 1250

    def __post_init__(self):
        if self.algorithm not in ("drq", "drsarsa"):
            raise ValueError(f"algorithm must be 'drq' or 'drsarsa', got {self.algorithm!r}")
        if self.num_steps < 1:
            raise ValueError(f"num_steps must be at least 1, got {self.num_steps}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate must be in (0, 1], got {self.learning_rate}")
        if self.lr_decay_power < 0.0:
            raise ValueError(f"lr_decay_power must be >= 0, got {self.lr_decay_power}")
        for name in ("epsilon_start", "epsilon_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.epsilon_decay_episodes < 0:
            raise ValueError("epsilon_decay_episodes must be >= 0")


@dataclass(frozen=True)
class TabularResult:
    """What training returns.

    Attributes:
        q: float32 [C, S, A] decomposed action values.
        step_rewards: float32 [num_steps] summed reward of each step.
        episode_ends: bool [num_steps] True where an episode ended (terminated or truncated).
    """

    q: np.ndarray
    step_rewards: np.ndarray
    episode_ends: np.ndarray

    @property
    def num_episodes(self) -> int:
        """Completed episodes."""
        return int(self.episode_ends.sum())

    def episode_returns(self) -> np.ndarray:
        """Undiscounted summed return of each completed episode, float64 [num_episodes]."""
        ends = np.flatnonzero(self.episode_ends)
        sums = np.cumsum(self.step_rewards, dtype=np.float64)[ends]
        return np.diff(sums, prepend=0.0)

    def greedy_policy(self) -> np.ndarray:
        """Greedy action on the summed table per state, int [S]."""
        return np.asarray(greedy_actions(jnp.asarray(self.q)))


def greedy_actions(q: jax.Array) -> jax.Array:
    """argmax_a sum_c q[c, s, a] for every state: int32 [S] (ties: lowest index)."""
    return jnp.argmax(q.sum(axis=0), axis=-1).astype(jnp.int32)


def epsilon_greedy(key: jax.Array, q: jax.Array, s: jax.Array, epsilon: jax.Array) -> jax.Array:
    """With probability epsilon a uniform action, else argmax_a sum_c q[c, s, a] (int32)."""
    k_explore, k_action = jax.random.split(key)
    uniform = jax.random.randint(k_action, (), 0, q.shape[-1])
    return _choose(jax.random.uniform(k_explore), uniform, q[:, s].sum(axis=0), epsilon)


def _choose(u: jax.Array, uniform: jax.Array, q_sum: jax.Array, epsilon: jax.Array) -> jax.Array:
    """Epsilon-greedy from pre-drawn randomness: u ~ U[0, 1), uniform ~ U{0..A-1}."""
    return jnp.where(u < epsilon, uniform, jnp.argmax(q_sum)).astype(jnp.int32)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class _Rates:
    """The numeric settings as traced float32 scalars, so they do not trigger recompiles."""

    gamma: jax.Array
    learning_rate: jax.Array
    lr_decay_power: jax.Array
    epsilon_start: jax.Array
    epsilon_end: jax.Array
    epsilon_decay_episodes: jax.Array

    @classmethod
    def of(cls, config: TabularConfig) -> _Rates:
        return cls(**{f: jnp.float32(getattr(config, f)) for f in cls.__dataclass_fields__})


def _uniform_action(u: jax.Array, num_actions: int) -> jax.Array:
    """Map u ~ U[0, 1) to a uniform action index (int32)."""
    return jnp.minimum((u * num_actions).astype(jnp.int32), num_actions - 1)


def epsilon_at(episode: jax.Array, config: TabularConfig | _Rates) -> jax.Array:
    """Linear decay from epsilon_start to epsilon_end over epsilon_decay_episodes (float32)."""
    decay = jnp.float32(config.epsilon_decay_episodes)
    frac = jnp.where(decay > 0, jnp.clip(episode / jnp.maximum(decay, 1.0), 0.0, 1.0), 1.0)
    start, end = jnp.float32(config.epsilon_start), jnp.float32(config.epsilon_end)
    return start + frac * (end - start)


@functools.lru_cache(maxsize=32)
def _compiled_train(reset, step, num_states, num_actions, num_rewards, algorithm, num_steps):
    """A jitted ``train(key, params, rates) -> (q, step_rewards, episode_ends)``."""

    def train(key, params, rates: _Rates):
        # All randomness is drawn up front, in bulk; the loop itself draws none.
        k_first, k_env, k_u = jax.random.split(key, 3)
        env_keys = jax.random.split(k_env, (num_steps, 2))  # [T, 2]: step, reset
        # Per step, two epsilon-greedy draws (u < epsilon, then a uniform action from u2).
        u = jax.random.uniform(k_u, (num_steps + 1, 2, 2))
        explore, uniform = u[..., 0], _uniform_action(u[..., 1], num_actions)
        env_state, obs = reset(k_first, params)
        fresh_states, fresh_obs = jax.vmap(reset, in_axes=(0, None))(env_keys[:, 1], params)
        draws = (
            env_keys[:, 0], fresh_states, jnp.argmax(fresh_obs, axis=-1).astype(jnp.int32),
            explore[1:], uniform[1:],
        )
        s = jnp.argmax(obs).astype(jnp.int32)
        q = jnp.zeros((num_rewards, num_states, num_actions), jnp.float32)
        a = _choose(explore[0, 0], uniform[0, 0], q[:, s].sum(0), epsilon_at(0, rates))
        visits = jnp.zeros((num_states, num_actions), jnp.int32)
        carry = (q, visits, env_state, s, a, jnp.int32(0))

        def body(carry, draw):
            q, visits, env_state, s, a, episode = carry
            k_step, fresh_state, s_fresh, u, uniform = draw
            env_state2, obs2, reward, terminated, truncated = step(k_step, env_state, a, params)
            s2 = jnp.argmax(obs2).astype(jnp.int32)
            a2 = _choose(u[0], uniform[0], q[:, s2].sum(0), epsilon_at(episode, rates))
            a_boot = jnp.argmax(q[:, s2].sum(axis=0)) if algorithm == "drq" else a2
            bootstrap = jnp.where(terminated, 0.0, rates.gamma)
            target = reward + bootstrap * q[:, s2, a_boot]
            n = visits[s, a] + 1
            alpha = rates.learning_rate * n.astype(jnp.float32) ** (-rates.lr_decay_power)
            q = q.at[:, s, a].add(alpha * (target - q[:, s, a]))
            visits = visits.at[s, a].set(n)

            done = jnp.logical_or(terminated, truncated)
            episode = episode + done.astype(jnp.int32)
            a_fresh = _choose(u[1], uniform[1], q[:, s_fresh].sum(0), epsilon_at(episode, rates))
            env_state = jax.tree_util.tree_map(
                lambda f, c: jnp.where(done, f, c), fresh_state, env_state2
            )
            s = jnp.where(done, s_fresh, s2)
            a = jnp.where(done, a_fresh, a2)
            return (q, visits, env_state, s, a, episode), (reward.sum(), done)

        carry, (rewards, dones) = jax.lax.scan(body, carry, draws)
        return carry[0], rewards, dones

    return jax.jit(train)


def train_tabular(
    env: FunctionalEnv, config: TabularConfig | None = None, seed: int = 0
) -> TabularResult:
    """Train drQ or drSARSA (per `config.algorithm`) on a one-hot-observation environment."""
    config = config or TabularConfig()
    train = _compiled_train(
        env.reset, env.step, env.obs_dim, env.num_actions, env.num_rewards, config.algorithm,
        config.num_steps,
    )
    out = train(jax.random.key(seed), env.params, _Rates.of(config))
    q, rewards, dones = jax.device_get(out)
    return TabularResult(
        q=np.asarray(q), step_rewards=np.asarray(rewards), episode_ends=np.asarray(dones)
    )


def train_drq(env: FunctionalEnv, seed: int = 0, **settings) -> TabularResult:
    """drQ: `train_tabular` with algorithm "drq"; keyword settings are TabularConfig fields."""
    return train_tabular(env, TabularConfig(algorithm="drq", **settings), seed)


def train_drsarsa(env: FunctionalEnv, seed: int = 0, **settings) -> TabularResult:
    """drSARSA: `train_tabular` with algorithm "drsarsa"; settings are TabularConfig fields."""
    return train_tabular(env, TabularConfig(algorithm="drsarsa", **settings), seed)
