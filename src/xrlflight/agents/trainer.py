"""The compiled training loop for functional environments (PureJaxRL style).

`make_trainer(env, cfg)` returns pure functions: `init(key) -> TrainCarry` and
`train_chunk(carry, first_episode) -> (carry, metrics)`, which runs `chunk_episodes` whole
episodes (acting, replay, sampling, updates, target syncs, epsilon per episode) inside one
`lax.scan`. The host calls it repeatedly, carrying the state between chunks, so that
checkpoints, logs and progress happen between chunks without leaving compiled code for a step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from xrlflight.agents import drdqn, replay
from xrlflight.envs.core import FunctionalEnv


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TrainCarry:
    """Everything needed to continue training exactly (checkpointed as is)."""

    params: Any
    target_params: Any
    opt_state: Any
    replay: replay.Replay
    key: jax.Array
    global_step: jax.Array  # int32 environment steps so far
    episode: jax.Array  # int32 episodes completed


@dataclass(frozen=True)
class Trainer:
    env: FunctionalEnv
    cfg: drdqn.AgentConfig
    chunk_episodes: int
    init: Callable[[jax.Array], TrainCarry]
    train_chunk: Callable[[TrainCarry], tuple[TrainCarry, dict]]
    optimizer: Any


def make_trainer(env: FunctionalEnv, cfg: drdqn.AgentConfig, chunk_episodes: int = 10) -> Trainer:
    optimizer = drdqn.make_optimizer(cfg)
    n_types = env.num_rewards
    n_nets = drdqn.num_nets(cfg, n_types)

    def init(key: jax.Array) -> TrainCarry:
        k_params, k_run = jax.random.split(key)
        params = drdqn.init_params(k_params, cfg, env.obs_dim, env.num_actions, n_types)
        return TrainCarry(
            params=params,
            target_params=jax.tree_util.tree_map(jnp.copy, params),
            opt_state=optimizer.init(params),
            replay=replay.init_replay(cfg.buffer_size, env.obs_dim, n_types),
            key=k_run,
            global_step=jnp.zeros((), jnp.int32),
            episode=jnp.zeros((), jnp.int32),
        )

    def learn(c: TrainCarry, k_sample):
        """One update from a fresh minibatch, then a target sync when the step count says."""
        batch = replay.sample(c.replay, k_sample, cfg.batch_size)
        params, opt_state, loss = drdqn.update(
            c.params, c.target_params, c.opt_state, batch, cfg, optimizer
        )
        return params, opt_state, loss

    def env_step(inner, _):
        c, env_state, obs, action, active, eps, ret, loss_sum, n_upd, length = inner

        def live(args):
            c, env_state, obs, action, ret, loss_sum, n_upd, length = args
            key, k_env, k_act, k_sample = jax.random.split(c.key, 4)
            env_state2, obs2, reward, term, trunc = env.step(k_env, env_state, action, env.params)
            next_action = drdqn.epsilon_greedy(k_act, c.params, obs2, eps, env.num_actions)
            buf = replay.add(
                c.replay, obs, action, drdqn.agent_reward(reward, cfg), obs2, next_action, term
            )
            step = c.global_step + 1
            c = TrainCarry(c.params, c.target_params, c.opt_state, buf, key, step, c.episode)
            do_update = (buf.size >= cfg.learning_starts) & (step % cfg.train_every_steps == 0)
            params, opt_state, loss = jax.lax.cond(
                do_update,
                lambda c: learn(c, k_sample),
                lambda c: (c.params, c.opt_state, jnp.zeros(n_nets)),
                c,
            )
            sync = step % cfg.target_update_steps == 0
            target = jax.tree_util.tree_map(
                lambda t, p: jnp.where(sync, p, t), c.target_params, params
            )
            c = TrainCarry(params, target, opt_state, buf, key, step, c.episode)
            done = term | trunc
            return (
                c,
                env_state2,
                obs2,
                next_action,
                ~done,
                ret + reward,
                loss_sum + loss,
                n_upd + do_update,
                length + 1,
            )

        def idle(args):
            c, env_state, obs, action, ret, loss_sum, n_upd, length = args
            return c, env_state, obs, action, jnp.zeros((), bool), ret, loss_sum, n_upd, length

        out = jax.lax.cond(
            active, live, idle, (c, env_state, obs, action, ret, loss_sum, n_upd, length)
        )
        c, env_state, obs, action, active, ret, loss_sum, n_upd, length = out
        return (c, env_state, obs, action, active, eps, ret, loss_sum, n_upd, length), None

    def run_episode(c: TrainCarry, episode_index):
        eps = drdqn.epsilon_at(episode_index, cfg)
        key, k_reset, k_act = jax.random.split(c.key, 3)
        env_state, obs = env.reset(k_reset, env.params)
        action = drdqn.epsilon_greedy(k_act, c.params, obs, eps, env.num_actions)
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
            jnp.zeros(n_types),
            jnp.zeros(n_nets),
            jnp.zeros((), jnp.int32),
            jnp.zeros((), jnp.int32),
        )
        inner, _ = jax.lax.scan(env_step, inner, None, length=env.max_steps)
        c, _, _, _, _, _, ret, loss_sum, n_upd, length = inner
        c = TrainCarry(
            c.params, c.target_params, c.opt_state, c.replay, c.key, c.global_step, c.episode + 1
        )
        metrics = {
            "return": ret,
            "loss": loss_sum / jnp.maximum(n_upd, 1),
            "updates": n_upd,
            "length": length,
            "epsilon": eps,
        }
        return c, metrics

    def train_chunk(c: TrainCarry) -> tuple[TrainCarry, dict]:
        episodes = c.episode + jnp.arange(chunk_episodes)
        return jax.lax.scan(run_episode, c, episodes)

    return Trainer(
        env=env,
        cfg=cfg,
        chunk_episodes=chunk_episodes,
        init=init,
        train_chunk=jax.jit(train_chunk, donate_argnums=0),
        optimizer=optimizer,
    )
