"""Training runs on disk: determinism, interrupt + resume, checkpoints, bad input."""

import csv

import jax
import numpy as np
import pytest
from tiny_configs import tiny_agent

from xrlflight.agents.drdqn import AgentConfig
from xrlflight.common import config_io
from xrlflight.runs import checkpoint
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import PRESETS, TrainConfig, preset
from xrlflight.runs.run_folder import load_checkpoint
from xrlflight.runs.training import RunExistsError, train_run

QUIET = {"progress": False, "log": lambda s: None}


def tiny_cfg(**kw):
    agent = tiny_agent(epsilon_decay_episodes=6)
    base = dict(episodes=6, seed=1, chunk_episodes=2, checkpoint_every_episodes=2, agent=agent)
    return TrainConfig(**(base | kw))


def read_rows(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_time_s")
    return rows


def params_of(run_dir):
    return [
        np.asarray(x) for x in jax.tree_util.tree_leaves(load_agent(run_dir / "agent.npz").params)
    ]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "run"
    train_run(tiny_cfg(), out, **QUIET)
    return out


def test_run_folder_contents(full_run):
    for name in (
        "config.toml",
        "metrics.csv",
        "checkpoint.npz",
        "agent.npz",
        "run.json",
        "learning_curve.png",
    ):
        assert (full_run / name).is_file(), name
    rows = read_rows(full_run / "metrics.csv")
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4, 5, 6]
    assert [int(r["env_steps"]) for r in rows] == [600 * k for k in range(1, 7)]
    r = rows[-1]
    total = sum(
        float(r[k]) for k in ("return_theta_tracking", "return_load_factor", "return_altitude")
    )
    assert float(r["return_total"]) == pytest.approx(total, rel=1e-6)
    assert float(rows[0]["epsilon"]) == pytest.approx(0.75)
    # Updates begin on the step that brings the buffer to learning_starts (300 of 600).
    assert int(rows[0]["updates"]) == 301 and int(rows[1]["updates"]) == 600
    assert float(rows[0]["loss_altitude"]) >= 0
    assert config_io.load(TrainConfig, full_run / "config.toml") == tiny_cfg()


def test_same_seed_same_results(full_run, tmp_path):
    train_run(tiny_cfg(), tmp_path / "again", **QUIET)
    assert read_rows(full_run / "metrics.csv") == read_rows(tmp_path / "again" / "metrics.csv")
    for a, b in zip(params_of(full_run), params_of(tmp_path / "again"), strict=True):
        np.testing.assert_array_equal(a, b)


def test_interrupted_run_resumes_to_identical_results(full_run, tmp_path):
    out = tmp_path / "broken"
    with pytest.raises(KeyboardInterrupt):
        train_run(tiny_cfg(), out, stop_after_episodes=2, **QUIET)
    assert not (out / "agent.npz").exists()
    # Rows past the checkpoint (none here, but a crash could leave some) are redone.
    with open(out / "metrics.csv", "a") as f:
        f.write("3,1800," + ",".join(["0"] * 11) + "\n")
    train_run(None, out, resume=True, **QUIET)
    assert read_rows(out / "metrics.csv") == read_rows(full_run / "metrics.csv")
    for a, b in zip(params_of(out), params_of(full_run), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_finished_run_extended_equals_the_longer_run(full_run, tmp_path):
    short = tmp_path / "short"
    train_run(tiny_cfg(episodes=4), short, **QUIET)
    train_run(None, short, resume=True, extend_to_episodes=6, **QUIET)
    assert config_io.load(TrainConfig, short / "config.toml") == tiny_cfg()
    assert read_rows(short / "metrics.csv") == read_rows(full_run / "metrics.csv")
    for a, b in zip(params_of(short), params_of(full_run), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(config_io.ConfigError, match="extended, not shortened"):
        train_run(None, short, resume=True, extend_to_episodes=5, **QUIET)
    with pytest.raises(ValueError, match="needs --resume"):
        train_run(tiny_cfg(), tmp_path / "new", extend_to_episodes=8, **QUIET)


def test_existing_run_is_not_overwritten(full_run):
    with pytest.raises(RunExistsError, match="--resume"):
        train_run(tiny_cfg(), full_run, **QUIET)


def test_resume_with_a_different_config_is_refused(full_run):
    with pytest.raises(config_io.ConfigError, match="differs"):
        train_run(tiny_cfg(seed=2), full_run, resume=True, **QUIET)


def test_truncated_and_foreign_checkpoints(full_run, tmp_path):
    data = (full_run / "checkpoint.npz").read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(checkpoint.CheckpointError, match="truncated or corrupted"):
        checkpoint.read_npz(cut, checkpoint.CHECKPOINT_FORMAT)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.zeros(3))
    with pytest.raises(checkpoint.CheckpointError, match="not an xrlflight file"):
        checkpoint.read_npz(foreign, checkpoint.CHECKPOINT_FORMAT)
    with pytest.raises(checkpoint.CheckpointError, match="expected a 'xrlflight-agent/1' file"):
        load_agent(full_run / "checkpoint.npz")
    text = tmp_path / "text.npz"
    text.write_text("hello")
    with pytest.raises(checkpoint.CheckpointError, match="truncated or corrupted"):
        load_agent(text)
    with pytest.raises(checkpoint.CheckpointError, match="no such file"):
        load_agent(tmp_path / "missing.npz")


def test_checkpoint_from_another_configuration(full_run):
    from xrlflight.agents.trainer import make_trainer
    from xrlflight.runs.config import make_env

    other = tiny_cfg(agent=AgentConfig(hidden=(8,), buffer_size=3000))
    template = make_trainer(make_env(other), other.agent, 2).init(jax.random.PRNGKey(0))
    with pytest.raises(checkpoint.CheckpointError, match="another configuration"):
        load_checkpoint(full_run / "checkpoint.npz", template)


def test_checkpoint_loads_without_pickle(full_run):
    with np.load(full_run / "checkpoint.npz", allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)


def test_exported_agent(full_run):
    agent = load_agent(full_run / "agent.npz")
    assert agent.reward_names == ("theta tracking", "load factor", "altitude")
    assert agent.action_names == ("-0.1 deg", "0 deg", "+0.1 deg")
    for key in ("version", "seed", "episodes", "training_time_s", "env_steps"):
        assert key in agent.meta
    assert agent.meta["seed"] == 1 and agent.meta["episodes"] == 6
    assert (full_run / "agent.npz").stat().st_size < 200_000


def test_stored_transitions_at_the_time_limit_bootstrap(tmp_path):
    """The aircraft has no terminal state: the 600th step is stored as not terminated."""
    from xrlflight.agents.trainer import make_trainer
    from xrlflight.runs.config import make_env

    cfg = tiny_cfg()
    tr = make_trainer(make_env(cfg), cfg.agent, 1)
    carry, m = tr.train_chunk(tr.init(jax.random.PRNGKey(0)))
    assert int(m["length"][0]) == 600
    assert not np.asarray(carry.replay.terminated[:600]).any()
    assert int(carry.replay.size) == 600


def test_config_file_roundtrip_and_errors(tmp_path):
    cfg = preset("thesis")
    path = config_io.save(cfg, tmp_path / "c.toml")
    assert config_io.load(TrainConfig, path) == cfg
    path_json = config_io.save(cfg, tmp_path / "c.json")
    assert config_io.load(TrainConfig, path_json) == cfg
    (tmp_path / "bad.toml").write_text("episodes = 10\n[agent]\nlearning_rat = 0.1\n")
    with pytest.raises(config_io.ConfigError, match="unknown setting 'agent.learning_rat'"):
        config_io.load(TrainConfig, tmp_path / "bad.toml")
    (tmp_path / "bad2.toml").write_text('episodes = "many"\n')
    with pytest.raises(config_io.ConfigError, match="episodes: expected an integer"):
        config_io.load(TrainConfig, tmp_path / "bad2.toml")
    (tmp_path / "bad3.toml").write_text("episodes = [\n")
    with pytest.raises(config_io.ConfigError, match="not valid TOML"):
        config_io.load(TrainConfig, tmp_path / "bad3.toml")
    (tmp_path / "bad4.toml").write_text("[agent]\nmethod = 'ppo'\n")
    with pytest.raises(config_io.ConfigError, match="agent.method must be one of"):
        config_io.load(TrainConfig, tmp_path / "bad4.toml")
    (tmp_path / "bad5.toml").write_text("[env_config]\nelevator_limits_deg = [1.0]\n")
    with pytest.raises(config_io.ConfigError, match="env_config.elevator_limits_deg: expected 2"):
        config_io.load(TrainConfig, tmp_path / "bad5.toml")


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_every_preset_reads_back_from_its_file_as_it_was(tmp_path, suffix):
    # A None whose default is not None (SAC-D's init_std: LeCun initialisation, not the
    # thesis's N(0, 1/128)) is written as "none"; left out, it would read back as the default
    # and a run's config.toml would train other networks than the run did.
    for name, cfg in PRESETS.items():
        path = config_io.save(cfg, tmp_path / f"{name}{suffix}")
        assert config_io.load(TrainConfig, path) == cfg, name
    text = config_io.save(preset("autopilot-sacd"), tmp_path / "sacd.toml").read_text()
    assert 'init_std = "none"' in text
    assert "actor_learning_rate" not in text  # a None that is the default stays left out


def test_none_in_a_file_is_read_only_where_the_setting_may_be_none(tmp_path):
    (tmp_path / "a.toml").write_text('[agent]\ninit_std = "NONE"\n')
    assert config_io.load(TrainConfig, tmp_path / "a.toml").agent.init_std is None
    (tmp_path / "b.toml").write_text('[agent]\nlearning_rate = "none"\n')
    with pytest.raises(config_io.ConfigError, match="agent.learning_rate"):
        config_io.load(TrainConfig, tmp_path / "b.toml")


def test_thesis_preset_is_table_2():
    a = preset("thesis").agent
    assert (a.hidden, a.learning_rate, a.buffer_size, a.batch_size, a.target_update_steps) == (
        (128, 128, 128),
        5e-5,
        1_000_000,
        64,
        8192,
    )
    assert (a.gamma, a.epsilon_start, a.epsilon_end, a.epsilon_decay_episodes) == (
        0.99,
        0.75,
        0.1,
        5500,
    )
    assert a.init_std == 1 / 128 and preset("thesis").episodes == 7000
    assert preset("thesis-dqn").agent.method == "dqn"
