"""A run started from a trained agent's weights (`init_agent`, `train --init-from`): the weights
it starts from, the digest that pins them, the checks that the agent fits, and the fine-tune
preset that moves a linearised aircraft's agent onto the nonlinear one."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from xrlflight.agents.drdqn import AgentConfig
from xrlflight.cli import main
from xrlflight.common import config_io
from xrlflight.envs.citation import CitationConfig
from xrlflight.runs import config, training, warm_start
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.checkpoint import AGENT_FORMAT, read_npz
from xrlflight.runs.config import TrainConfig

SMALL = AgentConfig(hidden=(8,), buffer_size=2000, learning_starts=100, target_update_steps=200,
                    batch_size=16)


def _cfg(**changes) -> TrainConfig:
    env = CitationConfig(episode_s=2.0)
    return TrainConfig(env_config=env, agent=SMALL, episodes=2, chunk_episodes=1,
                       checkpoint_every_episodes=1).replace(**changes)


def _leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


@pytest.fixture
def source(tmp_path):
    training.train_run(_cfg(seed=3), tmp_path / "source", progress=False)
    return tmp_path / "source"


def test_the_run_starts_from_the_agents_weights_and_records_their_digest(tmp_path, source):
    cfg = _cfg(seed=5, init_agent=str(source), episodes=1)
    tr = training.make_group_trainer(cfg)
    fresh = tr.init(jax.random.PRNGKey(5))
    warm = training._warm_started(fresh, warm_start.with_digest(cfg), tr, 1)
    agent = load_agent(source)
    for a, b in zip(_leaves(warm.params), _leaves(agent.params), strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(_leaves(warm.target_params), _leaves(agent.params), strict=True):
        np.testing.assert_array_equal(a, b)
    # a fresh optimizer, an empty buffer and the seed's own key: a new run from other weights
    for a, b in zip(_leaves(warm.opt_state), _leaves(tr.optimizer.init(warm.params)),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    assert int(warm.replay.size) == 0
    np.testing.assert_array_equal(np.asarray(warm.key), np.asarray(fresh.key))
    # the run: its config names the agent and pins its file
    res = training.train_run(cfg, tmp_path / "warm", progress=False)
    assert res.episodes == 1
    saved = config_io.load(TrainConfig, tmp_path / "warm" / "config.toml")
    assert saved.init_agent == str(source)
    assert saved.init_agent_sha256 == warm_start.file_sha256(source / "agent.npz")


def test_a_warm_run_differs_from_a_random_start_and_repeats_itself(tmp_path, source):
    runs = {}
    for name, init in (("a", str(source)), ("b", str(source)), ("random", "")):
        training.train_run(_cfg(seed=5, init_agent=init), tmp_path / name, progress=False)
        runs[name] = read_npz(tmp_path / name / "agent.npz", AGENT_FORMAT)[0]
    keys = sorted(runs["a"])
    assert all(np.array_equal(runs["a"][k], runs["b"][k]) for k in keys)
    assert not all(np.array_equal(runs["a"][k], runs["random"][k]) for k in keys)


def test_a_changed_agent_file_is_refused_on_resume(tmp_path, source):
    cfg = warm_start.with_digest(_cfg(init_agent=str(source)))
    (source / "agent.npz").write_bytes((source / "agent.npz").read_bytes() + b"\0")
    with pytest.raises(ValueError, match="has changed since the run started"):
        warm_start.with_digest(cfg)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(agent=dataclasses.replace(SMALL, hidden=(4,))), "network shapes differ"),
        (dict(agent=dataclasses.replace(SMALL, method="dqn")), "decomposed"),
        (dict(env_config=CitationConfig(episode_s=2.0, observation="tracking")),
         "observation size"),
    ],
)
def test_an_agent_that_does_not_fit_is_refused_with_the_reason(tmp_path, source, change,
                                                               message):
    cfg = _cfg(init_agent=str(source), **change)
    with pytest.raises(ValueError, match=message):
        training.train_run(cfg, tmp_path / "warm", progress=False)
    assert not (tmp_path / "warm" / "config.toml").exists()


def test_a_missing_agent_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no agent file"):
        training.train_run(_cfg(init_agent=str(tmp_path / "nothing")), tmp_path / "w",
                           progress=False)


def test_train_cli_init_from_and_the_finetune_preset(tmp_path, source, capsys, monkeypatch):
    out = tmp_path / "cli"
    rc = main(["train", "--config", str(source / "config.toml"), "--init-from", str(source),
               "--episodes", "1", "--out", str(out), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    assert config_io.load(TrainConfig, out / "config.toml").init_agent == str(source)
    rc = main(["train", "--resume", str(out), "--init-from", str(source)])
    assert rc == 2 and "--init-from starts a new run" in capsys.readouterr().err
    rc = main(["train", "--preset", "jsbsim-finetune", "--out", str(tmp_path / "ft")])
    assert rc == 2 and "--init-from AGENT" in capsys.readouterr().err
    ft = config.preset("jsbsim-finetune")
    base = config.preset("jsbsim-autopilot")
    assert ft.env == "jsbsim" and ft.env_config == base.env_config
    assert ft.agent.epsilon_start < base.agent.epsilon_start and ft.episodes < base.episodes


def test_a_run_that_adds_a_reward_type_takes_the_agents_networks_for_its_own_types(tmp_path,
                                                                                   source):
    from xrlflight.envs.citation import RewardConfig

    env = CitationConfig(episode_s=2.0, reward=RewardConfig(activity_per_deg_s=0.002))
    cfg = _cfg(seed=5, init_agent=str(source), episodes=1, env_config=env)
    tr = training.make_group_trainer(cfg)
    fresh = tr.init(jax.random.PRNGKey(5))
    warm = training._warm_started(fresh, warm_start.with_digest(cfg), tr, 1)
    own = load_agent(source).params
    for got, mine, new in zip(_leaves(warm.params), _leaves(own), _leaves(fresh.params),
                              strict=True):
        assert got.shape[0] == 4 and mine.shape[0] == 3
        np.testing.assert_array_equal(got[:3], mine)  # the agent's three types
        np.testing.assert_array_equal(got[3:], new[3:])  # the added type: the run's own start
    assert training.train_run(cfg, tmp_path / "warm", progress=False).episodes == 1


def test_types_other_than_added_after_the_agents_own_are_refused(tmp_path, source):
    from xrlflight.envs.citation import RewardConfig

    env = CitationConfig(episode_s=2.0, reward=RewardConfig(activity_per_deg_s=0.002))
    cfg = _cfg(init_agent=str(source), env_config=env,
               agent=dataclasses.replace(SMALL, method="dqn"))
    with pytest.raises(ValueError, match="may only add types"):
        training.train_run(cfg, tmp_path / "warm", progress=False)
