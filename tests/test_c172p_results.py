"""The Cessna 172 autopilot that docs/results/c172p/ keeps and the package ships: it is what its
preset and seed train (configuration, log, meta agree), the shipped file is the kept one, and
its suite figures are what flying it again gives, beside the PID it was compared with."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from xrlflight.common import config_io
from xrlflight.flights import jsbsim_transfer as jt
from xrlflight.flights.suites import load_suite
from xrlflight.runs import config
from xrlflight.runs.agent_file import SHIPPED_AGENTS, load_agent
from xrlflight.runs.warm_start import file_sha256

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "c172p"
RUN = RESULTS / "c172p-linear"


def test_the_kept_run_is_its_preset_and_seed():
    cfg = config_io.load(config.TrainConfig, RUN / "config.toml")
    assert cfg == config.preset("c172p-linear-autopilot").replace(seed=0, episodes=6000)
    agent = load_agent(RUN)
    info = json.loads((RUN / "run.json").read_text())
    with open(RUN / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == info["episodes"] == agent.meta["episodes"] == 6000
    assert int(rows[-1]["env_steps"]) == info["env_steps"] == agent.meta["env_steps"]
    assert agent.config == cfg and agent.meta["seed"] == 0


def test_the_shipped_agent_is_the_kept_one():
    assert file_sha256(SHIPPED_AGENTS["c172p-linear"]) == file_sha256(RUN / "agent.npz")


def test_its_suite_figure_is_what_flying_it_gives_and_it_flies_the_172_not_the_t37():
    agent = load_agent(RUN)
    kept = json.loads((RESULTS / "c172p-linear-jsbsim.json").read_text())
    assert list(kept) == ["own: c172p-linear", "c172p"]
    flown = jt.summarise(jt.fly_profiles(agent, list(load_suite("pitch-family").profiles)))
    for key in ("theta_error_mean_deg_mean", "theta_error_mean_deg_worst", "altitude_min_m_worst"):
        assert flown[key] == pytest.approx(kept["own: c172p-linear"][key], rel=1e-5), key
    evaluated = json.loads((RESULTS / "evaluate-c172p-linear.json").read_text())
    assert evaluated["summary"]["mean"]["theta_error_mean_deg"] == pytest.approx(
        flown["theta_error_mean_deg_mean"], rel=1e-5)
    assert evaluated["pid"]["gains_file"].endswith("pid-c172p-linear.toml")
