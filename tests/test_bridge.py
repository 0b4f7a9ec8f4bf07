"""The reward-vector bridge: foreign Gymnasium environments as FunctionalEnvs (envs/bridge.py)."""

import jax
import numpy as np
import pytest

from xrlflight.agents.drdqn import AgentConfig
from xrlflight.envs import bridge, registry
from xrlflight.envs.bridge import BridgeConfig, BridgeError
from xrlflight.runs.config import TrainConfig
from xrlflight.runs.training import train_run

FIXED = {"max_steps": 20}


def tiny_agent(**kw):
    return AgentConfig(hidden=(16,), init_std=None, learning_rate=1e-3, buffer_size=2000,
                       batch_size=16, target_update_steps=50, epsilon_start=1.0,
                       epsilon_end=0.1, epsilon_decay_episodes=20, learning_starts=32, **kw)


def test_info_components_become_reward_types_with_declared_bounds():
    spec = registry.env_spec("foreign_envs:Corridor", BridgeConfig(**FIXED))
    assert spec.reward_names == ("goal", "time")
    assert spec.reward_ranges == ((0.0, 1.0), (-0.1, -0.1))
    assert spec.num_actions == 2 and spec.obs_dim == 6 and spec.max_steps == 20


def test_compiled_steps_match_the_environment_and_sum_to_its_reward():
    env = registry.make_env("foreign_envs:Corridor", BridgeConfig(**FIXED))
    state, obs = env.reset(jax.random.PRNGKey(3), env.params)
    step = jax.jit(env.step)
    rewards = []
    for _ in range(6):
        state, obs, r, term, trunc = step(jax.random.PRNGKey(0), state, 1, env.params)
        rewards.append(np.asarray(r))
        if term:
            break
    assert bool(term) and np.asarray(obs).argmax() == 5
    assert np.allclose(np.sum(rewards, 0)[1], -0.1 * len(rewards))
    assert np.asarray(rewards)[-1, 0] == 1.0


def test_a_scalar_reward_without_components_is_refused_saying_what_to_do():
    with pytest.raises(BridgeError, match=r"no info\['reward_components'\].*wrapper"):
        registry.env_spec("gymnasium:CartPole-v1")


def test_components_that_do_not_sum_to_the_reward_are_refused():
    with pytest.raises(BridgeError, match="must add up to the reward"):
        registry.env_spec("foreign_envs:BadSum", BridgeConfig(**FIXED))


def test_unknown_ids_and_classes_are_refused_in_one_line():
    with pytest.raises(ValueError, match="unknown gymnasium environment 'NoSuchEnv-v0'"):
        registry.entry("gymnasium:NoSuchEnv-v0")
    with pytest.raises(ValueError, match="cannot import NoSuch from foreign_envs"):
        registry.entry("foreign_envs:NoSuch")
    with pytest.raises(ValueError, match="give gymnasium:ID"):
        registry.entry("gymnasium:")


def test_drdqn_refuses_a_continuous_action_space(tmp_path):
    cfg = TrainConfig(env="foreign_envs:ContinuousCorridor", env_config=FIXED, episodes=2,
                      agent=tiny_agent())
    assert cfg.spec.continuous_action is not None and not cfg.spec.discrete
    with pytest.raises(ValueError, match="drdqn needs a discrete action space"):
        train_run(cfg, tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "config.toml").exists()


def test_a_foreign_environment_trains_in_a_run_folder_and_resumes_exactly(tmp_path):
    cfg = TrainConfig(env="foreign_envs:Corridor", env_config=FIXED, episodes=10,
                      chunk_episodes=5, checkpoint_every_episodes=5, agent=tiny_agent())
    whole = train_run(cfg, tmp_path / "whole", progress=False)
    with pytest.raises(KeyboardInterrupt):
        train_run(cfg, tmp_path / "cut", progress=False, stop_after_episodes=5)
    train_run(None, tmp_path / "cut", resume=True, progress=False)
    for name in ("config.toml", "metrics.csv", "checkpoint.npz", "agent.npz", "run.json"):
        assert (tmp_path / "whole" / name).is_file()
    a = np.genfromtxt(tmp_path / "whole" / "metrics.csv", delimiter=",", skip_header=1)
    b = np.genfromtxt(tmp_path / "cut" / "metrics.csv", delimiter=",", skip_header=1)
    assert whole.episodes == 10 and np.array_equal(a[:, :-1], b[:, :-1])  # all but wall time


def test_replay_exactness_is_checked_and_refused_where_it_fails():
    good = registry.make_env("foreign_envs:Corridor", BridgeConfig(**FIXED))
    bad = registry.make_env("foreign_envs:Unreplayable", BridgeConfig(**FIXED))
    for env, exact in ((good, True), (bad, False)):
        sims = bridge.host(env.params.key).sims
        found = []
        for seed in range(8):
            obs = [sims.reset(seed)]
            prefix = np.zeros(0, np.int32)
            for a in (1, 1, 0):
                obs.append(sims.advance(seed, prefix, a).obs)
                prefix = np.append(prefix, np.int32(a))
            found.append(sims.replay_mismatch(seed, prefix, np.stack(obs)))
        assert (all(f is None for f in found)) == exact


def untrained_agent(tmp_path, name):
    """An agent file of fresh drDQN weights for `name` (no training: what verify needs)."""
    from xrlflight.agents.drdqn import algorithm
    from xrlflight.runs.agent_file import load_agent, save_agent

    cfg = TrainConfig(env=name, env_config=FIXED, episodes=5, agent=tiny_agent())
    spec = cfg.spec
    params = algorithm.init_params(jax.random.PRNGKey(0), cfg.agent, spec.obs_dim,
                                   spec.num_actions, spec.num_rewards)
    return load_agent(save_agent(tmp_path / "agent.npz", params, cfg, {}))


def test_verification_refuses_an_environment_that_does_not_replay_exactly(tmp_path):
    from xrlflight.flights.flight import fly
    from xrlflight.flights.verify import verify_flight

    agent = untrained_agent(tmp_path, "foreign_envs:Unreplayable")
    with pytest.raises(ValueError, match="gives another observation at step 0"):
        verify_flight(agent, fly(agent, seed=1))


@pytest.mark.slow
def test_verification_re_simulates_a_foreign_environment(tmp_path):
    from xrlflight.flights.flight import fly
    from xrlflight.flights.verify import verify_flight

    agent = untrained_agent(tmp_path, "foreign_envs:Corridor")
    flight = fly(agent, seed=1)
    v = verify_flight(agent, flight)
    assert v.realised.shape == (flight.n_steps, 2, 2)
    assert np.all(np.isfinite(v.realised))
    # the greedy action's value follows the flight's own rewards (gamma-discounted)
    gamma = agent.config.agent.gamma
    np.testing.assert_allclose(
        v.realised[0, flight.action[0]] - gamma * v.realised[1, flight.action[1]],
        flight.reward[0], atol=1e-5)


def test_train_env_names_a_foreign_environment_and_refuses_one_without_types(tmp_path, capsys):
    from xrlflight.cli import main

    rc = main(["train", "--env", "gymnasium:CartPole-v1", "--out", str(tmp_path / "r"),
               "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "reward_components" in err[0]
    assert not (tmp_path / "r").exists()
