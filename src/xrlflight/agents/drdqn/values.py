"""drDQN behind the agent seam: its decomposed Q-values, greedy policy and file layout.

The networks (`agents/networks.py`, one stacked ensemble) give Q_c(s, a) for every action at
once, so the candidates of `q` are the discrete actions and given candidates are picked out
of them; the greedy action is argmax_a sum_c Q_c(s, a), ties to the lowest index.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from xrlflight.agents import networks
from xrlflight.agents.agent import Agent, AgentKind, AgentType
from xrlflight.agents.drdqn import algorithm, learner, manoeuvres


def q(params, obs, actions=None) -> jax.Array:
    """[..., candidates, C]: every action (None) or the given action indices [..., K]."""
    every = networks.q_values(params, obs)
    if actions is None:
        return every
    return jnp.take_along_axis(every, jnp.asarray(actions)[..., None], axis=-2)


def file_obs_dim(arrays: dict) -> int | None:
    """The observation size of the first layer stored in an agent file ([C, obs, out])."""
    first = arrays.get(jax.tree_util.keystr((jax.tree_util.SequenceKey(0),) * 2))
    return None if first is None or first.ndim != 3 else int(first.shape[1])


def q_names(cfg: algorithm.AgentConfig, reward_names) -> tuple[str, ...]:
    """The reward types, or ("total",) for an agent that learns their sum."""
    return tuple(reward_names) if cfg.decomposed else ("total",)


def manoeuvre_gaps(mcfg, steps, dt_s, m_params, params, obs, num_actions, num_types,
                   commands=None):
    """[..., ensemble, horizons, actions, C]: every action held (drdqn/manoeuvres.py)."""
    return manoeuvres.plan_gaps(mcfg, steps, dt_s, m_params, params, obs, num_actions,
                                num_types)


KIND = AgentKind(name="drdqn", q=q, act=algorithm.greedy_action, obs_dim=networks.obs_dim)
TYPE = AgentType(
    name="drdqn", kind=KIND, make_learner=learner.make_learner,
    template=algorithm.init_params, file_obs_dim=file_obs_dim, q_names=q_names,
    q_signs=algorithm.head_signs, manoeuvre_template=manoeuvres.init_params,
    manoeuvre_gaps=manoeuvre_gaps,
)


def agent(params) -> Agent:
    """drDQN's parameters as an Agent (for callers that hold bare parameters)."""
    return Agent(kind=KIND, params=params)
