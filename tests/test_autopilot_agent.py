"""The shipped agents: the autopilot (`--agent autopilot`), produced by the autopilot preset,
flying the family's references it never trained on; `--agent manoeuvres`, that autopilot's
frozen policy with learned manoeuvre values; and the default agent (`--agent activity`), the
autopilot continued with an elevator-activity type, with the manoeuvre values of that policy;
each carries its provenance."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from xrlflight.cli import main
from xrlflight.flights.evaluate import flight_metrics
from xrlflight.flights.flight import fly
from xrlflight.flights.manoeuvre_values import default_horizon, error_bounds
from xrlflight.flights.suites import load_suite
from xrlflight.runs.agent_file import (
    DEFAULT_AGENT,
    SHIPPED_AGENT,
    SHIPPED_AGENTS,
    THESIS_AGENT,
    agent_path,
    load_agent,
    shipped_name,
)
from xrlflight.runs.config import preset
from xrlflight.runs.warm_start import file_sha256

ACTIVITY_RESULTS = Path(__file__).resolve().parents[1] / "docs/results/manoeuvres/activity"
RUN_FILES = ("config.toml", "metrics.csv", "learning_curve.png", "run.json", "evaluation.json",
             "README.md")


@pytest.fixture(scope="module")
def agent():
    return load_agent("autopilot")


def test_the_autopilot_is_the_autopilot_run(agent):
    assert agent.path == SHIPPED_AGENTS["autopilot"]
    assert agent.config == preset("autopilot").replace(seed=0)
    assert agent.meta["episodes"] == preset("autopilot").episodes
    for name in RUN_FILES:
        assert (agent.path.parent / name).is_file(), name
    assert agent.config.env_config.observation == "tracking"


def test_manoeuvres_is_the_autopilot_with_manoeuvre_values(agent):
    m = load_agent("manoeuvres")
    want = preset("autopilot-manoeuvres").replace(seed=0, init_agent="autopilot")
    assert m.config.replace(init_agent_sha256="") == want
    # it started from the shipped autopilot's file, and its policy is that agent's
    assert m.config.init_agent_sha256 == file_sha256(SHIPPED_AGENTS["autopilot"])
    for x, y in zip(jax.tree_util.tree_leaves(m.params),
                    jax.tree_util.tree_leaves(agent.params), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert m.horizons_s == (0.25, 0.5, 1.0) and default_horizon(m) == 1.0
    assert m.meta["episodes"] == want.episodes
    for h in (None, *m.horizons_s):  # calibrated at every horizon it explains
        assert error_bounds(m, h) is not None


def test_the_default_agent_is_the_activity_policy_with_manoeuvre_values():
    """Its policy was continued from the shipped autopilot with the activity type (the
    fine-tune kept in docs/results/manoeuvres/activity/finetune), its manoeuvre heads learned
    on that frozen policy, by their presets and seed 0."""
    default = load_agent()
    assert DEFAULT_AGENT == "activity" and default.path == SHIPPED_AGENT
    finetune = ACTIVITY_RESULTS / "finetune"
    want = preset("autopilot-activity-manoeuvres").replace(seed=0)
    assert default.config.replace(init_agent="", init_agent_sha256="") == want
    assert default.config.init_agent_sha256 == file_sha256(finetune / "agent.npz")
    policy = load_agent(finetune)
    assert policy.config.init_agent == "autopilot"
    assert policy.config.init_agent_sha256 == file_sha256(SHIPPED_AGENTS["autopilot"])
    for x, y in zip(jax.tree_util.tree_leaves(default.params),
                    jax.tree_util.tree_leaves(policy.params), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert default.q_names[-1] == "elevator activity"
    assert default.horizons_s == (0.25, 0.5, 1.0) and default_horizon(default) == 1.0
    assert default.meta["episodes"] == want.episodes
    for h in (None, *default.horizons_s):  # calibrated at every horizon it explains
        assert error_bounds(default, h) is not None
    # the same file as the kept manoeuvre heads, calibrated as docs/results keeps it
    assert file_sha256(SHIPPED_AGENT) == file_sha256(ACTIVITY_RESULTS / "manoeuvres" / "agent.npz")
    for name in RUN_FILES:
        assert (SHIPPED_AGENT.parent / name).is_file(), name


def test_shipped_agents_by_name():
    assert agent_path("thesis") == THESIS_AGENT and agent_path(None) == SHIPPED_AGENT
    assert shipped_name(THESIS_AGENT) == "thesis" and shipped_name("elsewhere.npz") is None
    thesis = load_agent("thesis")
    assert thesis.config == preset("thesis").replace(seed=0)


def test_its_q_values_are_never_positive(agent):
    flight = fly(agent, "scenario-2")
    assert (flight.q <= 0).all()  # every reward type of its task is never positive


@pytest.mark.parametrize("index", [2, 9, 17])
def test_it_flies_unseen_family_profiles(agent, index):
    """Evaluation-seed profiles (never trained on): within the band, above the floor, and
    tracking (the whole suite's table is docs/autopilot.md; bounds here leave margin)."""
    profile = load_suite("pitch-family").profiles[index]
    m = flight_metrics(fly(agent, profile))
    assert m["load_factor_outside_share"] <= 0.02
    assert m["altitude_min_m"] >= 1900.0
    assert m["theta_error_mean_deg"] <= 1.5
    assert m["outside_envelope"] is False


@pytest.mark.parametrize("name", sorted(SHIPPED_AGENTS))
def test_every_shipped_agent_carries_its_run_files(name):
    for file in RUN_FILES:
        assert (SHIPPED_AGENTS[name].parent / file).is_file(), (name, file)


@pytest.mark.parametrize("name", ["activity", "autopilot", "manoeuvres", "t37-linear", "t37",
                                  "c172p-linear", "sacd"])
def test_evaluate_json_matches_the_shipped_evaluation(capsys, name):
    assert main(["evaluate", "--agent", name, "--reference", "scenario-1", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    shipped = json.loads((SHIPPED_AGENTS[name].parent / "evaluation.json").read_text())[
        "scenario-1"]
    for key in ("theta_error_mean_deg", "load_factor_outside_share", "altitude_min_m"):
        assert got[key] == pytest.approx(shipped[key], rel=1e-6), key
    assert np.isfinite(got["theta_nmae"])
