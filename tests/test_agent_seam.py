"""The agent seam (agents/agent.py): one record that flies and gives decomposed values, the
agent types by method, and controllers flown on the same rollout."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.agents import drdqn, networks, rollout, types
from xrlflight.agents.agent import Agent
from xrlflight.controllers import pid
from xrlflight.envs.citation import make_citation_env
from xrlflight.flights.flight import fly_controller
from xrlflight.runs.agent_file import load_agent


def _params(env, seed=0, method="drdqn"):
    cfg = drdqn.AgentConfig(hidden=(8,), method=method)
    return drdqn.init_params(jax.random.PRNGKey(seed), cfg, env.obs_dim, env.num_actions,
                             env.num_rewards)


def test_q_gives_every_action_or_the_given_candidates_and_act_is_greedy_on_the_total():
    env = make_citation_env(reference="scenario-1")
    agent = Agent(kind=drdqn.KIND, params=_params(env))
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, env.obs_dim))
    every = agent.q(obs)
    np.testing.assert_array_equal(np.asarray(every),
                                  np.asarray(networks.q_values(agent.params, obs)))
    assert every.shape == (5, env.num_actions, env.num_rewards)
    picks = jnp.asarray([[2, 0], [1, 1], [0, 2], [2, 2], [1, 0]])
    some = agent.q(obs, picks)
    assert some.shape == (5, 2, env.num_rewards)
    np.testing.assert_array_equal(np.asarray(some[:, 1]),
                                  np.asarray(every)[np.arange(5), np.asarray(picks[:, 1])])
    np.testing.assert_array_equal(np.asarray(agent.act(obs)),
                                  np.argmax(np.asarray(every).sum(-1), -1))
    assert agent.obs_dim == env.obs_dim


def test_an_agent_is_a_pytree_whose_kind_is_static():
    env = make_citation_env(reference="scenario-1")
    agent = Agent(kind=drdqn.KIND, params=_params(env))
    leaves, tree = jax.tree_util.tree_flatten(agent)
    assert len(leaves) == len(jax.tree_util.tree_leaves(agent.params))
    obs = jnp.zeros((2, env.obs_dim))
    np.testing.assert_array_equal(np.asarray(jax.jit(lambda a: a.act(obs))(agent)),
                                  np.asarray(agent.act(obs)))
    assert jax.tree_util.tree_unflatten(tree, leaves).kind is drdqn.KIND


def test_every_method_has_a_type_and_an_unknown_one_is_named():
    assert set(types.TYPES) == set(drdqn.ALL_METHODS)
    assert all(types.agent_type(m) is drdqn.TYPE for m in drdqn.METHODS)
    with pytest.raises(ValueError, match="agent.method must be one of drdqn, dqn"):
        types.agent_type("sac")
    cfg = drdqn.AgentConfig(method="dqn")
    assert drdqn.TYPE.q_names(cfg, ("a", "b")) == ("total",)


def test_a_rollout_of_an_agent_is_that_of_its_bare_parameters_bit_for_bit():
    env = make_citation_env(reference="scenario-1")
    params = _params(env)
    state, obs = env.reset(jax.random.PRNGKey(0), env.params)
    states, obs = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], (state, obs))
    fly = jax.jit(lambda agent, s, o: rollout.rollout(env, agent, s, o, 100))
    a = fly(Agent(kind=drdqn.KIND, params=params), states, obs)
    b = fly(params, states, obs)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_a_loaded_agent_answers_through_the_seam(tiny_agent_path):
    trained = load_agent(tiny_agent_path)
    obs = np.zeros((3, trained.spec.obs_dim), np.float32)
    np.testing.assert_array_equal(np.asarray(trained.q(obs)),
                                  np.asarray(networks.q_values(trained.params, obs)))
    np.testing.assert_array_equal(np.asarray(trained.act(obs)),
                                  np.asarray(drdqn.greedy_action(trained.params, obs)))
    assert trained.agent.kind is drdqn.KIND
    assert trained.q_signs == drdqn.head_signs(trained.config.agent, trained.spec.reward_ranges)


def test_the_pid_flies_on_the_agents_rollout_as_it_flew_alone():
    env = make_citation_env(reference="scenario-1")
    gains = pid.shipped_gains()
    flight = fly_controller(pid.PID(gains), env, "scenario-1")
    as_arrays = jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.result_type(float)), gains)
    alone = jax.device_get(jax.jit(lambda g: pid.fly_one(g, jax.random.PRNGKey(0), env))(
        as_arrays))
    np.testing.assert_array_equal(flight.action, np.asarray(alone.action))
    np.testing.assert_array_equal(flight.obs, np.asarray(alone.obs))
    assert flight.q is None


def test_a_controller_that_cannot_fly_an_environment_is_refused():
    from xrlflight.envs.cliffworld import make_cliffworld

    with pytest.raises(ValueError, match="no sensed readings"):
        fly_controller(pid.PID(pid.shipped_gains()), make_cliffworld(), "cliffworld")


def test_the_trainer_reaches_the_agent_type_only_through_its_learner(monkeypatch):
    """A toy type (always action 1, a counter for an update) in place of drDQN's registry
    line: the generic loop runs its init, act, remember and update and logs its losses."""
    from xrlflight.agents import replay, trainer
    from xrlflight.agents.agent import AgentType, Learner, TrainCarry
    from xrlflight.envs.citation import CitationConfig

    env = make_citation_env(CitationConfig(episode_s=1.0), "scenario-1")
    cfg = drdqn.AgentConfig(hidden=(4,), buffer_size=64, batch_size=4, learning_starts=5)

    def make_learner(env, cfg):
        def init(key):
            return TrainCarry(params=jnp.zeros(()), target_params=jnp.zeros(()),
                              opt_state=jnp.zeros(()),
                              replay=replay.init_replay(64, env.obs_dim, env.num_rewards),
                              key=key, global_step=jnp.zeros((), jnp.int32),
                              episode=jnp.zeros((), jnp.int32))

        def act(key, params, obs, eps, held, hold_left):
            return jnp.ones((), jnp.int32), hold_left, None

        def remember(buf, obs, action, reward, obs2, next_action, term, mask, end, hold, i, i2):
            return replay.add(buf, obs, action, reward, obs2, next_action, term, mask=mask,
                              episode_end=end)

        def update(params, target, opt_state, m, m_opt, buf, key):
            return params + 1.0, opt_state, m, m_opt, {"loss": jnp.ones(2)}

        return Learner(init=init, act=act, remember=remember, update=update,
                       loss_sizes={"loss": 2}, optimizer=None)

    toy = AgentType(name="toy", kind=drdqn.KIND, make_learner=make_learner, template=None,
                    file_obs_dim=None, q_names=None, q_signs=None)
    monkeypatch.setitem(types.TYPES, "drdqn", toy)
    tr = trainer.make_trainer(env, cfg, chunk_episodes=2)
    carry, m = tr.train_chunk(tr.init(jax.random.PRNGKey(0)))
    steps = 2 * env.max_steps
    assert int(carry.global_step) == steps
    assert (np.asarray(carry.replay.action[:steps]) == 1).all()
    assert float(carry.params) == steps - cfg.learning_starts + 1  # one update a step from then
    np.testing.assert_array_equal(np.asarray(m["loss"]), 1.0)
    assert set(m) == {"return", "updates", "length", "epsilon", "loss"}
