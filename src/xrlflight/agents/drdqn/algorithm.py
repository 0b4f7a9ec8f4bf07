"""drDQN (thesis Algorithm 1) and its relatives, in one readable place.

One Q-network per reward type c, held as one stacked ensemble; one target ensemble; one Adam
over all parameters with the per-type losses summed (the same computation as one Adam per
network, because the parameter sets are disjoint). For a minibatch (s, a, r[C], s', a', done):

    a+      = argmax_a' sum_c Qhat_c(s', a')            joint greedy action, target networks
    y_c     = r_c + gamma * (1 - done) * Qhat_c(s', a+)
    L_c     = mean_i SmoothL1(y_c,i - Q_c(s_i, a_i))    (PyTorch's SmoothL1Loss, beta = 1)

Variants through the configuration:
- DQN: the same code with C = 1 on the summed reward (`decomposed=False`).
- drDSARSA: bootstrap on the next action actually taken, a' (`target="sarsa"`).
- decomposed Double DQN (`double_q`; van Hasselt et al. 2016, decomposed as in Juozapaitis
  et al. 2019): a+ = argmax_a' sum_c Q_c(s', a') from the online networks, each type's value
  of it from its own target network.
- bounded heads (`bounded_heads`): a type whose rewards are never positive (its range in the
  environment spec) gets a network that cannot output a positive value, and vice versa.
- n-step returns (`n_step = n`; Sutton and Barto 2018, section 7.1, as in Rainbow): the
  target sums the next n rewards of the stored trajectory (fewer at an episode's end) and
  bootstraps with gamma^n, y_c = sum_j gamma^j r_c,j + gamma^n (1 - done) Qhat_c(s_n, a+):
  each type's value is carried back n steps per update, not one.
`done` is true termination only: a time-limit truncation bootstraps, because the state
carries no clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import optax

from xrlflight.agents import networks
from xrlflight.agents.drdqn.manoeuvres import ManoeuvreConfig
from xrlflight.agents.sacd import config as sacd_config

METHODS = ("drdqn", "dqn", "drdsarsa", "dsarsa")
# Every method this configuration describes: drDQN's and the other types that read it, with
# a table of their own (SAC-D: `sacd`, agents/sacd/).
ALL_METHODS = METHODS + sacd_config.METHODS


@dataclass(frozen=True)
class AgentConfig:
    """Hyperparameters (defaults: the thesis's Table 2 and SPEC section 4); SAC-D
    (`method = "sacd"`, agents/sacd/) reads the shared ones and its own table `sacd`."""

    method: str = "drdqn"  # drdqn | dqn | drdsarsa | dsarsa | sacd
    hidden: tuple[int, ...] = (128, 128, 128)
    init_std: float | None = 1.0 / 128  # weights and biases ~ N(0, 1/128); None: LeCun
    learning_rate: float = 5e-5
    adam_eps: float = 1e-8
    gamma: float = 0.99
    buffer_size: int = 1_000_000
    batch_size: int = 64
    target_update_steps: int = 8192
    huber_delta: float = 1.0
    epsilon_start: float = 0.75
    epsilon_end: float = 0.1
    epsilon_decay_episodes: int = 5500
    # When learning starts is not given by the thesis (ours): updates begin once the buffer
    # holds this many transitions; one update per environment step after that.
    learning_starts: int = 10_000
    train_every_steps: int = 1
    double_q: bool = False  # decomposed Double DQN targets
    bounded_heads: bool = False  # outputs bounded by the sign of each reward type's range
    n_step: int = 1  # n-step returns: the target sums n rewards before it bootstraps
    # learned values of manoeuvres beside the one-step heads (agents/drdqn/manoeuvres.py)
    manoeuvres: ManoeuvreConfig = field(default_factory=ManoeuvreConfig)
    # SAC-D's own settings (agents/sacd/config.py), read only by method "sacd"
    sacd: sacd_config.SACDConfig = field(default_factory=sacd_config.SACDConfig)

    def __post_init__(self):
        if self.method not in ALL_METHODS:
            raise ValueError(
                f"agent.method must be one of {', '.join(ALL_METHODS)}, got {self.method!r}"
            )
        checks = [
            ("learning_rate", self.learning_rate > 0),
            ("gamma", 0 <= self.gamma <= 1),
            ("batch_size", self.batch_size > 0),
            ("buffer_size", self.buffer_size > 0),
            ("target_update_steps", self.target_update_steps > 0),
            ("epsilon_start", 0 <= self.epsilon_start <= 1),
            ("epsilon_end", 0 <= self.epsilon_end <= 1),
            ("epsilon_decay_episodes", self.epsilon_decay_episodes > 0),
            ("learning_starts", self.learning_starts >= 0),
            ("train_every_steps", self.train_every_steps > 0),
            ("hidden", all(h > 0 for h in self.hidden)),
            ("huber_delta", self.huber_delta > 0),
            ("n_step", self.n_step >= 1),
        ]
        for name, ok in checks:
            if not ok:
                raise ValueError(f"agent.{name} has an invalid value: {getattr(self, name)!r}")
        if self.batch_size > self.buffer_size:
            raise ValueError(
                f"agent.batch_size ({self.batch_size}) must not exceed agent.buffer_size "
                f"({self.buffer_size})"
            )

    @property
    def decomposed(self) -> bool:
        return self.method in ("drdqn", "drdsarsa", "sacd")

    @property
    def sarsa(self) -> bool:
        return self.method in ("drdsarsa", "dsarsa")


def epsilon_at(episode, cfg: AgentConfig):
    """Linear decay per episode from epsilon_start (episode 0) to epsilon_end, then constant."""
    frac = jnp.clip(episode / cfg.epsilon_decay_episodes, 0.0, 1.0)
    return cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)


def num_nets(cfg: AgentConfig, num_rewards: int) -> int:
    return num_rewards if cfg.decomposed else 1


def agent_reward(reward: jax.Array, cfg: AgentConfig) -> jax.Array:
    """The reward the networks learn: the vector (drDQN) or its sum as a 1-vector (DQN)."""
    return reward if cfg.decomposed else jnp.sum(reward, axis=-1, keepdims=True)


def head_signs(cfg: AgentConfig, reward_ranges) -> tuple[float, ...]:
    """The sign each network's output is bounded to, from the reward types' (low, high)
    per-step ranges: -1 never positive, +1 never negative, 0 either. DQN's one network
    learns the sum, whose range is the sum of the ranges."""
    ranges = list(reward_ranges)
    if not cfg.decomposed:
        ranges = [(sum(lo for lo, _ in ranges), sum(hi for _, hi in ranges))]

    def sign(lo, hi):
        return -1.0 if hi <= 0 else (1.0 if lo >= 0 else 0.0)

    return tuple(sign(lo, hi) for lo, hi in ranges)


def init_params(
    key, cfg: AgentConfig, obs_dim: int, num_actions: int, num_rewards: int,
    reward_ranges=None,
):
    """The networks' initial parameters; with `bounded_heads`, `reward_ranges` [(low, high)
    per reward type] (from the environment spec) set the output bounds."""
    sizes = (obs_dim, *cfg.hidden, num_actions)
    params = networks.init_ensemble(key, num_nets(cfg, num_rewards), sizes, cfg.init_std)
    if cfg.bounded_heads:
        if reward_ranges is None:
            raise ValueError("bounded heads need the reward types' ranges")
        params = networks.bound_heads(params, head_signs(cfg, reward_ranges))
    return params


def make_optimizer(cfg: AgentConfig) -> optax.GradientTransformation:
    return optax.adam(cfg.learning_rate, eps=cfg.adam_eps)


def greedy_action(params, obs: jax.Array) -> jax.Array:
    """argmax_a sum_c Q_c(obs, a); ties go to the lowest index."""
    return jnp.argmax(networks.q_values(params, obs).sum(-1), axis=-1)


def epsilon_greedy(key, params, obs, epsilon, num_actions: int) -> jax.Array:
    return epsilon_greedy_q(key, networks.q_values(params, obs), epsilon, num_actions)


def epsilon_greedy_q(key, q, epsilon, num_actions: int) -> jax.Array:
    """epsilon_greedy from the Q-values q [A, C] of the observation."""
    k_explore, k_action = jax.random.split(key)
    random_action = jax.random.randint(k_action, (), 0, num_actions)
    return jnp.where(
        jax.random.uniform(k_explore) < epsilon, random_action, jnp.argmax(q.sum(-1), axis=-1)
    )


def huber(x, delta: float):
    """SmoothL1 / Huber: 0.5 x^2 / delta for |x| < delta, |x| - 0.5 delta beyond."""
    ax = jnp.abs(x)
    return jnp.where(ax < delta, 0.5 * x**2 / delta, ax - 0.5 * delta)


def td_targets(target_params, batch: dict, cfg: AgentConfig, params=None) -> jax.Array:
    """y [B, C] of Algorithm 1 (or its SARSA variant), from the target ensemble; with
    `double_q` the joint greedy action comes from the online `params`."""
    q_next = networks.q_values(target_params, batch["next_obs"])  # [B, A, C]
    if cfg.sarsa:
        a_next = batch["next_action"]
    elif cfg.double_q:
        q_online = networks.q_values(params, batch["next_obs"])
        a_next = jnp.argmax(q_online.sum(-1), axis=-1)
    else:
        a_next = jnp.argmax(q_next.sum(-1), axis=-1)  # the joint greedy a+
    q_next_a = jnp.take_along_axis(q_next, a_next[:, None, None], axis=1)[:, 0, :]  # [B, C]
    not_done = 1.0 - batch["terminated"].astype(q_next_a.dtype)
    discount = batch.get("discount", cfg.gamma)  # gamma^m of an n-step batch
    discount = jnp.reshape(discount, jnp.shape(discount) + (1,) * (jnp.ndim(discount) > 0))
    return agent_reward(batch["reward"], cfg) + discount * not_done[:, None] * q_next_a


def losses(params, target_params, batch: dict, cfg: AgentConfig) -> jax.Array:
    """Per-type losses [C]: mean over the batch of the Huber TD error."""
    y = jax.lax.stop_gradient(td_targets(target_params, batch, cfg, params))
    q = networks.q_values(params, batch["obs"])  # [B, A, C]
    q_a = jnp.take_along_axis(q, batch["action"][:, None, None], axis=1)[:, 0, :]
    return huber(y - q_a, cfg.huber_delta).mean(axis=0)


def update(params, target_params, opt_state, batch, cfg: AgentConfig, optimizer):
    """One gradient step on sum_c L_c. Returns (params, opt_state, losses [C])."""
    loss_fn = lambda p: (lambda per_type: (per_type.sum(), per_type))(  # noqa: E731
        losses(p, target_params, batch, cfg)
    )
    (_, per_type), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, per_type
