"""`xrlflight demo --aircraft jsbsim|jsbsim-linear`: the agent's task moved to the JSBSim
T-37, flown through the thesis scenarios and explained; verification there in realised mode
only, and on the nonlinear aircraft only when asked for."""

from __future__ import annotations

import dataclasses
import json

import pytest

from xrlflight.cli import main
from xrlflight.demo import NONLINEAR_NOT_VERIFIED, format_demo, run_demo, within_flight
from xrlflight.runs.agent_file import load_agent

SCENARIOS = ("scenario-1", "scenario-2")


def run_cli(argv, capsys):
    capsys.readouterr()
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_demo_on_the_nonlinear_aircraft(tiny_agent_path, tmp_path, capsys):
    out = tmp_path / "demo"
    rc, text, err = run_cli(["demo", "--agent", str(tiny_agent_path), "--aircraft", "jsbsim",
                             "--out", str(out), "--no-figures"], capsys)
    assert rc == 0, err
    # the moved agent, exported and flown from its file, keeps its weights' training meta
    own = load_agent(tiny_agent_path)
    moved = load_agent(out / "agent.npz")
    assert moved.spec.name == "jsbsim" and moved.meta["moved_from"] == "citation"
    assert moved.meta["seed"] == own.meta["seed"] and moved.meta["episodes"] == own.meta["episodes"]
    for ref in SCENARIOS:
        rep = json.loads((out / ref / "explain.json").read_text())
        assert rep["schema"] == "xrlflight-explain/1" and (out / ref / "report.html").is_file()
        assert f"{ref}:" in text
    assert "aircraft: jsbsim, pitch tracking on the JSBSim T37 (nonlinear" in text
    assert "how it flew, here and on its own environment:" in text
    assert text.count(" here |theta err| mean ") == 2 and text.count(" own  |theta err| ") == 2
    # not verified by default, and the output says why and how to verify anyway
    assert f"verdicts not checked ({NONLINEAR_NOT_VERIFIED})" in text
    assert "--verify-mode realised" in text and "not verified" in text
    assert str(out / "agent.npz") in text


def test_demo_on_the_linearised_aircraft_verifies_expected_values(tiny_agent_path, tmp_path):
    out = run_demo(load_agent(tiny_agent_path), tmp_path / "demo", aircraft="jsbsim-linear",
                   figures=False, scenarios=("scenario-2",), continuations=2)
    sc = out.scenarios[0]
    assert sc.verified and sc.verify_target.startswith("expected")
    assert out.aircraft_title.startswith("pitch tracking on the JSBSim T37 linearised")
    out = run_demo(load_agent(tiny_agent_path), tmp_path / "demo2", aircraft="jsbsim-linear",
                   figures=False, scenarios=("scenario-2",), verify_mode="realised")
    sc = out.scenarios[0]
    assert sc.verified and sc.verify_target == "realised in this flight"
    assert out.aircraft_title.startswith("pitch tracking on the JSBSim T37 linearised")
    text = format_demo(out)
    assert "verdicts checked by simulation against the values realised in this flight" in text
    assert "aircraft: jsbsim-linear" in text


def short(agent, episode_s: float):
    cfg = agent.config
    return dataclasses.replace(agent, config=cfg.replace(
        env_config=dataclasses.replace(cfg.env_config, episode_s=episode_s)))


def test_realised_verification_on_the_nonlinear_aircraft_when_asked(tiny_agent_path, tmp_path):
    # 4.5 s flights (90 decisions) keep the re-simulation short: the thesis's instants and
    # segments after the end are left out, the one across it is cut there.
    agent = short(load_agent(tiny_agent_path), 4.5)
    out = run_demo(agent, tmp_path / "demo", aircraft="jsbsim", verify_mode="realised",
                   figures=False, scenarios=("scenario-1",))
    sc = out.scenarios[0]
    assert sc.verified and sc.verify_target == "realised in this flight" and sc.n_comparisons
    assert [i["t_requested_s"] for i in sc.explain["instants"]] == [2.5, 4.2]
    assert [(s["t_start_s"], s["t_end_s"]) for s in sc.explain["segments"]] == [(0, 4), (4, 4.5)]
    assert out.verify_note is None and sc.flight_row["flown_s"] == pytest.approx(4.5)


def test_expected_mode_is_refused_for_a_task_without_continuations(monkeypatch):
    from xrlflight.demo import demo_verification
    from xrlflight.envs import registry

    assert demo_verification("jsbsim-linear", True, None) == (True, "expected", None)
    assert demo_verification("jsbsim", True, "expected") == (True, "expected", None)
    assert demo_verification("jsbsim", True, None) == (False, "expected", NONLINEAR_NOT_VERIFIED)
    bare = dataclasses.replace(registry.entry("jsbsim-linear"), continuations=None)
    monkeypatch.setitem(registry._REGISTRY, "jsbsim-linear", bare)
    with pytest.raises(ValueError, match="defines no continuations"):
        demo_verification("jsbsim-linear", True, "expected")
    assert demo_verification("jsbsim-linear", True, None) == (True, "realised", None)


def test_within_flight_keeps_what_a_full_flight_has():
    from types import SimpleNamespace

    full = SimpleNamespace(n_steps=600, dt_s=0.05)
    segs = ((0.0, 4.0), (4.0, 15.0), (15.0, 30.0))
    assert within_flight(full, (2.5, 12.0), segs) == ((2.5, 12.0), segs)
    early = SimpleNamespace(n_steps=200, dt_s=0.05)  # ended at 10 s
    assert within_flight(early, (2.5, 12.0), segs) == ((2.5,), ((0.0, 4.0), (4.0, 10.0)))
    # shorter than every marked instant (ended at 2 s): its decisions at 1/4, 1/2, 3/4
    short = SimpleNamespace(n_steps=40, dt_s=0.05)
    instants, cut = within_flight(short, (2.5, 12.0), segs)
    assert instants == pytest.approx((0.5, 1.0, 1.5)) and cut == ((0.0, 2.0),)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--aircraft", "citation9"],
         "unknown aircraft 'citation9' for the demo; known: own, jsbsim, jsbsim-linear"),
    ],
)
def test_bad_aircraft_options_are_refused_before_anything_runs(argv, message, tmp_path, capsys):
    rc, _, err = run_cli(["demo", "--out", str(tmp_path / "out"), *argv], capsys)
    assert rc == 2 and err.startswith("xrlflight demo: error: ") and message in err
    assert not (tmp_path / "out").exists()

