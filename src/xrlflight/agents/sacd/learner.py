"""SAC-D's learning for the compiled trainer: one seed's init, acting, replay write and update.

The generic loop (`xrlflight.agents.trainer`) runs episodes, masks seeds and calls
`sync_target` every `target_update_steps` (1 in the presets: Polyak averaging every step).
The behaviour policy samples the actor; with probability epsilon (the agent table's
schedule; 0 in the presets) it takes a uniform random command instead. The replay stores the
physical action vectors.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from xrlflight.agents import replay
from xrlflight.agents.agent import Learner, TrainCarry
from xrlflight.agents.sacd import algorithm
from xrlflight.envs.core import FunctionalEnv

EXTRA_METRICS = ("loss_entropy", "actor_loss", "alpha", "policy_entropy")


def check(env_spec, cfg) -> None:
    """ValueError naming the setting where SAC-D cannot train this configuration."""
    if env_spec.continuous_action is None:
        raise ValueError(
            f"agent.method sacd needs an environment with a continuous action; {env_spec.name} "
            "has discrete actions only (the pitch task: give env_config.elevator_command = "
            "\"rate\")"
        )
    if cfg.n_step != 1:
        raise ValueError(f"agent.n_step: sacd learns one-step targets, got {cfg.n_step}")
    if cfg.manoeuvres.enabled:
        raise ValueError("agent.manoeuvres: manoeuvre heads ride on drDQN, not on sacd")


def make_learner(env: FunctionalEnv, cfg) -> Learner:
    """SAC-D for `env` (its spec's continuous action) with the agent table `cfg`."""
    check(env.spec, cfg)
    space = env.spec.continuous_action
    d = space.dim
    optimizers = algorithm.make_optimizers(cfg)
    n_types = env.num_rewards
    tau = cfg.sacd.tau

    def init(key: jax.Array) -> TrainCarry:
        k_params, k_run = jax.random.split(key)
        params = algorithm.init_params(k_params, cfg, env.obs_dim, d, n_types,
                                       env.spec.reward_ranges, space.low, space.high)
        return TrainCarry(
            params=params,
            target_params=jax.tree_util.tree_map(jnp.copy, params["critic"]),
            opt_state=optimizers.init(params),
            replay=replay.init_replay(cfg.buffer_size, env.obs_dim, n_types, action_dim=d),
            key=k_run,
            global_step=jnp.zeros((), jnp.int32),
            episode=jnp.zeros((), jnp.int32),
        )

    def act(k_act, params, obs, eps, hold_action, hold_left):
        k_pi, k_explore, k_uniform = jax.random.split(k_act, 3)
        a, _ = algorithm.sample(k_pi, params, obs, cfg)
        uniform = jax.random.uniform(k_uniform, (d,), minval=-1.0, maxval=1.0)
        a = jnp.where(jax.random.uniform(k_explore) < eps, uniform, a)
        return algorithm.to_physical(a, params), hold_left, None

    def remember(buf, obs, action, reward, obs2, next_action, term, mask, episode_end,
                 hold_left, info, next_info):
        return replay.add(buf, obs, action, reward, obs2, next_action, term, mask=mask,
                          episode_end=episode_end)

    def update(params, target_params, opt_state, m_params, m_opt, buf, k_sample):
        k_batch, k_update = jax.random.split(k_sample)
        batch = replay.sample(buf, k_batch, cfg.batch_size)
        params, opt_state, loss, extra = algorithm.update(
            params, target_params, opt_state, batch, k_update, cfg, optimizers)
        return params, opt_state, m_params, m_opt, {"loss": loss, "extra": extra}

    return Learner(
        init=init, act=act, remember=remember, update=update,
        loss_sizes={"loss": n_types, "extra": len(EXTRA_METRICS)},
        optimizer=optimizers,
        sync_target=lambda params, target: algorithm.polyak(params, target, tau),
        target_of=lambda params: jax.tree_util.tree_map(jnp.copy, params["critic"]),
    )
