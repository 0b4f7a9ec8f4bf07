"""Several seeds in one compiled run, vectorised over seeds with jax.vmap (as PureJaxRL does).

A training run is a pure function of its PRNG key, so K runs of one configuration can share
one XLA program: every leaf of the trainer's carry (networks, optimiser state, replay buffer,
key, counters) gains a leading seed axis of size K, and the metrics of `train_chunk` come out
as [K, chunk_episodes, ...]. Seed i computes what `trainer.make_trainer(...).init(key_i)`
followed by repeated `train_chunk` calls computes alone: the same random streams (threefry
keys are split elementwise under vmap) and the same updates.

Two ways to build it:

- ``"vmap"``: `jax.vmap` of the trainer's own `init` and `train_chunk`. Always correct, but
  under vmap the trainer's `lax.cond`s get batched predicates (whether the episode is still
  running, whether to update), and JAX turns a cond with a batched predicate into a select
  of both branches, so every step pays for both (10-15 % slower than lockstep in
  benchmarks/multiseed_throughput.py).
- ``"lockstep"`` (the default where it applies): the same step, built from the same pieces
  (`env.step`, `drdqn.epsilon_greedy`, `replay.add`, `drdqn.update`), with the per-seed work
  vmapped and the control flow shared. It holds when all seeds of a group are at the same
  episode and their episodes all last the same number of steps (the aircraft task: no
  terminal state, every episode ends by the time limit), because then "still running", "the
  buffer holds learning_starts transitions", "update on this step" and "sync the targets" are
  the same for every seed. Each chunk reports `desync`: whether any seed's episode ended on
  another step than seed 0's; the caller must treat that as an error (it cannot happen on a
  fixed-length task, and `make_multiseed_trainer` only picks lockstep for those).

What can differ from a seed trained alone is the floating-point rounding of the batched matrix
products (XLA may tile a [K, ...] product differently from a single one), which is why the
tests compare metrics to a tolerance, not bit for bit (docs/studies.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from xrlflight.agents import drdqn, replay
from xrlflight.agents import trainer as trainer_mod
from xrlflight.agents.trainer import TrainCarry
from xrlflight.envs.core import FunctionalEnv

MODES = ("lockstep", "vmap")
# Environments whose episodes never end before the time limit (no terminal state).
FIXED_LENGTH_ENVS = frozenset({"citation-pitch"})


@dataclass(frozen=True)
class MultiSeedTrainer:
    """K runs in one program. `init(keys [K, 2]) -> carry`; `train_chunk(carry)` donates it.

    `train_chunk` returns (carry, metrics) with metrics[name] of shape [K, chunk_episodes, ...]
    (the single trainer's metrics per seed) plus metrics["desync"], a bool scalar (always
    False in "vmap" mode).
    """

    single: trainer_mod.Trainer
    num_seeds: int
    mode: str
    init: Callable[[jax.Array], TrainCarry]
    train_chunk: Callable[[TrainCarry], tuple[TrainCarry, dict]]

    @property
    def chunk_episodes(self) -> int:
        return self.single.chunk_episodes


def default_mode(env: FunctionalEnv) -> str:
    return "lockstep" if env.name in FIXED_LENGTH_ENVS else "vmap"


def make_multiseed_trainer(
    env: FunctionalEnv,
    cfg: drdqn.AgentConfig,
    num_seeds: int,
    chunk_episodes: int = 10,
    mode: str | None = None,
) -> MultiSeedTrainer:
    """A trainer for `num_seeds` runs of one configuration, vectorised over seeds."""
    if num_seeds < 1:
        raise ValueError(f"num_seeds must be at least 1, got {num_seeds}")
    mode = mode or default_mode(env)
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    single = trainer_mod.make_trainer(env, cfg, chunk_episodes=chunk_episodes)
    init = jax.jit(jax.vmap(single.init))
    if mode == "vmap":
        vchunk = jax.vmap(single.train_chunk)

        def train_chunk(c):
            c, m = vchunk(c)
            return c, {**m, "desync": jnp.zeros((), bool)}

    else:
        train_chunk = _lockstep_chunk(env, cfg, single.optimizer, chunk_episodes)
    return MultiSeedTrainer(single, num_seeds, mode, init, jax.jit(train_chunk, donate_argnums=0))


def _lockstep_chunk(env: FunctionalEnv, cfg: drdqn.AgentConfig, optimizer, chunk_episodes: int):
    """train_chunk over a seed-batched carry with shared control flow (see the module doc)."""
    n_types = env.num_rewards
    n_nets = drdqn.num_nets(cfg, n_types)

    def act_and_store(key, env_state, obs, action, params, buf, eps):
        # One seed's environment step, next action and replay write (trainer.env_step, live).
        key, k_env, k_act, k_sample = jax.random.split(key, 4)
        env_state2, obs2, reward, term, trunc = env.step(k_env, env_state, action, env.params)
        next_action = drdqn.epsilon_greedy(k_act, params, obs2, eps, env.num_actions)
        buf = replay.add(buf, obs, action, drdqn.agent_reward(reward, cfg), obs2, next_action, term)
        return key, k_sample, env_state2, obs2, next_action, reward, term | trunc, buf

    def learn(params, target_params, opt_state, buf, k_sample):
        batch = replay.sample(buf, k_sample, cfg.batch_size)
        return drdqn.update(params, target_params, opt_state, batch, cfg, optimizer)

    v_act = jax.vmap(act_and_store, in_axes=(0, 0, 0, 0, 0, 0, None))
    v_learn = jax.vmap(learn)

    def env_step(inner, _):
        c, env_state, obs, action, active, eps, ret, loss_sum, n_upd, length, desync = inner

        def live(args):
            c, env_state, obs, action, ret, loss_sum, n_upd, length, desync = args
            key, k_sample, env_state2, obs2, next_action, reward, done, buf = v_act(
                c.key, env_state, obs, action, c.params, c.replay, eps
            )
            step = c.global_step + 1
            # Shared across the group (every seed has the same step count and buffer size).
            do_update = (buf.size[0] >= cfg.learning_starts) & (
                step[0] % cfg.train_every_steps == 0
            )
            params, opt_state, loss = jax.lax.cond(
                do_update,
                lambda: v_learn(c.params, c.target_params, c.opt_state, buf, k_sample),
                lambda: (c.params, c.opt_state, jnp.zeros((done.shape[0], n_nets))),
            )
            sync = step[0] % cfg.target_update_steps == 0
            target = jax.lax.cond(sync, lambda: params, lambda: c.target_params)
            c = TrainCarry(params, target, opt_state, buf, key, step, c.episode)
            desync = desync | jnp.any(done != done[0])
            return (
                c,
                env_state2,
                obs2,
                next_action,
                ~done[0],
                ret + reward,
                loss_sum + loss,
                n_upd + do_update,
                length + 1,
                desync,
            )

        def idle(args):
            c, env_state, obs, action, ret, loss_sum, n_upd, length, desync = args
            return (
                c,
                env_state,
                obs,
                action,
                jnp.zeros((), bool),
                ret,
                loss_sum,
                n_upd,
                length,
                desync,
            )

        out = jax.lax.cond(
            active, live, idle, (c, env_state, obs, action, ret, loss_sum, n_upd, length, desync)
        )
        c, env_state, obs, action, active, ret, loss_sum, n_upd, length, desync = out
        return (c, env_state, obs, action, active, eps, ret, loss_sum, n_upd, length, desync), None

    def begin(key, params, eps):
        key, k_reset, k_act = jax.random.split(key, 3)
        env_state, obs = env.reset(k_reset, env.params)
        action = drdqn.epsilon_greedy(k_act, params, obs, eps, env.num_actions)
        return key, env_state, obs, action

    v_begin = jax.vmap(begin, in_axes=(0, 0, None))

    def run_episode(carry, episode_index):
        c, desync = carry
        k = c.key.shape[0]
        eps = drdqn.epsilon_at(episode_index, cfg)
        key, env_state, obs, action = v_begin(c.key, c.params, eps)
        c = TrainCarry(
            c.params, c.target_params, c.opt_state, c.replay, key, c.global_step, c.episode
        )
        inner = (
            c,
            env_state,
            obs,
            action,
            jnp.ones((), bool),
            eps,
            jnp.zeros((k, n_types)),
            jnp.zeros((k, n_nets)),
            jnp.zeros((), jnp.int32),
            jnp.zeros((), jnp.int32),
            desync,
        )
        inner, _ = jax.lax.scan(env_step, inner, None, length=env.max_steps)
        c, _, _, _, _, _, ret, loss_sum, n_upd, length, desync = inner
        c = TrainCarry(
            c.params, c.target_params, c.opt_state, c.replay, c.key, c.global_step, c.episode + 1
        )
        metrics = {
            "return": ret,
            "loss": loss_sum / jnp.maximum(n_upd, 1),
            "updates": jnp.broadcast_to(n_upd, (k,)),
            "length": jnp.broadcast_to(length, (k,)),
            "epsilon": jnp.broadcast_to(eps, (k,)),
        }
        return (c, desync), metrics

    def train_chunk(c: TrainCarry):
        # All seeds of a group are at the same episode (the caller groups them so).
        episodes = c.episode[0] + jnp.arange(chunk_episodes)
        (c, desync), m = jax.lax.scan(run_episode, (c, jnp.zeros((), bool)), episodes)
        m = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, 1), m)  # [K, chunk, ...]
        return c, {**m, "desync": desync}

    return train_chunk


def seed_keys(seeds: Sequence[int]) -> jax.Array:
    """The keys [K, 2] that a lone run of each seed starts from (PRNGKey(seed))."""
    return jnp.stack([jax.random.PRNGKey(int(s)) for s in seeds])


def stack(trees: Sequence):
    """Single-seed pytrees -> one pytree with a leading seed axis."""
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *trees)


def select(tree, i: int):
    """Seed i of a stacked pytree."""
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def unstack(tree, num_seeds: int) -> list:
    """One pytree with a leading seed axis -> a list of single-seed pytrees."""
    return [select(tree, i) for i in range(num_seeds)]
