"""The one rollout: policies, batching, frozen finished episodes, discounted returns."""

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import drdqn, rollout
from xrlflight.envs.citation import make_citation_env
from xrlflight.envs.cliffworld import make_cliffworld


def _params(env, seed=0):
    return drdqn.init_params(jax.random.PRNGKey(seed), drdqn.AgentConfig(hidden=(8,)),
                             env.obs_dim, env.num_actions, env.num_rewards)


def _starts(env, n, seed=1):
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    return jax.vmap(lambda k: env.reset(k, env.params))(keys)


def test_greedy_actions_follow_the_summed_q():
    env = make_cliffworld()
    params = _params(env)
    states, obs = _starts(env, 5)
    traj = rollout.rollout(env, params, states, obs, env.max_steps)
    want = np.argmax(np.asarray(traj.q).sum(-1), axis=-1)[:, :-1]
    alive = np.asarray(traj.alive)
    np.testing.assert_array_equal(np.asarray(traj.action)[alive], want[alive])


def test_given_actions_replay_and_a_batch_equals_its_rollouts_alone():
    env = make_citation_env(reference="scenario-1")
    params = _params(env)
    states, obs = _starts(env, 3)
    actions = jax.random.randint(jax.random.PRNGKey(2), (3, 50), 0, env.num_actions)
    batch = rollout.rollout(env, params, states, obs, 50, actions=actions)
    np.testing.assert_array_equal(np.asarray(batch.action), np.asarray(actions))
    for i in range(3):
        one = jax.tree_util.tree_map(lambda a, i=i: a[i : i + 1], (states, obs))
        alone = rollout.rollout(env, params, *one, 50, actions=actions[i : i + 1])
        np.testing.assert_allclose(np.asarray(alone.reward[0]), np.asarray(batch.reward[i]),
                                   rtol=1e-5, atol=1e-6)


def test_epsilon_one_explores_and_first_actions_override():
    env = make_citation_env(reference="scenario-1")
    params = _params(env)
    states, obs = _starts(env, 64)
    key = jax.random.PRNGKey(3)
    traj = rollout.rollout(env, params, states, obs, 20, epsilon=1.0, key=key,
                           first_actions=jnp.full(64, 2, jnp.int32))
    a = np.asarray(traj.action)
    assert (a[:, 0] == 2).all()
    counts = np.bincount(a[:, 1:].ravel(), minlength=3)
    assert counts.min() > 0.25 * counts.sum()  # about a third each


def test_finished_episodes_are_frozen_and_pay_nothing():
    env = make_cliffworld()
    params = _params(env)
    states, obs = _starts(env, 8)
    traj = rollout.rollout(env, params, states, obs, env.max_steps)
    alive = np.asarray(traj.alive)
    ended = np.asarray(traj.terminated | traj.truncated)
    assert (ended.sum(axis=1) == 1).all()  # each episode ends exactly once
    assert (np.asarray(traj.reward)[~alive] == 0).all()
    rows = np.asarray(traj.states.row)
    for i in range(8):
        last = int(alive[i].sum())
        assert (rows[i, last:] == rows[i, last]).all()


def test_discounted_returns_equal_the_recorded_rewards():
    env = make_cliffworld()
    params = _params(env)
    states, obs = _starts(env, 6)
    traj = rollout.rollout(env, params, states, obs, env.max_steps)
    first = traj.action[:, 0]
    total, alive = rollout.discounted_returns(env, params, states, first, 0.9, env.max_steps,
                                              bootstrap=False)
    gamma = 0.9 ** np.arange(env.max_steps)
    want = (np.asarray(traj.reward) * gamma[None, :, None]).sum(axis=1)
    np.testing.assert_allclose(np.asarray(total), want, rtol=1e-5, atol=1e-5)
    assert not np.asarray(alive).any()
