"""Verified explanations: predicted Q-values against what the environment then does.

For a decision in state s and an action a, the realised decomposed value of the agent's greedy
policy is measured by simulation from a copy of s: take a once, then act greedily to the end
of the episode, and add the discounted bootstrap of the agent's own Q at the time limit,
exactly as the training target treats a truncation (a true termination adds nothing):

    Qreal_c(s, a) = sum_{k=0}^{K-1} gamma^k r_c,k  +  gamma^K Q_c(s_K, a*(s_K)) [if truncated]

All rollouts of a flight (every step x every action) run at once: one compiled scan, vmapped
over the rollouts, with finished rollouts masked.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import networks
from xrlflight.envs.core import FunctionalEnv


@partial(jax.jit, static_argnames=("step_fn", "horizon", "sum_rewards"))
def _realised(params, env_params, start_states, first_actions, gamma, *, step_fn, horizon,
              sum_rewards):
    def one(state, first_action):
        def body(carry, k):
            state, action, alive, discount, total = carry
            new, obs, reward, term, trunc = step_fn(None, state, action, env_params)
            if sum_rewards:
                reward = jnp.sum(reward, keepdims=True)
            q_next = networks.q_values(params, obs)  # [A, C]
            greedy = jnp.argmax(q_next.sum(-1))
            bootstrap = jnp.where(trunc & ~term, gamma * q_next[greedy], 0.0)
            total = total + alive * discount * (reward + bootstrap)
            ended = term | trunc
            alive2 = alive * (1.0 - ended.astype(total.dtype))
            state = jax.tree_util.tree_map(lambda a, b: jnp.where(alive > 0, a, b), new, state)
            return (state, greedy, alive2, discount * gamma, total), None

        n_types = networks.q_values(params, jnp.zeros(params[0][0].shape[1])).shape[-1]
        init = (state, first_action, jnp.ones(()), jnp.ones(()), jnp.zeros(n_types))
        (_, _, alive, _, total), _ = jax.lax.scan(body, init, jnp.arange(horizon))
        return total, alive

    return jax.vmap(one)(start_states, first_actions)


def realised_q(env: FunctionalEnv, params, start_states, first_actions, gamma: float,
               horizon: int, *, decomposed: bool = True, group_by=None) -> np.ndarray:
    """Realised Q [N, C] of the greedy policy after taking first_actions[i] in start_states[i].

    horizon: the most steps any rollout can need (e.g. the episode length). group_by: optional
    [N] remaining-steps bound per rollout; rollouts are then run in a few groups, each scanned
    only as long as it needs (same results, less work for late starts).
    """
    first_actions = jnp.asarray(first_actions, jnp.int32)
    n = first_actions.shape[0]
    if group_by is None:
        total, alive = _realised(params, env.params, start_states, first_actions, gamma,
                                 step_fn=env.step, horizon=horizon, sum_rewards=not decomposed)
        _check_finished(alive)
        return np.asarray(total)
    remaining = np.asarray(group_by)
    out = np.zeros((n, networks.q_values(params, jnp.zeros(env.obs_dim)).shape[-1]), np.float32)
    edges = np.unique(np.quantile(remaining, [0, 0.25, 0.5, 0.75, 1.0]).astype(int))
    lo = -1
    for hi in edges:
        idx = np.flatnonzero((remaining > lo) & (remaining <= hi))
        lo = hi
        if idx.size == 0:
            continue
        sub_states = jax.tree_util.tree_map(lambda a, idx=idx: a[idx], start_states)
        total, alive = _realised(params, env.params, sub_states, first_actions[idx], gamma,
                                 step_fn=env.step, horizon=int(max(hi, 1)),
                                 sum_rewards=not decomposed)
        _check_finished(alive)
        out[idx] = np.asarray(total)
    return out


def _check_finished(alive) -> None:
    if np.any(np.asarray(alive) > 0):
        raise ValueError("a rollout did not reach the end of its episode within the horizon")


@dataclass(frozen=True)
class FlightVerification:
    """Predicted and realised values over a flight: arrays indexed [step, action, type]."""

    predicted: np.ndarray  # [n, A, C]
    realised: np.ndarray  # [n, A, C]
    greedy: np.ndarray  # [n]
    t_s: np.ndarray  # [n]
    q_names: tuple[str, ...]


def verify_flight(agent, flight, reference) -> FlightVerification:
    """Realised Q for every decision and action of a recorded aircraft flight."""
    from xrlflight.envs import citation
    from xrlflight.envs.references import resolve_profiles

    profile = resolve_profiles(reference)[0]
    env = citation.make_citation_env(agent.config.citation, profile)
    n, n_act = flight.n_steps, env.num_actions
    steps = np.repeat(np.arange(n), n_act)
    states = citation.CitationState(
        x=jnp.asarray(flight.x[steps], jnp.float32),
        delta_e_rad=jnp.asarray(flight.delta_e_rad[steps], jnp.float32),
        step=jnp.asarray(steps, jnp.int32),
        profile=jnp.zeros(steps.size, jnp.int32),
    )
    actions = np.tile(np.arange(n_act), n)
    real = realised_q(env, agent.params, states, actions, agent.config.agent.gamma,
                      env.max_steps, decomposed=agent.decomposed, group_by=env.max_steps - steps)
    predicted = flight.q[:n]
    return FlightVerification(
        predicted=predicted, realised=real.reshape(n, n_act, -1),
        greedy=np.asarray(flight.action), t_s=flight.t_s[:n], q_names=agent.q_names,
    )
