"""SAC-D's learning for the compiled trainer: one seed's init, acting, replay write and update.

The generic loop (`xrlflight.agents.trainer`) runs episodes, masks seeds and calls
`sync_target` every `target_update_steps` (1 in the presets: Polyak averaging every step).
The behaviour policy samples the actor; with probability epsilon (the agent table's
schedule; 0 in the presets) it takes a uniform random command instead. The replay stores the
physical action vectors.

With manoeuvre heads (`agent.manoeuvres`, agents/sacd/manoeuvres.py) the policy is frozen (the
init agent's): the behaviour is its deterministic command with held commands started at
random, the replay also keeps each row's commitment, the critics' V(s) of the policy and
whether the row followed the plan, and only the heads learn.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from xrlflight.agents import replay
from xrlflight.agents.agent import Learner, TrainCarry
from xrlflight.agents.drdqn.manoeuvres import horizon_steps, make_optimizer
from xrlflight.agents.sacd import algorithm
from xrlflight.agents.sacd import manoeuvres as heads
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
    if cfg.manoeuvres.enabled:
        heads.check(cfg.manoeuvres)
        horizon_steps(cfg.manoeuvres, env_spec.dt_s)  # whole steps


def policy_value(params, obs):
    """(the deterministic command, normalised [..., d]; V_c(obs) [..., C] of the critic twin
    with the lower total at it, in the critics' units)."""
    u = algorithm.mean_action(params, obs)
    q = algorithm.lower_total(algorithm.critic_values(params["critic"], params["signs"], obs, u))
    return u, q[..., :-1]


def make_learner(env: FunctionalEnv, cfg) -> Learner:
    """SAC-D for `env` (its spec's continuous action) with the agent table `cfg`."""
    check(env.spec, cfg)
    space = env.spec.continuous_action
    d = space.dim
    optimizers = algorithm.make_optimizers(cfg)
    n_types = env.num_rewards
    tau = cfg.sacd.tau
    mcfg = cfg.manoeuvres
    use_m = mcfg.enabled
    m_steps = horizon_steps(mcfg, env.spec.dt_s)
    dt_s = float(env.spec.dt_s or 1.0)
    longest = max(m_steps, default=1)
    m_optimizer = make_optimizer(mcfg) if use_m else None

    def init(key: jax.Array) -> TrainCarry:
        k_params, k_run = jax.random.split(key)
        params = algorithm.init_params(k_params, cfg, env.obs_dim, d, n_types,
                                       env.spec.reward_ranges, space.low, space.high)
        m_params = m_opt = None
        if use_m:
            m_params = heads.init_params(jax.random.fold_in(k_params, 1), mcfg, env.obs_dim,
                                         d, n_types)
            m_opt = m_optimizer.init(m_params)
        return TrainCarry(
            params=params,
            target_params=jax.tree_util.tree_map(jnp.copy, params["critic"]),
            opt_state=optimizers.init(params),
            replay=replay.init_replay(cfg.buffer_size, env.obs_dim, n_types, action_dim=d,
                                      holds=use_m, values=use_m,
                                      greedy=use_m and mcfg.plan_heads),
            key=k_run,
            global_step=jnp.zeros((), jnp.int32),
            episode=jnp.zeros((), jnp.int32),
            manoeuvre_params=m_params,
            manoeuvre_opt_state=m_opt,
        )

    def act(k_act, params, obs, eps, hold_action, hold_left):
        if use_m:  # the frozen policy's command, or a held one
            u, value = policy_value(params, obs)
            command = algorithm.to_physical(u, params)
            action, left, free = heads.behaviour(
                k_act, command, hold_action, hold_left, mcfg, longest, params["action_low"],
                params["action_high"])
            if "reward_scale" in params:
                value = value / params["reward_scale"]
            return action, left, (value, free)
        k_pi, k_explore, k_uniform = jax.random.split(k_act, 3)
        a, _ = algorithm.sample(k_pi, params, obs, cfg)
        uniform = jax.random.uniform(k_uniform, (d,), minval=-1.0, maxval=1.0)
        a = jnp.where(jax.random.uniform(k_explore) < eps, uniform, a)
        return algorithm.to_physical(a, params), hold_left, None

    def remember(buf, obs, action, reward, obs2, next_action, term, mask, episode_end,
                 hold_left, info, next_info):
        if not use_m:
            return replay.add(buf, obs, action, reward, obs2, next_action, term, mask=mask,
                              episode_end=episode_end)
        return replay.add(buf, obs, action, reward, obs2, next_action, term, mask=mask,
                          episode_end=episode_end, hold_left=hold_left,
                          values=(info[0], next_info[0]),
                          greedy=info[1] if mcfg.plan_heads else None)

    def update(params, target_params, opt_state, m_params, m_opt, buf, k_sample):
        if use_m:  # the policy and its critics stay as they are
            held, plan = heads.sample_batch(
                buf, k_sample, mcfg, m_steps, cfg.gamma, dt_s,
                lambda a: algorithm.to_normalised(a, params))
            m_params, m_opt, m_loss, m_valid = heads.update(m_params, m_opt, held, plan,
                                                            m_optimizer, n_types)
            extra = jnp.zeros(len(EXTRA_METRICS)).at[2].set(jnp.exp(params["log_alpha"]))
            return params, opt_state, m_params, m_opt, {
                "loss": jnp.zeros(n_types), "extra": extra, "manoeuvre_loss": m_loss,
                "manoeuvre_valid": m_valid}
        k_batch, k_update = jax.random.split(k_sample)
        batch = replay.sample(buf, k_batch, cfg.batch_size, cfg.n_step, cfg.gamma)
        params, opt_state, loss, extra = algorithm.update(
            params, target_params, opt_state, batch, k_update, cfg, optimizers)
        return params, opt_state, m_params, m_opt, {"loss": loss, "extra": extra}

    return Learner(
        init=init, act=act, remember=remember, update=update,
        loss_sizes={"loss": n_types, "extra": len(EXTRA_METRICS),
                    **({"manoeuvre_loss": len(m_steps), "manoeuvre_valid": len(m_steps)}
                       if use_m else {})},
        optimizer=optimizers, manoeuvre_optimizer=m_optimizer,
        sync_target=lambda params, target: algorithm.polyak(params, target, tau),
        target_of=lambda params: jax.tree_util.tree_map(jnp.copy, params["critic"]),
    )
