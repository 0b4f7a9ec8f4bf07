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

N_GROUPS = 8  # rollouts sorted by length into equal-size groups: one compiled shape


@partial(jax.jit, static_argnames=("step_fn", "sum_rewards"))
def _realised(
    params, env_params, start_states, first_actions, gamma, horizon, *, step_fn, sum_rewards
):
    # The environment step is vmapped; the networks see the whole batch of rollouts at once
    # (one [N, obs] matrix product per layer, not N small ones). The loop runs until every
    # rollout has ended (or `horizon` steps), so a batch of short rollouts stops early.
    batched_step = jax.vmap(step_fn, in_axes=(None, 0, 0, None))
    n = first_actions.shape[0]
    n_types = networks.q_values(params, jnp.zeros((1, params[0][0].shape[1]))).shape[-1]

    def body(carry):
        k, states, actions, alive, discount, total = carry
        new, obs, reward, term, trunc = batched_step(None, states, actions, env_params)
        if sum_rewards:
            reward = jnp.sum(reward, axis=-1, keepdims=True)
        q_next = networks.q_values(params, obs)  # [N, A, C]
        greedy = jnp.argmax(q_next.sum(-1), axis=-1)
        q_greedy = jnp.take_along_axis(q_next, greedy[:, None, None], axis=1)[:, 0]
        bootstrap = jnp.where((trunc & ~term)[:, None], gamma * q_greedy, 0.0)
        total = total + (alive * discount)[:, None] * (reward + bootstrap)
        ended = (term | trunc).astype(total.dtype)
        keep = alive > 0
        states = jax.tree_util.tree_map(
            lambda a, b: jnp.where(keep.reshape(keep.shape + (1,) * (a.ndim - 1)), a, b),
            new,
            states,
        )
        return k + 1, states, greedy, alive * (1.0 - ended), discount * gamma, total

    def running(carry):
        return (carry[0] < horizon) & jnp.any(carry[3] > 0)

    init = (
        jnp.zeros((), jnp.int32),
        start_states,
        first_actions,
        jnp.ones(n),
        jnp.ones(()),
        jnp.zeros((n, n_types)),
    )
    _, _, _, alive, _, total = jax.lax.while_loop(running, body, init)
    return total, alive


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
            params,
            env.params,
            states,
            actions,
            gamma,
            horizon,
            step_fn=env.step,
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


def verify_flight(agent, flight, reference) -> FlightVerification:
    """Realised Q for every decision and action of a recorded aircraft flight.

    At the greedy action the rollout is the recorded flight itself, so those values follow
    from the flight's rewards by the backward recursion Qreal(s_t, a*) = r_t + gamma
    Qreal(s_t+1, a*), ending in the time-limit bootstrap; only the other actions are rolled out.
    """
    from xrlflight.envs import citation
    from xrlflight.envs.references import resolve_profiles

    profile = resolve_profiles(reference)[0]
    env = citation.make_citation_env(agent.config.citation, profile)
    gamma = agent.config.agent.gamma
    n, n_act = flight.n_steps, env.num_actions
    greedy = np.asarray(flight.action)
    steps = np.repeat(np.arange(n), n_act - 1)
    actions = np.array([[a for a in range(n_act) if a != g] for g in greedy]).reshape(-1)
    states = citation.CitationState(
        x=jnp.asarray(flight.x[steps], jnp.float32),
        delta_e_rad=jnp.asarray(flight.delta_e_rad[steps], jnp.float32),
        step=jnp.asarray(steps, jnp.int32),
        profile=jnp.zeros(steps.size, jnp.int32),
    )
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
    value = q_end[q_end.sum(-1).argmax()]  # bootstrap at the time limit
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
