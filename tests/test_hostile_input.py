"""Issue 24's classes beyond one command line each: caches keyed by content, non-finite figures
as failures, strict JSON, paths inside files relative to the file, a broken pipe, stale
temporary files, a full disk at the lock, and the Gymnasium API's checks."""

import errno
import json
import os
import shutil
import sys

import gymnasium
import numpy as np
import pytest

from xrlflight.cli import main
from xrlflight.common.checks import check_number
from xrlflight.envs.citation import CitationConfig

SMALL_SUITE = 'name = "one"\nprofiles = ["scenario-1"]\n'


def _study(tmp_path, tiny_agent_path):
    run = tmp_path / "study" / "runs" / "g" / "seed_0"
    run.mkdir(parents=True)
    shutil.copy(tiny_agent_path, run / "agent.npz")
    shutil.copy(tiny_agent_path.parent / "run.json", run / "run.json")
    return tmp_path / "study", run


def _truth(study, suite, capsys):
    argv = ["truth", str(study), "--suite", str(suite), "--verify-profiles", "1",
            "--continuations", "2", "--json"]
    rc = main(argv)
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def test_truth_caches_are_keyed_by_content_and_damaged_ones_are_redone(
    tiny_agent_path, tmp_path, capsys
):
    study, run = _study(tmp_path, tiny_agent_path)
    suite = tmp_path / "s.toml"
    suite.write_text(SMALL_SUITE)
    first = _truth(study, suite, capsys)["groups"]["g"]["theta_error_mean_deg"]["mean"]
    stamp = json.loads((run / "truth.json").read_text())["stamp"]
    assert set(stamp) == {"agent_sha256", "suite_sha256", "settings"}
    # The same name, another content: the old numbers must not come back.
    suite.write_text(SMALL_SUITE.replace("scenario-1", "scenario-2"))
    second = _truth(study, suite, capsys)["groups"]["g"]["theta_error_mean_deg"]["mean"]
    assert second != first
    assert json.loads((run / "truth.json").read_text())["stamp"]["suite_sha256"] != (
        stamp["suite_sha256"])
    # Figures of a wrong type in the cache: computed anew, no TypeError.
    cached = json.loads((run / "truth.json").read_text())
    cached["figures"]["theta_error_mean_deg"] = "fast"
    (run / "truth.json").write_text(json.dumps(cached))
    again = _truth(study, suite, capsys)["groups"]["g"]["theta_error_mean_deg"]["mean"]
    assert again == second


def test_truth_on_a_study_it_cannot_write_is_refused_before_the_work(
    tiny_agent_path, tmp_path, monkeypatch, capsys
):
    study, run = _study(tmp_path, tiny_agent_path)
    monkeypatch.setattr(os, "access", lambda path, mode: False)  # read-only, even for root
    assert main(["truth", str(study), "--continuations", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("xrlflight truth: error: ") and "no permission" in err, err
    assert sorted(p.name for p in run.iterdir()) == ["agent.npz", "run.json"]
    assert not (study / "truth.json").exists()


def _strict(text):
    def refuse(token):
        raise AssertionError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_a_diverged_flight_is_a_loss_of_control_and_its_json_is_strict(
    tiny_agent_path, tmp_path, monkeypatch, capsys
):
    from xrlflight.envs import citation_disturbances

    # 1e308 is outside the range a case may ask for (tests/test_input_limits.py); widened
    # here so that a flight diverges and the failure path is seen
    monkeypatch.setitem(citation_disturbances.PERTURBATION_RANGES, "elevator_effectiveness",
                        (0.0, float("inf"), True))
    (tmp_path / "s.toml").write_text(SMALL_SUITE)
    (tmp_path / "c.toml").write_text(
        'name = "x"\nsuite = "s.toml"\nbaseline = "nominal"\n[[case]]\nname = "nominal"\n'
        '[[case]]\nname = "huge"\nelevator_effectiveness = 1e308\n'
    )
    out = tmp_path / "r.json"
    argv = ["robustness", "--agent", str(tiny_agent_path), "--cases", str(tmp_path / "c.toml"),
            "--no-pid", "--no-progress", "--out", str(out)]
    with np.errstate(all="ignore"):
        assert main(argv) == 0
    text = capsys.readouterr().out
    assert "agent under huge (1 of 1; 1 diverged: non-finite figures)" in text, text
    assert "none, under every case" not in text
    data = _strict(out.read_text())
    huge = data["cases"][1]["controllers"]["agent"]
    assert huge["summary"]["control_lost_count"] == 1
    assert huge["summary"]["non_finite_count"] == 1
    assert huge["profiles"][0]["theta_error_mean_deg"] is None
    nominal = data["cases"][0]["controllers"]["agent"]["summary"]
    assert nominal["non_finite_count"] == 0 and nominal["mean"]["theta_error_mean_deg"] > 0
    # and the file is not replaced without --overwrite
    assert main(argv) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_paths_inside_a_suite_or_case_file_are_relative_to_that_file(tmp_path, monkeypatch):
    from xrlflight.flights.robustness import load_case_set
    from xrlflight.flights.suites import load_suite

    (tmp_path / "a").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "a" / "p.csv").write_text("t_s,theta_ref_deg\n0,0\n5,2\n30,2\n")
    (tmp_path / "elsewhere" / "p.csv").write_text("t_s,theta_ref_deg\n0,0\n5,-4\n30,-4\n")
    (tmp_path / "a" / "s.toml").write_text('name = "s"\nprofiles = ["p.csv"]\n')
    (tmp_path / "a" / "c.toml").write_text(
        'name = "x"\nsuite = "s.toml"\nbaseline = "n"\n[[case]]\nname = "n"\n')
    monkeypatch.chdir(tmp_path / "elsewhere")
    (profile,) = load_suite("../a/s.toml").profiles
    assert profile.theta_ref_deg[1] == 2.0  # the suite's own p.csv, not the current folder's
    cases = load_case_set(tmp_path / "a" / "c.toml")
    assert load_suite(cases.suite).profiles == (profile,)
    assert load_suite("pitch-family").digest == load_suite("pitch-family").digest


def test_a_closed_pipe_ends_quietly(monkeypatch, capsys):
    r, w = os.pipe()
    os.close(r)
    stdout = open(w, "w", buffering=1)  # closed below
    monkeypatch.setattr(sys, "stdout", stdout)
    try:
        rc = main(["model", "--no-figures", "--aircraft", "none"])
    finally:
        monkeypatch.undo()
        stdout.close()
    assert rc == 141
    assert capsys.readouterr().err == ""


def test_resume_removes_the_temporary_files_a_killed_writer_left(tmp_path, capsys):
    from test_bad_input import tiny_cfg

    from xrlflight.runs.training import train_run

    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        train_run(tiny_cfg(), run, stop_after_episodes=2, progress=False, log=lambda s: None)
    (run / ".agent.npz.k1ll3d.tmp").write_bytes(b"half an agent")
    (run / ".checkpoint.npz.x.tmp").write_bytes(b"half a checkpoint")
    (run / "mine.tmp").write_text("not the run's")
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0, capsys.readouterr().err
    left = sorted(p.name for p in run.iterdir() if p.name.endswith(".tmp"))
    assert left == ["mine.tmp"]


def test_a_full_disk_at_the_lock_names_it_and_leaves_nothing(tiny_agent_path, tmp_path,
                                                             monkeypatch, capsys):
    def full(*args):
        raise OSError(errno.ENOSPC, "No space left on device")

    out = tmp_path / "figs"
    out.mkdir()
    monkeypatch.setattr(os, "getpid", full)  # the lock file's one write
    rc = main(["verify", "--agent", str(tiny_agent_path), "--out", str(out)])
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert f"{out / '.xrlflight.lock'}: No space left on device" in err, err
    assert list(out.iterdir()) == []  # no empty lock file behind


def test_values_are_named_and_shown_as_given():
    with pytest.raises(ValueError, match=r"^x must be a finite number >= -15 and <= 15, got "
                                         r"15\.0000001$"):
        check_number("x", 15.0000001, low=-15, high=15)
    with pytest.raises(ValueError, match="got nan"):
        check_number("x", float("nan"))
    with pytest.raises(ValueError, match="whole number"):
        check_number("n", 2.5, integer=True)
    assert check_number("x", 15, low=-15, high=15) == 15


def test_the_gymnasium_environments_refuse_what_they_would_ignore():
    with pytest.raises(ValueError, match=r"action_deltas_deg\[0\].*got nan"):
        CitationConfig(action_deltas_deg=(float("nan"), 0.0, 0.1))
    env = gymnasium.make("xrlflight/CitationPitch-v0", config={"episode_s": 10.0}).unwrapped
    assert env.config.episode_s == 10.0  # a dict of settings is read as the configuration
    with pytest.raises(ValueError, match="config.bogus"):
        gymnasium.make("xrlflight/CitationPitch-v0", config={"bogus": 1})
    with pytest.raises(TypeError, match="config must be a CitationConfig"):
        gymnasium.make("xrlflight/CitationPitch-v0", config=3)
    with pytest.raises(ValueError, match="unknown option 'bogus'"):
        env.reset(options={"bogus": 1})
    with pytest.raises(TypeError, match="must be a dict"):
        env.reset(options="notadict")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action True"):
        env.step(True)
    cliff = gymnasium.make("xrlflight/CliffWorld-v0").unwrapped
    with pytest.raises(ValueError, match="unknown option"):
        cliff.reset(options={"profile": 1})


def test_the_jsbsim_environment_renders_and_stays_closed():
    from xrlflight.envs import gym as xg

    env = xg.make("jsbsim", render_mode="ansi")
    env.reset(seed=0)
    env.step(1)
    assert env.render().startswith("t= 0.05s theta=")
    assert xg.make("jsbsim").render() is None
    env.close()
    for call in (lambda: env.step(1), lambda: env.reset(seed=0)):
        with pytest.raises(RuntimeError, match="closed"):
            call()


def test_init_from_is_stored_absolute(tiny_agent_path, monkeypatch):
    import argparse

    from xrlflight.cli.train import load_train_config

    monkeypatch.chdir(tiny_agent_path.parent.parent)
    args = argparse.Namespace(config=None, preset=None, resume=None, seed=None, episodes=None,
                              init_from="run/agent.npz")
    cfg = load_train_config(args)
    assert cfg.init_agent == str(tiny_agent_path.resolve())


def test_the_network_estimate_counts_every_head():
    from xrlflight.agents.drdqn import AgentConfig
    from xrlflight.runs.config import TrainConfig, network_parameters

    cfg = TrainConfig(agent=AgentConfig(hidden=(4,)))
    spec = cfg.spec
    obs, act, heads = len(spec.obs_names), len(spec.action_names), len(spec.reward_types)
    assert network_parameters(cfg.agent, spec) == heads * ((obs + 1) * 4 + 5 * act)
