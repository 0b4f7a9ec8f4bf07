"""Realised Q-values against hand-rolled rollouts and against CliffWorld's exact values."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from rollouts_by_hand import hand_rolled

from xrlflight.agents import drdqn, networks
from xrlflight.envs import citation, cliffworld
from xrlflight.envs.cliffworld_exact import exact_q
from xrlflight.flights.verify import realised_q

GAMMA = 0.99




@pytest.mark.parametrize("grouped", [False, True])
def test_realised_q_equals_hand_rolled_rollout_on_a_short_flight(grouped):
    cfg = citation.CitationConfig(episode_s=1.0)  # 20 steps
    env = citation.make_citation_env(cfg, "scenario-2")
    agent_cfg = drdqn.AgentConfig(hidden=(16,), init_std=0.3)
    params = drdqn.init_params(jax.random.PRNGKey(5), agent_cfg, 8, 3, 3)
    # Start states along a trajectory of random actions, at steps 0, 7 and 19.
    state, _ = citation.reset_to_profile(0, env.params)
    starts = {}
    rng = np.random.default_rng(0)
    for k in range(20):
        if k in (0, 7, 19):
            starts[k] = state
        state, *_ = env.step(None, state, int(rng.integers(3)), env.params)
    steps = [0, 0, 0, 7, 7, 19, 19]
    acts = [0, 1, 2, 0, 2, 1, 2]
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[starts[k] for k in steps])
    got = realised_q(
        env,
        params,
        batch,
        acts,
        GAMMA,
        env.max_steps,
        group_by=np.array([20 - k for k in steps]) if grouped else None,
    )
    for i, (k, a) in enumerate(zip(steps, acts, strict=True)):
        want = hand_rolled(env, params, starts[k], a, GAMMA)
        np.testing.assert_allclose(got[i], want, rtol=2e-5, atol=1e-5)


def test_last_step_is_reward_plus_bootstrap():
    """From step 599 one action ends the episode: Qreal = r + gamma * Q(s', a*)."""
    cfg = citation.CitationConfig(episode_s=0.1)  # 2 steps
    env = citation.make_citation_env(cfg, "scenario-1")
    params = drdqn.init_params(jax.random.PRNGKey(1), drdqn.AgentConfig(hidden=(8,)), 8, 3, 3)
    state, _ = citation.reset_to_profile(0, env.params)
    state, *_ = env.step(None, state, 1, env.params)
    batch = jax.tree_util.tree_map(lambda a: a[None], state)
    got = realised_q(env, params, batch, [2], GAMMA, 2)[0]
    s2, obs, r, _, trunc = env.step(None, state, 2, env.params)
    assert bool(trunc)
    q = np.asarray(networks.q_values(params, obs))
    np.testing.assert_allclose(got, np.asarray(r) + GAMMA * q[q.sum(-1).argmax()], rtol=1e-5)


def exact_params():
    """A linear one-hot 'network' whose Q-values are CliffWorld's exact table."""
    table = np.nan_to_num(exact_q(GAMMA))  # [4, 5, A, C]
    w = np.transpose(table.reshape(20, 4, 6), (2, 0, 1))  # [C, cells, A]
    return ((jnp.asarray(w, jnp.float32), jnp.zeros((6, 4), jnp.float32)),)


def test_realised_equals_exact_on_cliffworld():
    env = cliffworld.make_cliffworld()
    params = exact_params()
    cells = cliffworld.WHITE_CELLS
    states = cliffworld.CliffWorldState(
        row=jnp.asarray([r for r, _ in cells for _ in range(4)], jnp.int32),
        col=jnp.asarray([c for _, c in cells for _ in range(4)], jnp.int32),
        t=jnp.zeros(4 * len(cells), jnp.int32),
    )
    actions = np.tile(np.arange(4), len(cells))
    real = realised_q(env, params, states, actions, GAMMA, env.max_steps).reshape(-1, 4, 6)
    table = exact_q(GAMMA)
    for i, (r, c) in enumerate(cells):
        np.testing.assert_allclose(real[i], table[r, c], atol=1e-4)
