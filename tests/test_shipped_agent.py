"""The shipped thesis agent (`--agent thesis`): produced by the thesis preset, flying as the
thesis requires."""

import json

import pytest

from xrlflight.cli import main
from xrlflight.flights.evaluate import flight_metrics
from xrlflight.flights.flight import fly
from xrlflight.runs.agent_file import THESIS_AGENT, load_agent
from xrlflight.runs.config import preset


@pytest.fixture(scope="module")
def agent():
    return load_agent("thesis")


def test_shipped_agent_is_the_thesis_run(agent):
    assert agent.path == THESIS_AGENT
    assert agent.config == preset("thesis").replace(seed=0)
    assert agent.meta["episodes"] == 7000 and agent.meta["env_steps"] == 4_200_000
    for name in ("config.toml", "metrics.csv", "learning_curve.png", "run.json", "evaluation.json"):
        assert (THESIS_AGENT.parent / name).is_file()


def test_scenario_1_requirements(agent):
    m = flight_metrics(fly(agent, "scenario-1"))
    assert m["load_factor_outside_share"] <= 0.02
    assert m["t_below_1915_s"] is None and m["altitude_min_m"] >= 1915
    assert m["theta_error_below_1deg_share"] >= 0.60


def test_scenario_2_requirements(agent):
    m = flight_metrics(fly(agent, "scenario-2"))
    assert m["altitude_min_m"] >= 1898
    assert m["load_factor_outside_share"] <= 0.02


def test_evaluate_json_keys_and_shipped_numbers(capsys):
    assert main(["evaluate", "--agent", "thesis", "--reference", "scenario-2", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    nine = [
        "theta_error_mean_deg", "theta_error_max_deg", "theta_error_below_1deg_share",
        "load_factor_min_g", "load_factor_max_g", "load_factor_outside_share",
        "altitude_min_m", "t_below_1915_s", "t_below_1900_s",
    ]
    assert list(got)[:9] == nine  # then the envelope keys (tests/test_envelope.py)
    shipped = json.loads((THESIS_AGENT.parent / "evaluation.json").read_text())["scenario-2"]
    assert {k: got[k] for k in nine} == pytest.approx(shipped)


def _run_folders():
    from pathlib import Path

    from xrlflight.runs.agent_file import SHIPPED_AGENTS

    root = Path(__file__).resolve().parents[1]
    shipped = {f.parent for f in SHIPPED_AGENTS.values()}
    kept = {c.parent for c in (root / "docs" / "results").rglob("config.toml")}
    return sorted(d for d in shipped | kept if (d / "config.toml").is_file()
                  and (d / "agent.npz").is_file())


@pytest.mark.parametrize("folder", _run_folders(), ids=lambda d: f"{d.parent.name}/{d.name}")
def test_a_run_folders_config_file_is_the_configuration_it_trained(folder):
    # `train --config FOLDER/config.toml` must train what the run trained: the file reads back
    # as the configuration its agent file holds (init_std's None included).
    from xrlflight.common import config_io
    from xrlflight.runs.config import TrainConfig

    assert config_io.load(TrainConfig, folder / "config.toml") == load_agent(folder).config
