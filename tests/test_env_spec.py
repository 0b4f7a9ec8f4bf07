"""The environment spec and registry, and what callers get from them."""

import json

import numpy as np
import pytest
from tiny_configs import tiny_agent

from xrlflight.common import config_io
from xrlflight.envs import registry
from xrlflight.envs.citation import CitationConfig, RewardConfig
from xrlflight.envs.references import ReferenceProfile
from xrlflight.envs.spec import EnvSpec, RewardType
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import TrainConfig
from xrlflight.runs.training import train_run


@pytest.mark.parametrize("name", registry.names())
def test_every_registered_environment_agrees_with_its_spec(name):
    env = registry.make_env(name)
    spec = registry.env_spec(name)
    assert env.spec == spec
    import jax

    state, obs = env.reset(jax.random.PRNGKey(0), env.params)
    assert obs.shape == (spec.obs_dim,)
    state, obs, reward, term, trunc = env.step(None, state, 0, env.params)
    assert reward.shape == (spec.num_rewards,)
    low, high = spec.reward_bounds()
    assert np.all(low <= np.asarray(reward)) and np.all(np.asarray(reward) <= high)
    readout = env.physical(state, env.params)
    assert set(spec.state_keys) <= set(readout)
    assert {s.key for s in spec.series} <= set(readout)
    json.dumps(spec.to_dict())  # plain data


def test_reward_ranges_follow_the_configuration():
    spec = registry.env_spec("citation", CitationConfig(reward=RewardConfig(n_penalty=-0.5,
                                                                            magnification=4.0)))
    assert spec.reward_type("load factor").low == pytest.approx(-2.0)
    assert all(r.never_positive for r in spec.reward_types)  # every Citation reward is a penalty
    cliff = registry.env_spec("cliffworld")
    assert cliff.reward_type("treasure").never_negative and not cliff.fixed_length


def test_unknown_environment_and_wrong_config_are_refused():
    with pytest.raises(ValueError, match="unknown environment 'jet'.*citation"):
        registry.make_env("jet")
    with pytest.raises(ValueError, match="takes a CliffWorldConfig"):
        registry.make_env("cliffworld", CitationConfig())
    with pytest.raises(config_io.ConfigError, match="env: unknown environment"):
        TrainConfig(env="jet")
    with pytest.raises(ValueError, match="flies no reference profiles"):
        registry.with_reference("cliffworld", None, "scenario-1")


def test_spec_checks_itself():
    r = RewardType("a", "#000000", -1.0, 0.0)
    with pytest.raises(ValueError, match="at least two actions"):
        EnvSpec("x", "x", ("only",), ("o",), (r,), 10, True)
    with pytest.raises(ValueError, match="must differ"):
        EnvSpec("x", "x", ("a", "b"), ("o",), (r, r), 10, True)
    with pytest.raises(ValueError, match="low 1.0 above high 0.0"):
        RewardType("bad", "#000000", 1.0, 0.0)


def test_version_0_1_configuration_files_still_load():
    old = {"env": "citation", "reference": "scenario-2", "episodes": 5,
           "citation": {"dt_s": 0.05, "reward": {"n_penalty": -0.4}}}
    cfg = config_io.from_dict(TrainConfig, old)
    assert cfg.env_config.reference == "scenario-2"
    assert cfg.env_config.reward.n_penalty == -0.4
    old_cliff = {"env": "cliffworld", "reference": "training", "citation": {}}
    assert config_io.from_dict(TrainConfig, old_cliff).env_config.max_steps == 50
    with pytest.raises(config_io.ConfigError, match="env_config.dt_s: expected a number"):
        config_io.from_dict(TrainConfig, {"env_config": {"dt_s": "fast"}})


def test_an_agent_trained_on_a_profile_file_loads_after_the_file_is_gone(tmp_path):
    profile = tmp_path / "climb.csv"
    ReferenceProfile("climb", (0.0, 10.0, 30.0), (1.0, 3.0, 0.0)).save(profile)
    cfg = TrainConfig(env_config=CitationConfig(reference=str(profile)), episodes=2,
                      chunk_episodes=1, checkpoint_every_episodes=1, agent=tiny_agent())
    train_run(cfg, tmp_path / "run", progress=False, log=lambda s: None)
    profile.unlink()
    agent = load_agent(tmp_path / "run")
    assert agent.config.env_config.reference == str(profile)
    assert agent.spec.reward_names == ("theta tracking", "load factor", "altitude")
    from xrlflight.flights.flight import fly

    assert fly(agent, "scenario-1").n_steps == 600  # and it flies any other reference
