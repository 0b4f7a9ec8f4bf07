"""The SAC-D shapes results (docs/results/sacd/): the policy is the preset's run, the heads
started from that very file (its digest) with the policy frozen, and the figures docs/sacd.md
quotes are those of the result files."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from xrlflight.common.files import file_sha256
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import preset

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs/results/sacd"


def assert_docs_quote_class_cells(evaluation: Path, text: str) -> None:
    """Every class's mean abs theta error, agent / PID, of an evaluate file is in `text`."""
    shapes = json.loads(evaluation.read_text())
    for name, figures in shapes["summary"]["by_class"].items():
        pid = shapes["pid"]["summary"]["by_class"][name]
        cell = (f"{figures['mean']['theta_error_mean_deg']:.3f} / "
                f"{pid['mean']['theta_error_mean_deg']:.3f}")
        assert cell in text, (name, cell)


@pytest.fixture(scope="module")
def agents():
    return load_agent(RESULTS / "policy"), load_agent(RESULTS / "heads")


def test_the_policy_is_the_preset_run_and_the_heads_ride_on_that_file(agents):
    policy, heads = agents
    assert policy.config == preset("autopilot-sacd-shapes").replace(seed=0)
    assert policy.meta["episodes"] == 1000
    assert heads.config.init_agent == "docs/results/sacd/policy"
    assert heads.config.init_agent_sha256 == file_sha256(RESULTS / "policy" / "agent.npz")
    assert heads.config.agent.manoeuvres == preset(
        "autopilot-sacd-shapes-manoeuvres").agent.manoeuvres
    for x, y in zip(jax.tree_util.tree_leaves(policy.params),
                    jax.tree_util.tree_leaves(heads.params), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert set(heads.meta["manoeuvre_error_bounds"]["horizons"]) == {"step", "0.25", "0.5", "1"}


def test_the_docs_quote_the_result_files():
    text = (ROOT / "docs/sacd.md").read_text()
    assert_docs_quote_class_cells(RESULTS / "evaluate-shapes.json", text)
    for flights in ("scenario-1", "scenario-2"):
        truth = json.loads((RESULTS / f"verify-{flights}-1.json").read_text())["truth"]
        assert f"{100 * truth['stated_decision_share']:.1f} %" in text
        assert f"{100 * truth['contradicted_share_stated']:.1f} %" in text


def test_the_lag_levers_are_their_presets_runs_and_the_docs_quote_them():
    import tomllib

    from xrlflight.common import config_io

    # the settings as training writes them (init_std's None as "none");
    # the run predates the settings of training in turbulence, whose defaults (calm training)
    # it flew, and the held temperature, whose default (learned) it had
    want = tomllib.loads(config_io.to_toml(config_io.file_dict(
        preset("autopilot-sacd-shapes-fine").replace(seed=0))))
    assert want["env_config"].pop("training_turbulence_sigma_m_s") == 0.0
    assert want["env_config"].pop("training_turbulent_episode_share") == 1.0
    assert want["env_config"]["perturbations"].pop("turbulent_episode_share") == 1.0
    assert want["agent"]["sacd"].pop("learn_alpha") is True
    assert want["env_config"]["perturbations"].pop("turbulence_sigma_drawn") is False
    assert tomllib.loads((RESULTS / "fine" / "config.toml").read_text()) == want
    combined = load_agent(RESULTS / "fine-nstep")
    assert combined.config == preset("autopilot-sacd-shapes-fine-nstep").replace(seed=0)
    assert combined.meta["episodes"] == 1000
    assert_docs_quote_class_cells(RESULTS / "fine-nstep" / "evaluate-shapes.json",
                                  (ROOT / "docs/sacd.md").read_text())


def test_the_combined_policy_heads_ride_on_that_file_with_the_policy_frozen():
    policy = load_agent(RESULTS / "fine-nstep")
    heads = load_agent(RESULTS / "fine-nstep-heads")
    assert heads.config == preset("autopilot-sacd-shapes-fine-nstep-manoeuvres").replace(
        seed=0, episodes=600, init_agent="docs/results/sacd/fine-nstep",
        init_agent_sha256=file_sha256(RESULTS / "fine-nstep" / "agent.npz"))
    for x, y in zip(jax.tree_util.tree_leaves(policy.params),
                    jax.tree_util.tree_leaves(heads.params), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # calibrated: the bounds in the file are those calibration.json records
    bounds = heads.meta["manoeuvre_error_bounds"]
    assert bounds == json.loads((RESULTS / "fine-nstep-heads" / "calibration.json").read_text())
    assert set(bounds["horizons"]) == {"step", "0.25", "0.5", "1"}
    text = (ROOT / "docs/sacd.md").read_text()
    for flights in ("suite", "scenario-1", "scenario-2"):
        verified = json.loads(
            (RESULTS / "fine-nstep-heads" / f"verify-{flights}-1.json").read_text())
        assert verified["agent"] == "docs/results/sacd/fine-nstep-heads/agent.npz"
        truth = verified["truth"]
        row = (f"| {flights} | {100 * truth['stated_decision_share']:.1f} % | "
               f"{100 * truth['contradicted_share_stated']:.1f} % | "
               f"{100 * truth['greedy_best_share_stated']:.1f} % |")
        assert row in text, row


@pytest.mark.parametrize("run", ["turbulence", "turbulence-moderate", "turbulence-quarter",
                                 "turbulence-held-temperature"])
def test_the_turbulence_runs_continue_the_combined_policy_in_their_presets_air(run):
    agent = load_agent(RESULTS / run)
    assert agent.config == preset(f"autopilot-sacd-{run}-finetune").replace(
        seed=0, init_agent="docs/results/sacd/fine-nstep",
        init_agent_sha256=file_sha256(RESULTS / "fine-nstep" / "agent.npz"))
    assert agent.meta["episodes"] == 300
    assert agent.config.env_config.training_turbulence_sigma_m_s > 0


def _tables():
    """docs/results/sacd/tables.py as a module (it prints the tables docs/sacd.md quotes)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("sacd_tables", RESULTS / "tables.py")
    tables = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tables)
    return tables


def test_the_docs_quote_the_turbulence_table(capsys):
    _tables().turbulence()
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")]
    assert len(rows) == 7  # the header and six runs
    text = (ROOT / "docs/sacd.md").read_text()
    for row in rows:
        assert row in text, row


def test_the_t37_policy_is_its_presets_run_and_its_export_flies_the_nonlinear_aircraft():
    agent = load_agent(RESULTS / "t37-linear")
    assert agent.config == preset("jsbsim-linear-sacd").replace(seed=0)
    assert agent.meta["episodes"] == 500 and agent.spec.name == "jsbsim-linear"
    moved = load_agent(RESULTS / "t37-linear" / "on-nonlinear.npz")
    assert moved.spec.name == "jsbsim" and moved.meta["moved_from"] == "jsbsim-linear"
    for a, b in zip(jax.tree_util.tree_leaves(moved.params),
                    jax.tree_util.tree_leaves(agent.params), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for s in ("shapes", "pitch-family"):
        evaluated = json.loads((RESULTS / "t37-linear" / f"evaluate-{s}.json").read_text())
        assert evaluated["agent"] == "docs/results/sacd/t37-linear/on-nonlinear.npz"
        assert evaluated["pid"]["gains_file"] == "docs/results/jsbsim/pid-t37-linear.toml"


def test_the_docs_quote_the_t37_figures(capsys):
    _tables().t37()
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| SAC-D")]
    assert len(rows) == 2  # its own model and the nonlinear aircraft
    text = (ROOT / "docs/sacd.md").read_text()
    for row in rows:
        assert row in text, row
    assert_docs_quote_class_cells(RESULTS / "t37-linear" / "evaluate-shapes.json", text)
