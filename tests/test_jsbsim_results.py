"""The agents trained on the T-37 that docs/results/jsbsim/ keeps: each is what its preset and
seed train (configuration, log, meta agree), the fine-tuned one names the file it started
from, and the linearised agent's suite figure is what flying it again gives."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from xrlflight.common import config_io
from xrlflight.flights import jsbsim_transfer as jt
from xrlflight.flights.suites import load_suite
from xrlflight.runs import config
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.warm_start import file_sha256

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "jsbsim"
RUNS = {  # run folder: (preset, episodes)
    "t37-linear": ("jsbsim-linear-autopilot", 6000),
    "t37-nonlinear": ("jsbsim-finetune", 300),
    "t37-nonlinear-scratch": ("jsbsim-autopilot", 1250),
}


@pytest.mark.parametrize("run", sorted(RUNS))
def test_each_kept_run_is_its_preset_and_seed(run):
    preset, episodes = RUNS[run]
    folder = RESULTS / run
    cfg = config_io.load(config.TrainConfig, folder / "config.toml")
    want = config.preset(preset).replace(seed=0, episodes=episodes)
    assert cfg.replace(init_agent="", init_agent_sha256="") == want
    agent = load_agent(folder)
    info = json.loads((folder / "run.json").read_text())
    with open(folder / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == info["episodes"] == agent.meta["episodes"] == episodes
    assert int(rows[-1]["env_steps"]) == info["env_steps"] == agent.meta["env_steps"]
    assert agent.config == cfg and agent.meta["seed"] == 0


def test_the_fine_tuned_run_names_the_linear_agent_it_started_from():
    cfg = config_io.load(config.TrainConfig, RESULTS / "t37-nonlinear" / "config.toml")
    assert cfg.init_agent_sha256 == file_sha256(RESULTS / "t37-linear" / "agent.npz")


def test_the_linear_agents_suite_figure_is_what_flying_it_gives():
    agent = load_agent(RESULTS / "t37-linear")
    kept = json.loads((RESULTS / "t37-linear-jsbsim.json").read_text())["own: jsbsim-linear"]
    flown = jt.summarise(jt.fly_profiles(agent, list(load_suite("pitch-family").profiles)))
    for key in ("theta_error_mean_deg_mean", "theta_error_mean_deg_worst", "altitude_min_m_worst"):
        assert flown[key] == pytest.approx(kept[key], rel=1e-5), key
