"""The one rollout: an agent (`agents/agent.py`) acting in a functional environment, batched.

Every consumer flies through here: a recorded flight (`rollout`, one start), the CliffWorld
evaluator (`rollout` from many starts), a classical controller (`rollout_policy`: any `Policy`
with a memory of its own, e.g. the PID baseline of `xrlflight.controllers.pid`) and
verification (`discounted_returns`, many starts, each taking a given first action and then
acting greedily). `rollout` is `rollout_policy` with the agent as the policy
(`agent_policy`): its memory is the decomposed values `agent.q(obs)` of the observation it
holds. The agent is an `Agent` (bare parameters are read as drDQN's). Both run `_scan` (one
loop, whose `_advance` is one batched step with finished rollouts frozen); the agent's
actions come from `choose`:

- greedy: argmax_a sum_c Q_c(s, a), ties to the lowest index;
- epsilon-greedy: with probability epsilon a uniform random action (needs `key`);
- a given action sequence `actions [N, T]` (acting greedily after it runs out);
- `first_actions [N]` overrides the first action of any of them.

An agent of a continuous action space (`AgentKind.continuous`) flies its own policy,
`agent.act(obs)` (action vectors [N, action_dim]), with the same given actions ([N, T, d])
and first actions ([N, d]); its memory is then the values of its default candidates.

Arrays carry a leading rollout axis N. A batch of one steps the environment unbatched, so a
lone flight is computed exactly as the Gymnasium environment computes it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from xrlflight.agents import types
from xrlflight.agents.agent import Agent
from xrlflight.envs.core import FunctionalEnv


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Trajectory:
    """A recorded batch of rollouts over T steps (T + 1 states).

    states: the environment state pytree [N, T + 1, ...]; obs [N, T + 1, obs_dim];
    q [N, T + 1, A, C] the Q-values at each state (None for a policy without them);
    action, reward, terminated, truncated [N, T (, C)]; alive [N, T]: step k was taken (the
    episode had not ended before it); memory: a `Policy`'s memory at each state, leaves
    [N, T + 1, ...] (None for the agent, whose memory is `q`).
    """

    states: Any
    obs: jax.Array
    q: jax.Array | None
    action: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    alive: jax.Array
    memory: Any = None


@dataclass(frozen=True)
class Policy:
    """A policy with a memory of its own, as two pure batched functions:

    act(memory, obs [N, obs_dim], k) -> (actions int32 [N], memory): the decision at step k;
    observe(memory, obs [N, obs_dim]) -> memory: after the step, given the observation
    reached (a rollout that has ended keeps the memory it had before the step).

    Build it inside the compiled function that flies it, closing over traced parameters.
    """

    act: Callable[[Any, jax.Array, jax.Array], tuple[jax.Array, Any]]
    observe: Callable[[Any, jax.Array], Any]


def _batched_step(env: FunctionalEnv, n: int):
    if n == 1:

        def step_one(states, actions):
            squeeze = lambda x: x[0]  # noqa: E731
            out = env.step(None, jax.tree_util.tree_map(squeeze, states), actions[0], env.params)
            return jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], out)

        return step_one
    v = jax.vmap(env.step, in_axes=(None, 0, 0, None))
    return lambda states, actions: v(None, states, actions, env.params)


def _mask(alive, new, old):
    return jax.tree_util.tree_map(
        lambda a, b: jnp.where(alive.reshape(alive.shape + (1,) * (a.ndim - 1)), a, b), new, old
    )


def choose(q, k, *, actions=None, first_actions=None, epsilon=0.0, key=None):
    """The actions [N] at step k from the Q-values q [N, A, C] (see the module doc)."""
    action = jnp.argmax(q.sum(-1), axis=-1)
    if key is not None:
        k_explore, k_random = jax.random.split(jax.random.fold_in(key, k))
        n, n_act = q.shape[0], q.shape[1]
        explore = jax.random.uniform(k_explore, (n,)) < epsilon
        action = jnp.where(explore, jax.random.randint(k_random, (n,), 0, n_act), action)
    if actions is not None:
        given = actions[:, jnp.minimum(k, actions.shape[1] - 1)]
        action = jnp.where(k < actions.shape[1], given, action)
    if first_actions is not None:
        action = jnp.where(k == 0, first_actions, action)
    return action.astype(jnp.int32)


def _advance(step, states, obs, actions, alive):
    """One batched step; finished rollouts keep their state and observation. Also returns the
    new observations unmasked (what a policy observes)."""
    new, obs2, reward, term, trunc = step(states, actions)
    return _mask(alive, new, states), _mask(alive, obs2, obs), obs2, reward, term, trunc


def rollout_policy(
    env: FunctionalEnv, policy: Policy, memory, states, obs, num_steps: int
) -> Trajectory:
    """Fly N rollouts of `policy` for `num_steps` steps from `states` / `obs` [N, ...] and its
    `memory` (leaves [N, ...]), recording all; `Trajectory.memory` holds the memory at each
    state, `Trajectory.q` is None. Compile it inside a jitted caller (see `rollout`)."""
    traj, rec_memory = _scan(env, policy, memory, states, obs, num_steps)
    return Trajectory(**{**traj, "q": None, "memory": rec_memory})


def _scan(env: FunctionalEnv, policy: Policy, memory, states, obs, num_steps: int):
    """The loop of every rollout: (Trajectory fields but q and memory, recorded memory)."""
    n = obs.shape[0]
    step = _batched_step(env, n)

    def body(carry, k):
        states, obs, memory, alive = carry
        a, acted = policy.act(memory, obs, k)
        states2, obs2, seen, reward, term, trunc = _advance(step, states, obs, a, alive)
        memory2 = _mask(alive, policy.observe(acted, seen), memory)
        record = (states, obs, memory, a, reward, term, trunc, alive)
        return (states2, obs2, memory2, alive & ~(term | trunc)), record

    init = (states, obs, memory, jnp.ones(n, bool))
    (last, last_obs, last_memory, _), rec = jax.lax.scan(body, init, jnp.arange(num_steps))
    rec_states, rec_obs, rec_memory, a, reward, term, trunc, alive = jax.tree_util.tree_map(
        lambda x: jnp.swapaxes(x, 0, 1), rec
    )
    append = lambda seq, end: jnp.concatenate([seq, end[:, None]], axis=1)  # noqa: E731
    fields = {
        "states": jax.tree_util.tree_map(append, rec_states, last),
        "obs": append(rec_obs, last_obs),
        "action": a,
        "reward": jnp.where(alive[..., None], reward, 0.0),
        "terminated": term & alive,
        "truncated": trunc & alive,
        "alive": alive,
    }
    return fields, jax.tree_util.tree_map(append, rec_memory, last_memory)


def agent_policy(agent: Agent, *, actions=None, first_actions=None, epsilon: float = 0.0,
                 key=None) -> Policy:
    """The agent as a rollout Policy whose memory is its values q(obs) [N, A, C] (start it
    with `agent.q(obs)`); its actions come from `choose`."""

    if agent.kind.continuous:
        if key is not None:
            raise ValueError("epsilon-greedy exploration is for discrete actions; a continuous "
                             "agent flies its own policy")

        def act(q, obs, k):
            return _given(agent.act(obs), k, actions, first_actions), q
    else:

        def act(q, obs, k):
            a = choose(q, k, actions=actions, first_actions=first_actions, epsilon=epsilon,
                       key=key)
            return a, q

    return Policy(act=act, observe=lambda q, obs: agent.q(obs))


def _given(action, k, actions=None, first_actions=None):
    """A continuous policy's action vectors [N, d] at step k, replaced by the given ones
    (actions [N, T, d] while k < T; first_actions [N, d] at k = 0)."""
    if actions is not None:
        given = actions[:, jnp.minimum(k, actions.shape[1] - 1)]
        action = jnp.where(k < actions.shape[1], given, action)
    if first_actions is not None:
        action = jnp.where(k == 0, first_actions, action)
    return action


def rollout(
    env: FunctionalEnv,
    agent,
    states,
    obs,
    num_steps: int,
    *,
    actions=None,
    first_actions=None,
    epsilon: float = 0.0,
    key=None,
) -> Trajectory:
    """Fly N rollouts of `agent` (an Agent, or drDQN parameters) for `num_steps` steps from
    `states` / `obs` [N, ...], recording all (its policy: `agent_policy`).

    Compile it with `jax.jit(rollout, static_argnames=("num_steps",))` or inside a jitted
    caller; `env` is a pytree (its parameters traced, its spec and functions static).
    """
    agent = types.as_agent(agent)
    policy = agent_policy(agent, actions=actions, first_actions=first_actions,
                          epsilon=epsilon, key=key)
    traj, rec_q = _scan(env, policy, agent.q(obs), states, obs, num_steps)
    return Trajectory(**traj, q=rec_q)


def discounted_returns(
    env: FunctionalEnv,
    agent,
    states,
    first_actions,
    gamma,
    horizon,
    *,
    sum_rewards: bool = False,
    bootstrap: bool = True,
    hold_steps: int = 1,
):
    """Discounted returns [N, C] of taking first_actions[i] in states[i] (held for
    `hold_steps` steps: a manoeuvre, agents/drdqn/manoeuvres.py), then greedy.

    At a time-limit truncation the agent's own greedy Q of the last state is added,
    discounted, exactly as the training target bootstraps (a true termination adds nothing):

        G_c = sum_{k<K} gamma^k r_c,k  +  gamma^K Q_c(s_K, a*(s_K))  [if truncated]

    The loop stops as soon as every rollout has ended, or after `horizon` steps; returns
    (G [N, C], alive [N] as float: 1 where a rollout had not ended by then).
    sum_rewards: the rewards are summed first (a non-decomposed agent, C = 1). A continuous
    agent's first actions are command vectors [N, d]; its policy is `act` and its value of
    the policy at the time limit that of its own command.
    """
    agent = types.as_agent(agent)
    continuous = agent.kind.continuous
    n = first_actions.shape[0]
    step = _batched_step(env, n)
    n_types = agent.q(jnp.zeros((1, agent.obs_dim))).shape[-1]

    def body(carry):
        k, states, actions, alive, discount, total = carry
        new, obs, reward, term, trunc = step(states, actions)
        if sum_rewards:
            reward = jnp.sum(reward, axis=-1, keepdims=True)
        if continuous:  # the policy's command and its value
            greedy = agent.act(obs)  # [N, d]
            q_greedy = agent.q(obs, greedy[:, None, :])[:, 0]
        else:
            q_next = agent.q(obs)  # [N, A, C]
            greedy = jnp.argmax(q_next.sum(-1), axis=-1)
            q_greedy = jnp.take_along_axis(q_next, greedy[:, None, None], axis=1)[:, 0]
        boot = jnp.where((trunc & ~term)[:, None], gamma * q_greedy, 0.0) if bootstrap else 0.0
        total = total + (alive * discount)[:, None] * (reward + boot)
        ended = (term | trunc).astype(total.dtype)
        states = _mask(alive > 0, new, states)
        if hold_steps > 1:  # the manoeuvre's action until it has been held hold_steps steps
            greedy = jnp.where(k + 1 < hold_steps, first_actions, greedy)
        return k + 1, states, greedy, alive * (1.0 - ended), discount * gamma, total

    def running(carry):
        return (carry[0] < horizon) & jnp.any(carry[3] > 0)

    init = (
        jnp.zeros((), jnp.int32),
        states,
        first_actions,
        jnp.ones(n),
        jnp.ones(()),
        jnp.zeros((n, n_types)),
    )
    _, _, _, alive, _, total = jax.lax.while_loop(running, body, init)
    return total, alive
