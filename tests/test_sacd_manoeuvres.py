"""SAC-D's manoeuvre heads (agents/sacd/manoeuvres.py) and the explanations of a continuous
command: the behaviour's holds, the gaps of both forms with and without plan heads, the held
commands and their names, the simulated value of a held command against a step-by-step
rollout, and a frozen policy's heads trained, loaded and verified end to end."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.agents import rollout, types
from xrlflight.agents.drdqn import AgentConfig
from xrlflight.agents.drdqn.manoeuvres import ManoeuvreConfig
from xrlflight.agents.sacd import SACDConfig, algorithm
from xrlflight.agents.sacd import manoeuvres as heads
from xrlflight.envs.citation import CitationConfig, RewardConfig
from xrlflight.envs.spec import ContinuousAction
from xrlflight.flights import manoeuvre_values, verify
from xrlflight.flights.flight import fly
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import TrainConfig, make_env, preset
from xrlflight.runs.training import train_run

QUIET = {"progress": False, "log": lambda s: None}
RATE = ContinuousAction(("elevator rate",), (-2.0,), (2.0,), "deg/s")


def test_the_behaviour_continues_a_hold_starts_one_or_follows_the_policy():
    key = jax.random.PRNGKey(0)
    policy, held = jnp.array([0.3]), jnp.array([-1.5])
    low, high = jnp.array([-2.0]), jnp.array([2.0])
    always, never = ManoeuvreConfig(horizons_s=(0.5,), hold_probability=1.0), ManoeuvreConfig(
        horizons_s=(0.5,), hold_probability=0.0)
    cmd, left, free = heads.behaviour(key, policy, held, jnp.int32(5), always, 10, low, high)
    assert cmd.tolist() == [-1.5] and int(left) == 4 and not bool(free)
    cmd, left, free = heads.behaviour(key, policy, held, jnp.int32(1), never, 10, low, high)
    assert cmd.tolist() == pytest.approx([0.3]) and int(left) == 1 and bool(free)
    for i in range(20):
        cmd, left, free = heads.behaviour(jax.random.PRNGKey(i), policy, held, jnp.int32(1),
                                          always, 10, low, high)
        assert 10 <= int(left) <= 20 and -2.0 <= float(cmd[0]) <= 2.0 and not bool(free)


@pytest.mark.parametrize("form", ["advantage", "direct"])
@pytest.mark.parametrize("plan_heads", [True, False])
def test_the_gap_is_the_plan_against_the_held_command_in_either_form(form, plan_heads):
    cfg = ManoeuvreConfig(horizons_s=(0.25, 1.0), form=form, plan_heads=plan_heads, ensemble=2,
                          freeze_policy=True, hidden=(8,))
    steps, dt, n_types = (5, 20), 0.05, 3
    m = heads.init_params(jax.random.PRNGKey(1), cfg, 4, 1, n_types)
    obs = jax.random.normal(jax.random.PRNGKey(2), (6, 4))
    plan_u = jnp.tanh(jax.random.normal(jax.random.PRNGKey(3), (6, 1)))
    held_u = jnp.tanh(jax.random.normal(jax.random.PRNGKey(4), (6, 3, 1)))
    value = -jnp.abs(jax.random.normal(jax.random.PRNGKey(5), (6, n_types)))
    gaps = np.asarray(heads.plan_gaps(cfg, steps, dt, m, value, obs, plan_u, held_u, n_types))
    assert gaps.shape == (6, 2, 2, 3, n_types)  # [n, ensemble, horizons, K, C]
    scale = np.array([5 * dt, 20 * dt])[None, None, :, None]
    for k in range(3):
        held = np.asarray(heads.raw_outputs(m, obs, held_u[:, k], False, n_types))
        plan = np.asarray(heads.raw_outputs(m, obs, plan_u, True, n_types))
        if plan_heads:
            want = (held - plan) * scale if form == "advantage" else plan - held
        else:
            want = held * scale if form == "advantage" else np.asarray(value)[:, None, None] - held
        np.testing.assert_allclose(gaps[:, :, :, k], want, rtol=1e-5, atol=1e-6)


def test_held_commands_are_in_the_actions_unit_within_its_bounds_and_named_by_it():
    np.testing.assert_allclose(manoeuvre_values.held_commands(RATE), [[0.0], [-1.0], [1.0]])
    np.testing.assert_allclose(manoeuvre_values.held_commands(RATE, (0.5, -3.0)),
                               [[0.5], [-2.0]])
    assert manoeuvre_values.candidate_names(RATE) == (
        "command", "0 deg/s", "-1 deg/s", "+1 deg/s")


def _agent_cfg(**kw):
    base = dict(method="sacd", hidden=(16, 16), init_std=None, learning_rate=1e-3, batch_size=16,
                buffer_size=4000, learning_starts=40, target_update_steps=1, bounded_heads=True,
                epsilon_start=0.0, epsilon_end=0.0, epsilon_decay_episodes=1,
                sacd=SACDConfig(initial_alpha=0.1))
    return AgentConfig(**(base | kw))


def _env_config():
    return CitationConfig(elevator_command="rate", reference="shapes", episode_s=3.0,
                          observation="lookahead",
                          reward=RewardConfig(shape="gradual", magnification=1.0))


def test_a_held_command_is_valued_as_a_step_by_step_rollout_of_it_then_the_policy():
    cfg = TrainConfig(env_config=_env_config(), agent=_agent_cfg())
    env = make_env(cfg)
    params = algorithm.init_params(jax.random.PRNGKey(0), cfg.agent, env.obs_dim, 1,
                                   env.num_rewards, env.spec.reward_ranges, (-2.0,), (2.0,))
    agent = types.agent_type("sacd").kind
    agent = types.Agent(kind=agent, params=params)
    state, obs = env.reset(jax.random.PRNGKey(3), env.params)
    first, hold, gamma = jnp.array([[1.25]]), 7, 0.99
    states = jax.tree_util.tree_map(lambda a: jnp.asarray(a)[None], state)
    total, alive = rollout.discounted_returns(env, agent, states, first, gamma, env.max_steps,
                                              hold_steps=hold)
    want, discount, s = np.zeros(env.num_rewards), 1.0, state
    for k in range(env.max_steps):
        a = first[0] if k < hold else agent.act(obs)
        s, obs, r, term, trunc = env.step(None, s, a, env.params)
        want += discount * np.asarray(r)
        if bool(trunc):
            want += discount * gamma * np.asarray(agent.q(obs, agent.act(obs)[None])[0])
            break
        discount *= gamma
    assert float(alive[0]) == 0.0
    np.testing.assert_allclose(np.asarray(total[0]), want, rtol=2e-4, atol=2e-4)


@pytest.fixture(scope="module")
def trained_heads(tmp_path_factory):
    root = tmp_path_factory.mktemp("sacd-heads")
    policy = TrainConfig(env_config=_env_config(), agent=_agent_cfg(), episodes=2, seed=1,
                         chunk_episodes=1, checkpoint_every_episodes=2)
    train_run(policy, root / "policy", **QUIET)
    m = preset("autopilot-sacd-shapes-manoeuvres").agent.manoeuvres
    m = dataclasses.replace(m, horizons_s=(0.25, 0.5), default_horizon_s=0.5, hidden=(16,),
                            hold_probability=0.2, batch_size=16)
    cfg = dataclasses.replace(policy, agent=_agent_cfg(manoeuvres=m), episodes=3,
                              init_agent=str(root / "policy"))
    train_run(cfg, root / "heads", **QUIET)
    return load_agent(root / "policy"), load_agent(root / "heads")


def test_the_heads_learn_on_a_frozen_policy_and_load_with_it(trained_heads):
    policy, agent = trained_heads
    assert agent.horizons_s == (0.25, 0.5) and agent.continuous
    for x, y in zip(jax.tree_util.tree_leaves(policy.params),
                    jax.tree_util.tree_leaves(agent.params), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))  # the policy is frozen
    values = manoeuvre_values.learned(agent, fly(agent, "scenario-1"), 0.5)
    assert values.names == ("command", "0 deg/s", "-1 deg/s", "+1 deg/s")
    assert values.q.shape[1:] == (4, 3) and values.commands.shape[1:] == (4, 1)
    assert (values.chosen == 0).all()
    np.testing.assert_allclose(values.q[:, 0], fly(agent, "scenario-1").q[:, 0], rtol=1e-5)
    step = manoeuvre_values.learned(agent, fly(agent, "scenario-1"), None)
    assert step.names == values.names  # the same candidates at one step, the critics' values
    np.testing.assert_allclose(step.q[:, 0], values.q[:, 0])
    np.testing.assert_allclose(step.q[5, 1], np.asarray(agent.q(
        np.asarray(fly(agent, "scenario-1").obs[5:6]), np.zeros((1, 1, 1))))[0, 0], rtol=1e-5)
    assert (values.q <= 0).all()  # every type is a penalty


def test_sacd_manoeuvre_heads_need_a_frozen_policy():
    cfg = TrainConfig(env_config=_env_config(), agent=_agent_cfg(
        manoeuvres=ManoeuvreConfig(horizons_s=(0.5,))))
    with pytest.raises(ValueError, match="freeze_policy"):
        from xrlflight.agents.sacd import learner
        learner.check(cfg.spec, cfg.agent)


@pytest.mark.parametrize("mode", ["realised", "expected"])
def test_a_continuous_agent_is_verified_on_its_held_commands(trained_heads, mode):
    _, agent = trained_heads
    flight = fly(agent, "scenario-2")
    v = verify.verify_flight(agent, flight, mode=mode, continuations=2, horizon_s=0.25)
    n = flight.n_steps
    assert v.predicted.shape == v.realised.shape == (n, 4, 3) and (v.greedy == 0).all()
    # the plan's value is the flight's own return (realised) from the first decision on
    if mode == "realised":
        gamma = agent.config.agent.gamma
        end = flight.q[n][0]
        value = end
        for t in range(n - 1, -1, -1):
            value = flight.reward[t] + gamma * value
        np.testing.assert_allclose(v.realised[0, 0], value, rtol=1e-4, atol=1e-4)
        # a held alternative: the same rollout asked for directly
        cmds = manoeuvre_values.learned(agent, flight, 0.25).commands
        k = 10
        states = jax.tree_util.tree_map(lambda a: jnp.asarray(np.asarray(a)[[k]]),
                                        flight.states)
        direct = verify.realised_q(flight.env, agent.agent, states,
                                   cmds[k, [2]].astype(np.float32), gamma,
                                   flight.env.max_steps, hold_steps=5)
        np.testing.assert_allclose(v.realised[k, 2], direct[0], rtol=1e-5, atol=1e-5)


def test_the_demo_explains_a_continuous_command_against_held_commands(trained_heads, tmp_path,
                                                                      capsys):
    # The demo (reports, explain JSON, printed sentences and DRX) on a SAC-D agent with heads:
    # its decisions are its own command against commands held for its default horizon.
    from xrlflight.cli import main

    agent_dir = tmp_path / "agent"
    agent_dir.mkdir()
    (agent_dir / "agent.npz").write_bytes(trained_heads[1].path.read_bytes())
    rc = main(["demo", "--agent", str(agent_dir), "--out", str(tmp_path / "demo"),
               "--verify-mode", "realised", "--no-figures"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "holding each other action for 0.5 s" in out and "deg/s" in out
    for s in ("scenario-1", "scenario-2"):
        report = json.loads((tmp_path / "demo" / s / "explain.json").read_text())
        assert report["horizon"]["seconds"] == 0.5 and report["instants"]
        instant = report["instants"][0]
        assert instant["command"]["unit"] == "deg/s" and instant["greedy_action"] == 0
        assert [c["vs_action_name"] for c in instant["comparisons"]] == [
            "0 deg/s", "-1 deg/s", "+1 deg/s"]
        assert all(c["sentence"].startswith(f"At {instant['t_s']:g} s")
                   for c in instant["comparisons"])
        assert (tmp_path / "demo" / s / "report.html").stat().st_size > 0
