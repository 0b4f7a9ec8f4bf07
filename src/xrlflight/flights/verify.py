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

from xrlflight.agents import rollout
from xrlflight.envs.core import FunctionalEnv

N_GROUPS = 8  # rollouts sorted by length into equal-size groups: one compiled shape


@partial(jax.jit, static_argnames=("static", "sum_rewards"))
def _realised(params, env_params, start_states, first_actions, gamma, horizon, *, static,
              sum_rewards):
    env = FunctionalEnv.from_static(static, env_params)
    return rollout.discounted_returns(
        env, params, start_states, first_actions, gamma, horizon, sum_rewards=sum_rewards
    )


def realised_q(
    env: FunctionalEnv,
    params,
    start_states,
    first_actions,
    gamma: float,
    horizon: int,
    *,
    decomposed: bool = True,
    group_by=None,
) -> np.ndarray:
    """Realised Q [N, C] of the greedy policy after taking first_actions[i] in start_states[i].

    horizon: the most steps any rollout can need (e.g. the episode length). group_by: optional
    [N] remaining-steps bound per rollout; rollouts are then sorted by it and run in
    N_GROUPS equal-size groups, each stopping when its longest rollout ends (same results,
    less work for late starts, one compiled shape).
    """
    first_actions = jnp.asarray(first_actions, jnp.int32)
    n = first_actions.shape[0]

    def run(states, actions):
        total, alive = _realised(
            params, env.params, states, actions, gamma, horizon, static=env.static,
            sum_rewards=not decomposed,
        )
        _check_finished(alive)
        return np.asarray(total)

    if group_by is None or n <= N_GROUPS:
        return run(start_states, first_actions)
    order = np.argsort(np.asarray(group_by), kind="stable")
    size = -(-n // N_GROUPS)
    out = None
    for g in range(N_GROUPS):
        idx = order[g * size : (g + 1) * size]
        if idx.size == 0:
            break
        padded = np.concatenate([idx, np.full(size - idx.size, idx[0])])  # one shape for all
        sub_states = jax.tree_util.tree_map(lambda a, p=padded: a[p], start_states)
        total = run(sub_states, first_actions[padded])[: idx.size]
        if out is None:
            out = np.zeros((n, total.shape[-1]), np.float32)
        out[idx] = total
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


def verify_flight(agent, flight) -> FlightVerification:
    """Realised Q for every decision and action of a recorded flight.

    At the greedy action the rollout is the recorded flight itself, so those values follow
    from the flight's rewards by the backward recursion Qreal(s_t, a*) = r_t + gamma
    Qreal(s_t+1, a*), ending in the time-limit bootstrap; only the other actions are rolled out
    (from the recorded environment states).
    """
    env = flight.env
    gamma = agent.config.agent.gamma
    n, n_act = flight.n_steps, env.num_actions
    greedy = np.asarray(flight.action)
    steps = np.repeat(np.arange(n), n_act - 1)
    actions = np.array([[a for a in range(n_act) if a != g] for g in greedy]).reshape(-1)
    states = jax.tree_util.tree_map(lambda a: jnp.asarray(np.asarray(a)[steps]), flight.states)
    others = realised_q(
        env,
        agent.params,
        states,
        actions,
        gamma,
        env.max_steps,
        decomposed=agent.decomposed,
        group_by=env.max_steps - steps,
    )
    real = np.zeros((n, n_act, others.shape[-1]))
    real[steps, actions] = others
    rewards = flight.reward if agent.decomposed else flight.reward.sum(-1, keepdims=True)
    q_end = flight.q[n]
    # the bootstrap at the time limit; nothing after a true termination
    value = np.zeros(q_end.shape[-1]) if flight.terminated else q_end[q_end.sum(-1).argmax()]
    for t in range(n - 1, -1, -1):
        value = rewards[t] + gamma * value
        real[t, greedy[t]] = value
    return FlightVerification(
        predicted=flight.q[:n],
        realised=real,
        greedy=greedy,
        t_s=flight.t_s[:n],
        q_names=agent.q_names,
    )
