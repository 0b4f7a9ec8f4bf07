"""SAC-D behind the agent seam: its decomposed values of candidate commands, its policy, its
file layout.

`q(params, obs, actions)` gives the reward types' values [..., K, C] of action vectors
[..., K, action_dim] (physical units, the spec's), each candidate's from the twin whose total
is the lower there (the estimate the actor is trained on). The entropy critic is the
policy's own bonus, not a reward type, and is left out; values learned on scaled rewards
(`sacd.reward_scale`) are divided back into the task's units. `actions=None` asks for the default
candidates, four in this order:

    0  the actor's command (its deterministic action, `act`)
    1  the low bound of every action dimension   (the rate task: -limit, full rate down)
    2  the middle of the bounds, "hold"            0 deg/s: the elevator held
    3  the high bound                              +limit: full rate up

so that on the pitch task's rate command candidates 1-3 are the discrete task's three
increments (-0.1, 0, +0.1 deg per step at the default 2 deg/s limit) and an explanation
compares the actor's command with them as drDQN's compares its actions.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from xrlflight.agents.agent import Agent, AgentKind, AgentType
from xrlflight.agents.sacd import algorithm, learner
from xrlflight.agents.sacd import manoeuvres as heads

CANDIDATE_NAMES = ("command", "low", "hold", "high")


def candidates(params, obs) -> jax.Array:
    """The default candidates [..., 4, d] of the module doc (physical units)."""
    command = act(params, obs)  # [..., d]
    low, high = params["action_low"], params["action_high"]
    fixed = jnp.stack([low, 0.5 * (low + high), high])  # [3, d]
    fixed = jnp.broadcast_to(fixed, (*command.shape[:-1], *fixed.shape))
    return jnp.concatenate([command[..., None, :], fixed], axis=-2)


def q(params, obs, actions=None) -> jax.Array:
    """[..., candidates, C]: the default candidates (None) or the given vectors [..., K, d]."""
    actions = candidates(params, obs) if actions is None else jnp.asarray(actions)
    obs_k = jnp.broadcast_to(obs[..., None, :], (*actions.shape[:-1], obs.shape[-1]))
    a = algorithm.to_normalised(actions, params)
    values = algorithm.lower_total(
        algorithm.critic_values(params["critic"], params["signs"], obs_k, a))
    if "reward_scale" in params:
        return values[..., :-1] / params["reward_scale"]
    return values[..., :-1]


def act(params, obs) -> jax.Array:
    """The deterministic command [..., d]: the actor's mean, squashed, in physical units."""
    return algorithm.to_physical(algorithm.mean_action(params, obs), params)


def obs_dim(params) -> int:
    return int(params["actor"][0][0].shape[1])


def file_obs_dim(arrays: dict) -> int | None:
    """The observation size of the actor's first layer in an agent file ([1, obs, out])."""
    key = jax.tree_util.keystr((jax.tree_util.DictKey("actor"), jax.tree_util.SequenceKey(0),
                                jax.tree_util.SequenceKey(0)))
    first = arrays.get(key)
    return None if first is None or first.ndim != 3 else int(first.shape[1])


def q_signs(cfg, reward_ranges) -> tuple[float, ...]:
    return tuple(-1.0 if hi <= 0 else (1.0 if lo >= 0 else 0.0) for lo, hi in reward_ranges)


def action_size(spec) -> int:
    if spec.continuous_action is None:
        raise ValueError(f"a sacd agent flies a continuous action; {spec.name} has none")
    return spec.continuous_action.dim


def manoeuvre_gaps(mcfg, steps, dt_s, m_params, params, obs, num_actions, num_types,
                   commands=None):
    """[..., ensemble, horizons, K, C]: each command of `commands` [..., K, d] (physical)
    held (sacd/manoeuvres.py), against the plan."""
    if commands is None:
        raise ValueError("a continuous agent's manoeuvre values need the held commands")
    plan_u, value = learner.policy_value(params, obs)
    if "reward_scale" in params:
        value = value / params["reward_scale"]
    held = algorithm.to_normalised(jnp.asarray(commands), params)
    return heads.plan_gaps(mcfg, steps, dt_s, m_params, value, obs, plan_u, held, num_types)


KIND = AgentKind(name="sacd", q=q, act=act, obs_dim=obs_dim, continuous=True,
                 candidates=candidates, candidate_names=CANDIDATE_NAMES)
TYPE = AgentType(
    name="sacd", kind=KIND, make_learner=learner.make_learner,
    template=algorithm.init_params, file_obs_dim=file_obs_dim,
    q_names=lambda cfg, reward_names: tuple(reward_names), q_signs=q_signs,
    action_size=action_size, extra_metrics=lambda cfg: learner.EXTRA_METRICS,
    manoeuvre_template=heads.init_params, manoeuvre_gaps=manoeuvre_gaps,
)


def agent(params) -> Agent:
    return Agent(kind=KIND, params=params)
