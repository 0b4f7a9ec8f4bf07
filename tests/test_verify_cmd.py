"""`xrlflight verify` end to end on a small real agent."""

import json

import numpy as np
import pytest

from xrlflight.cli import main
from xrlflight.flights.flight import fly
from xrlflight.flights.verify import verify_flight
from xrlflight.flights.verify_report import comparisons, summarise
from xrlflight.runs.agent_file import load_agent


@pytest.fixture(scope="module")
def verified(tiny_agent_path):
    agent = load_agent(tiny_agent_path)
    flight = fly(agent, "scenario-1")
    return agent, flight, verify_flight(agent, flight)


def test_greedy_values_from_the_flight_equal_rolled_out_values(verified):
    """verify_flight gets the greedy action's values from the recorded flight by a backward
    recursion; rolling those (state, action) pairs out explicitly must give the same."""
    import jax

    from xrlflight.flights.verify import realised_q

    agent, flight, v = verified
    steps = np.array([0, 1, 250, 598, 599])
    states = jax.tree_util.tree_map(lambda a: np.asarray(a)[steps], flight.states)
    rolled = realised_q(flight.env, agent.params, states, flight.action[steps], 0.99, 600)
    np.testing.assert_allclose(
        v.realised[steps, flight.action[steps]], rolled, rtol=1e-4, atol=1e-3
    )


def test_summary_definitions(verified):
    _, _, v = verified
    s = summarise(v)
    steps, alts, d_pred, _ = comparisons(v.predicted, v.greedy)
    assert s["n_comparisons"] == 2 * v.predicted.shape[0] == steps.size
    err = np.abs(v.predicted[..., 0] - v.realised[..., 0])
    assert s["per_type"]["theta tracking"]["q_abs_error_mean"] == pytest.approx(err.mean())
    assert s["per_type"]["theta tracking"]["q_abs_error_max"] == pytest.approx(err.max())
    best = v.realised.sum(-1).argmax(-1)
    assert s["greedy_is_best_realised_share"] == pytest.approx(np.mean(best == v.greedy))
    for item in s["contradicted"]:
        assert item["action"] != item["vs_action"] and item["why"]


def test_verify_command_json_and_figures(tiny_agent_path, tmp_path, capsys):
    assert (
        main(
            [
                "verify",
                "--agent",
                str(tiny_agent_path),
                "--reference",
                "scenario-2",
                "--json",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    s = json.loads(capsys.readouterr().out)
    assert s["schema"] == "xrlflight-verify/2" and s["n_decisions"] == 600
    assert s["aircraft"].startswith("Cessna Citation 500")  # every output names the aircraft
    assert set(s["per_type"]) == {"theta tracking", "load factor", "altitude"}
    # both targets: the expected one first (the viewer's verdicts), the realised one beside
    assert s["mode"] == "expected" and s["continuations"] == 16
    realised = s["other_modes"]["realised"]
    assert realised["mode"] == "realised" and realised["n_decisions"] == 600
    for summary in (s, realised):
        t = summary["truth"]
        assert t["decisions"] == 600 and 0 <= t["contradicted_share"] <= 1
        assert set(t["per_type"]["altitude"]["calibration"]) == {"slope", "intercept", "r2", "n"}
        assert all("truth" in band for band in summary["by_altitude"] if band["decisions"])
    for name in ("verify_scatter.png", "verify_error_over_time.png"):
        assert (tmp_path / name).stat().st_size > 5000


def test_verify_missing_agent(tmp_path, capsys):
    assert main(["verify", "--agent", str(tmp_path / "none.npz")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_explain_shows_realised_rdx_beside_predicted(tiny_agent_path, capsys):
    assert (
        main(
            [
                "explain",
                "--agent",
                str(tiny_agent_path),
                "--reference",
                "scenario-2",
                "--at",
                "20.6",
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["verified"] is True
    agent = load_agent(tiny_agent_path)
    flight = fly(agent, "scenario-2")
    v = verify_flight(agent, flight)
    inst = report["instants"][0]
    k, g = inst["step"], inst["greedy_action"]
    for c in inst["comparisons"]:
        want = v.realised[k, g] - v.realised[k, c["vs_action"]]
        np.testing.assert_allclose(c["rdx_realised"], want, rtol=1e-6, atol=1e-9)
        assert isinstance(c["contradicted"], bool)
        assert (c["contradiction"] is None) == (not c["contradicted"])
    assert (
        main(["explain", "--agent", str(tiny_agent_path), "--at", "20.6", "--json", "--no-verify"])
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert (
        report["verified"] is False
        and "rdx_realised" not in report["instants"][0]["comparisons"][0]
    )


SMALL_SUITE = """
name = "two"
profiles = ["scenario-1"]
[random]
first_seed = 100000
last_seed = 100000
"""


def test_verify_a_suite_pools_every_profile(tiny_agent_path, tmp_path, capsys):
    suite = tmp_path / "two.toml"
    suite.write_text(SMALL_SUITE)
    argv = ["verify", "--agent", str(tiny_agent_path), "--suite", str(suite), "--json",
            "--mode", "expected", "--continuations", "2"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["schema"] == "xrlflight-verify-suite/1" and s["suite"] == "two"
    assert s["aircraft"].startswith("Cessna Citation 500")
    assert [r["name"] for r in s["profiles"]] == ["scenario-1", "random-100000"]
    assert s["truth"]["decisions"] == 1200
    assert sum(b["truth"]["decisions"] for b in s["by_altitude"]) == 1200
    assert main(["verify", "--agent", str(tiny_agent_path), "--suite", str(suite),
                 "--mode", "realised"]) == 0
    text = capsys.readouterr().out
    assert "all profiles pooled" in text and "realised values" in text
    assert "on the Cessna Citation 500" in text


def test_truth_table_of_a_study_folder(tiny_agent_path, tmp_path, capsys):
    import shutil

    suite = tmp_path / "two.toml"
    suite.write_text(SMALL_SUITE)
    run = tmp_path / "study" / "runs" / "g" / "seed_0"
    run.mkdir(parents=True)
    shutil.copy(tiny_agent_path, run / "agent.npz")
    shutil.copy(tiny_agent_path.parent / "run.json", run / "run.json")
    argv = ["truth", str(tmp_path / "study"), "--suite", str(suite), "--verify-profiles", "1",
            "--continuations", "2", "--json"]
    assert main(argv) == 0
    t = json.loads(capsys.readouterr().out)
    row = t["groups"]["g"]
    assert row["runs"] == 1 and 0 <= row["contradicted_share"]["mean"] <= 1
    assert (run / "truth.json").is_file() and (tmp_path / "study" / "truth.md").is_file()
    cached = (run / "truth.json").read_text()
    assert main(argv) == 0  # the run's figures are read back, not recomputed
    assert (run / "truth.json").read_text() == cached
    capsys.readouterr()
    assert main(["truth", str(tmp_path / "nowhere")]) == 2
    assert "no such study folder" in capsys.readouterr().err


def test_altitude_bands_come_from_the_spec():
    from xrlflight.envs import registry
    from xrlflight.flights.verify_report import altitude_bands_of

    assert altitude_bands_of(registry.env_spec("citation")) == (
        (-np.inf, 1915.0), (1915.0, 1950.0), (1950.0, np.inf))  # the thesis's break at 1915 m
    low, mid, high = altitude_bands_of(registry.env_spec("c172p-linear"))
    assert mid == (1415.0, 1450.0)  # the Cessna 172's own floor and break, not the Citation's
    assert altitude_bands_of(registry.env_spec("cliffworld")) == ((-np.inf, np.inf),)
