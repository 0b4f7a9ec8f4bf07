"""The policy lever that docs/results/manoeuvres/activity/ keeps: the autopilot continued with an
elevator-activity type is what its preset, seed and init agent train, and its suite figures
are what flying it again gives."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from xrlflight.common import config_io
from xrlflight.flights.evaluate import flight_metrics
from xrlflight.flights.flight import fly
from xrlflight.runs import config
from xrlflight.runs.agent_file import SHIPPED_AGENTS, load_agent
from xrlflight.runs.warm_start import file_sha256

HERE = Path(__file__).resolve().parents[1] / "docs" / "results" / "manoeuvres" / "activity"


def test_the_kept_run_is_its_preset_seed_and_init_agent():
    cfg = config_io.load(config.TrainConfig, HERE / "finetune" / "config.toml")
    want = config.preset("autopilot-activity-finetune").replace(seed=0)
    assert cfg.replace(init_agent="", init_agent_sha256="") == want
    assert cfg.init_agent == "autopilot"
    assert cfg.init_agent_sha256 == file_sha256(SHIPPED_AGENTS["autopilot"])
    agent = load_agent(HERE / "finetune")
    with open(HERE / "finetune" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == agent.meta["episodes"] == 1500
    assert agent.q_names[-1] == "elevator activity"


def test_its_suite_figure_is_what_flying_it_gives():
    agent = load_agent(HERE / "finetune")
    kept = json.loads((HERE / "evaluate-suite.json").read_text())["profiles"]
    for row in kept[:2]:  # scenario-1 and scenario-2
        got = flight_metrics(fly(agent, row["name"]))
        for key in ("theta_error_mean_deg", "control_activity_deg_s", "altitude_min_m"):
            assert got[key] == pytest.approx(row[key], rel=1e-6), (row["name"], key)


def test_the_true_gaps_say_which_policy_and_hold_every_share():
    g = json.loads((HERE / "true-gaps.json").read_text())
    assert g["agent"].endswith("activity/finetune") and set(g["holds"]) == {"1", "2"}
    for h in g["holds"].values():
        every = h["decisions_every_gap_above"]
        shares = [every[c] for c in ("0.1", "0.3", "0.6", "1", "2")]
        assert shares == sorted(shares, reverse=True)  # a larger size: fewer decisions clear it
        assert 0 <= h["greedy_steady_share"] <= 1


def test_its_manoeuvre_heads_are_their_preset_on_that_policy_and_carry_their_bounds():
    folder = HERE / "manoeuvres"
    cfg = config_io.load(config.TrainConfig, folder / "config.toml")
    want = config.preset("autopilot-activity-manoeuvres").replace(seed=0)
    assert cfg.replace(init_agent="", init_agent_sha256="") == want
    assert cfg.init_agent_sha256 == file_sha256(HERE / "finetune" / "agent.npz")
    agent = load_agent(folder)
    bounds = json.loads((HERE / "calibration.json").read_text())
    assert agent.meta["manoeuvre_error_bounds"]["horizons"] == bounds["horizons"]
    truth = json.loads((HERE / "verify-suite-1.json").read_text())["truth"]
    assert truth["decisions"] == 22 * 600 and truth["stated_decisions"] <= truth["decisions"]


def test_its_robustness_file_is_the_default_agents_beside_the_pid():
    r = json.loads((HERE / "robustness.json").read_text())
    assert r["agent"] == "activity" and r["controllers"] == ["agent", "PID"]
    assert len(r["profiles"]) == 22 and r["cases"][0]["name"] == r["baseline"] == "nominal"
    nominal = r["cases"][0]["controllers"]["agent"]["summary"]["mean"]["theta_error_mean_deg"]
    kept = json.loads((HERE / "evaluate-suite.json").read_text())["summary"]["mean"]
    assert nominal == pytest.approx(kept["theta_error_mean_deg"], rel=1e-9)


def test_the_turbulence_cases_of_the_default_and_the_first_autopilot():
    """docs/robustness.md reads these files: severe turbulence is lost on 7 profiles by the
    default agent, 18 by the first autopilot and 6 by the PID."""
    folder = HERE.parents[1] / "robustness-turbulence"
    lost = {}
    for agent in ("activity", "autopilot"):
        r = json.loads((folder / f"{agent}.json").read_text())
        assert r["agent"] == agent and r["cases_file"] == "turbulence"
        by = {c["name"]: c["controllers"] for c in r["cases"]}
        assert set(by) == {"nominal", "dryden-light", "dryden-moderate", "dryden-severe"}
        for ctrl in ("agent", "PID"):
            lost[agent, ctrl] = by["dryden-severe"][ctrl]["summary"]["control_lost_count"]
    assert lost == {("activity", "agent"): 7, ("activity", "PID"): 6,
                    ("autopilot", "agent"): 18, ("autopilot", "PID"): 6}
