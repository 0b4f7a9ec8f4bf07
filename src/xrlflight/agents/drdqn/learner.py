"""drDQN's learning for the compiled trainer: one seed's init, acting, replay write and update.

The generic loop (`xrlflight.agents.trainer`) runs episodes, masks seeds and syncs targets;
what is drDQN's (epsilon-greedy on the summed Q, the manoeuvre heads' holds, the TD update of
`algorithm.py`) is here, behind `agents.agent.Learner`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from xrlflight.agents import networks, replay
from xrlflight.agents.agent import Learner, TrainCarry
from xrlflight.agents.drdqn import algorithm, manoeuvres
from xrlflight.envs.core import FunctionalEnv


def make_learner(env: FunctionalEnv, cfg: algorithm.AgentConfig) -> Learner:
    """drDQN (and DQN, drDSARSA, DSARSA by `cfg.method`) with its manoeuvre heads, for `env`."""
    if not env.spec.discrete:
        raise ValueError(
            f"{cfg.method} needs a discrete action space, and {env.spec.name} has continuous "
            "actions only: give it discrete actions (a wrapper) or train a continuous agent type")
    optimizer = algorithm.make_optimizer(cfg)
    n_types = env.num_rewards
    n_nets = algorithm.num_nets(cfg, n_types)
    mcfg = cfg.manoeuvres
    use_m = mcfg.enabled
    if use_m and not cfg.decomposed:
        raise ValueError("manoeuvre heads need a decomposed agent (drdqn or drdsarsa)")
    m_steps = manoeuvres.horizon_steps(mcfg, env.spec.dt_s)
    dt_s = float(env.spec.dt_s or 1.0)
    longest = max(m_steps, default=1)
    m_optimizer = manoeuvres.make_optimizer(mcfg) if use_m else None
    frozen = use_m and mcfg.freeze_policy

    def init(key: jax.Array) -> TrainCarry:
        k_params, k_run = jax.random.split(key)
        params = algorithm.init_params(
            k_params, cfg, env.obs_dim, env.num_actions, n_types, env.spec.reward_ranges
        )
        m_params = m_opt = None
        if use_m:
            m_params = manoeuvres.init_params(
                jax.random.fold_in(k_params, 1), mcfg, env.obs_dim, env.num_actions, n_types
            )
            m_opt = m_optimizer.init(m_params)
        return TrainCarry(
            params=params,
            target_params=jax.tree_util.tree_map(jnp.copy, params),
            opt_state=optimizer.init(params),
            replay=replay.init_replay(cfg.buffer_size, env.obs_dim, n_types, holds=use_m,
                                      values=frozen, greedy=use_m and mcfg.plan_heads),
            key=k_run,
            global_step=jnp.zeros((), jnp.int32),
            episode=jnp.zeros((), jnp.int32),
            manoeuvre_params=m_params,
            manoeuvre_opt_state=m_opt,
        )

    def act(k_act, params, obs, eps, hold_action, hold_left):
        """The behaviour policy: epsilon-greedy, and held manoeuvres where the agent learns
        their values (the extra key is folded off, so an agent without them draws as
        before). Returns (action, hold_left, (V(obs) of a frozen policy or None, whether the
        action is the greedy one) or None)."""
        if not use_m:
            action = algorithm.epsilon_greedy(k_act, params, obs, eps, env.num_actions)
            return action, hold_left, None
        q = networks.q_values(params, obs)
        action = algorithm.epsilon_greedy_q(k_act, q, eps, env.num_actions)
        action, _, left = manoeuvres.behaviour(
            jax.random.fold_in(k_act, 1), action, hold_action, hold_left, mcfg, longest,
            env.num_actions,
        )
        best = jnp.argmax(q.sum(-1))
        value = jnp.take_along_axis(q, best[None, None], axis=0)[0]
        return action, left, (value if frozen else None, action == best)

    def remember(buf, obs, action, reward, obs2, next_action, term, mask, episode_end,
                 hold_left, info, next_info):
        return replay.add(
            buf, obs, action, algorithm.agent_reward(reward, cfg), obs2, next_action, term,
            mask=mask, episode_end=episode_end, hold_left=hold_left if use_m else None,
            values=(info[0], next_info[0]) if frozen else None,
            greedy=info[1] if use_m and mcfg.plan_heads else None,
        )

    def update(params, target_params, opt_state, m_params, m_opt, buf, k_sample):
        if frozen:  # the policy's heads stay as they are
            new_params, new_opt, loss = params, opt_state, jnp.zeros(n_nets)
        else:
            batch = replay.sample(buf, k_sample, cfg.batch_size, cfg.n_step, cfg.gamma)
            new_params, new_opt, loss = algorithm.update(
                params, target_params, opt_state, batch, cfg, optimizer
            )
        new_m, new_m_opt = m_params, m_opt
        m_loss = m_valid = jnp.zeros(len(m_steps))
        if use_m:
            batch = manoeuvres.sample_targets(
                buf, jax.random.fold_in(k_sample, 1), target_params, mcfg, m_steps, cfg.gamma,
                dt_s, env.num_actions,
            )
            new_m, new_m_opt, m_loss, m_valid = manoeuvres.update(
                m_params, m_opt, batch, m_optimizer,
                manoeuvres.num_outputs(mcfg, env.num_actions), n_types,
            )
        losses = {"loss": loss, "manoeuvre_loss": m_loss, "manoeuvre_valid": m_valid}
        return new_params, new_opt, new_m, new_m_opt, losses

    n_m = len(m_steps) if use_m else 0
    return Learner(
        init=init, act=act, remember=remember, update=update,
        loss_sizes={"loss": n_nets, "manoeuvre_loss": n_m, "manoeuvre_valid": n_m},
        optimizer=optimizer, manoeuvre_optimizer=m_optimizer,
    )
