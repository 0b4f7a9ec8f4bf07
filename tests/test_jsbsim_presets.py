"""The training presets of the JSBSim tasks: the autopilot's task and agent on the T-37,
nonlinear (`jsbsim-autopilot`) and linearised (`jsbsim-linear-autopilot`)."""

from __future__ import annotations

import dataclasses

import pytest

from xrlflight.cli import main
from xrlflight.common import config_io
from xrlflight.runs import config
from xrlflight.runs.agent_file import load_agent

JSBSIM_PRESETS = {"jsbsim-autopilot": "jsbsim", "jsbsim-linear-autopilot": "jsbsim-linear"}


@pytest.mark.parametrize("name", sorted(JSBSIM_PRESETS))
def test_jsbsim_presets_build_the_autopilot_task_on_the_t37(name):
    cfg = config.preset(name)
    autopilot = config.preset("autopilot")
    env = config.make_env(cfg)  # trims the aircraft (the linear task: also linearises it)
    assert cfg.env == JSBSIM_PRESETS[name] and env.spec.name == cfg.env
    assert "T37" in env.spec.title
    # the autopilot's task: reference family, tracking observation, gradual rewards, ...
    task = autopilot.env_config
    assert cfg.env_config.reference == "family" and cfg.env_config.observation == "tracking"
    assert cfg.env_config.reward.shape == "gradual" and cfg.env_config.reward.magnification == 1
    for f in dataclasses.fields(cfg.env_config):
        if hasattr(task, f.name):
            assert getattr(cfg.env_config, f.name) == getattr(task, f.name), f.name
    # ... and its agent (decomposed Double DQN, sign-bounded heads) and schedule
    assert cfg.agent == autopilot.agent and cfg.agent.double_q and cfg.agent.bounded_heads
    assert cfg.episodes == autopilot.episodes


def test_a_preset_name_not_known_names_the_jsbsim_presets(tmp_path, capsys):
    with pytest.raises(config_io.ConfigError, match="jsbsim-linear-autopilot"):
        config.preset("jsbsim-autopilto")
    rc = main(["train", "--preset", "jsbsim-autopilto", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 2 and "unknown preset 'jsbsim-autopilto'" in err and "jsbsim-autopilot" in err
    assert not (tmp_path / "run").exists()


def test_train_cli_on_the_linear_preset(tmp_path, monkeypatch, capsys):
    # The preset as shipped, with a small network and buffer so the test takes seconds: the
    # task, the agent's other settings and the CLI path are the preset's.
    name = "jsbsim-linear-autopilot"
    shipped = config.preset(name)
    small = dataclasses.replace(shipped.agent, hidden=(16,), buffer_size=3000,
                                learning_starts=300, target_update_steps=400)
    monkeypatch.setitem(config.PRESETS, name, dataclasses.replace(shipped, agent=small))
    out = tmp_path / "run"
    rc = main(["train", "--preset", name, "--episodes", "2", "--out", str(out), "--no-progress"])
    text = capsys.readouterr().out
    assert rc == 0 and "trained 2 episodes (1,200 steps)" in text
    written = config_io.load(config.TrainConfig, out / "config.toml")
    assert written == dataclasses.replace(shipped, agent=small, episodes=2)
    agent = load_agent(out / "agent.npz")
    assert agent.spec.name == "jsbsim-linear" and agent.config.env_config.observation == "tracking"


def test_the_sacd_preset_flies_the_combined_sacd_task_on_the_linear_t37():
    # The Citation's combined SAC-D preset (rate command, shapes family, lookahead, fine pitch
    # error, 4-step targets) with the aircraft alone changed, at 500 of its 1000 episodes.
    cfg = config.preset("jsbsim-linear-sacd")
    citation = config.preset("autopilot-sacd-shapes-fine-nstep")
    assert cfg.env == "jsbsim-linear" and cfg.episodes == 500
    assert cfg.agent == citation.agent and cfg.agent.method == "sacd" and cfg.agent.n_step == 4
    task = citation.env_config
    for f in dataclasses.fields(cfg.env_config):
        if hasattr(task, f.name):
            assert getattr(cfg.env_config, f.name) == getattr(task, f.name), f.name
    spec = cfg.spec
    assert "T37" in spec.title and spec.continuous_action.unit == "deg/s"
    assert spec.continuous_action.low == (-2.0,) and spec.continuous_action.high == (2.0,)
    assert spec.obs_names[-1] == "theta_error_fine" and "theta_ref_in_4s" in spec.obs_names


def test_the_sacd_preset_round_trips_through_its_file(tmp_path):
    cfg = config.preset("jsbsim-linear-sacd")
    path = config_io.save(cfg, tmp_path / "config.toml")
    assert config_io.load(config.TrainConfig, path) == cfg
