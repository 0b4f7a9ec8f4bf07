"""Issue 24's shared mechanisms: one bound for every size-like option, one range check for
every perturbation, a destination checked writable (and with room) before the work, and a
failed read never worded as a failed write."""

import argparse
import errno
import os
import re
from types import SimpleNamespace

import pytest

from xrlflight.cli import common, main
from xrlflight.cli.main import build_parser
from xrlflight.common.checks import as_given

SMALL_SUITE = 'name = "one"\nprofiles = ["scenario-1"]\n'


def _jsbsim_argv(tmp_path, agent, export):
    (tmp_path / "one.toml").write_text(SMALL_SUITE)
    return ["jsbsim", "--agent", str(agent), "--suite", str(tmp_path / "one.toml"),
            "--export", str(export)]


def _no_flights(monkeypatch):
    from xrlflight.flights import jsbsim_transfer

    def fly(*args, **kwargs):
        raise AssertionError("flown before the destination was checked")

    monkeypatch.setattr(jsbsim_transfer, "fly_profiles", fly)


def test_jsbsim_export_to_a_full_disk_is_refused_before_the_flights(
    tiny_agent_path, tmp_path, monkeypatch, capsys
):
    _no_flights(monkeypatch)
    real = os.statvfs

    def statvfs(path):
        s = real(path)
        return SimpleNamespace(f_bavail=3, f_frsize=s.f_frsize)  # three blocks free

    monkeypatch.setattr(os, "statvfs", statvfs)
    export = tmp_path / "out" / "moved.npz"
    assert main(_jsbsim_argv(tmp_path, tiny_agent_path, export)) == 2
    err = capsys.readouterr().err
    assert err.startswith("xrlflight jsbsim: error: --export ") and err.count("\n") == 1, err
    assert "the disk is full" in err and "free space or choose another place" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.toml"]  # nothing written


def test_jsbsim_export_where_no_file_can_be_made_is_refused_before_the_flights(
    tiny_agent_path, tmp_path, monkeypatch, capsys
):
    from xrlflight.common import files

    _no_flights(monkeypatch)

    def mkstemp(prefix="", suffix="", dir=None):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(files.tempfile, "mkstemp", mkstemp)
    export = tmp_path / "moved.npz"
    assert main(_jsbsim_argv(tmp_path, tiny_agent_path, export)) == 2
    err = capsys.readouterr().err
    assert err == (f"xrlflight jsbsim: error: --export {export}: cannot write in {tmp_path} "
                   "(Permission denied); choose another place, or fix the folder's "
                   "permissions\n")


def test_a_folder_where_no_lock_file_can_be_made_is_named_not_called_in_use(
    tmp_path, monkeypatch
):
    from xrlflight.common import files

    def no_files(path, mode="r"):
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(path))

    monkeypatch.setattr(files, "open", no_files, raising=False)
    with pytest.raises(FileNotFoundError) as info:
        with files.folder_lock(tmp_path):
            pass
    assert info.value.filename == str(tmp_path / files.LOCK_FILE)


def test_a_failed_read_during_training_is_not_called_a_failed_write(tmp_path):
    from xrlflight.runs.training import write_error

    run = tmp_path / "run"
    folder = SimpleNamespace(out=run, checkpoint_episode=2)
    elsewhere = tmp_path / "start" / "agent.npz"
    for err, verb in [
        (PermissionError(errno.EACCES, "Permission denied", str(elsewhere)), "read"),
        (FileNotFoundError(errno.ENOENT, "No such file or directory", str(run / "x")), "read"),
        (OSError(errno.ENOSPC, "No space left on device", str(run / "checkpoint.npz")),
         "write"),
        (PermissionError(errno.EACCES, "Permission denied", str(run / "agent.npz")), "write"),
    ]:
        msg = str(write_error(err, [folder], 4))
        assert msg.startswith(f"could not {verb} {err.filename} ("), msg
        assert "previous checkpoint (episode 2)" in msg
@pytest.mark.parametrize(
    ("field", "inside", "outside"),
    [("elevator_effectiveness", 10.0, 10.5), ("pitch_stiffness_scale", 10.0, 1e308),
     ("pitch_damping_scale", 0.01, 11.0), ("q_noise_deg_s", 10.0, 10.1),
     ("theta_noise_deg", 0.0, 1e9), ("gust_amplitude_m_s", -30.0, -31.0),
     ("gust_start_s", 3600.0, 3601.0), ("gust_length_m", 10_000.0, 1e300),
     ("turbulence_sigma_m_s", 10.0, 50.0), ("turbulence_scale_length_m", 1.0, 1e12)],
)
def test_perturbations_are_finite_and_in_range(field, inside, outside):
    from xrlflight.envs.citation_disturbances import Perturbations

    assert getattr(Perturbations(**{field: inside}), field) == inside
    shown = re.escape(as_given(outside))  # 1e+308, 11 (a whole float without its .0)
    with pytest.raises(ValueError, match=rf"^perturbations\.{field} must be a finite number "
                                         rf".*, got {shown}$"):
        Perturbations(**{field: outside})


def _options():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command, p in sub.choices.items():
        for action in p._actions:
            yield command, action


def test_every_whole_number_option_has_a_bound_from_cli_common():
    """No option of any command parses a bare int: each takes a type of cli.common, whose
    upper bound says what it protects (seeds, runs, episodes, workers, profiles, rows)."""
    bare = [f"{c} {a.option_strings[0]}" for c, a in _options() if a.type is int]
    assert bare == []
    counts = {"--runs", "--episodes", "--undertrained-episode", "--workers", "--vectorize",
              "--continuations", "--verify-profiles", "--seed", "--first-seed", "--top"}
    seen = set()
    for _command, action in _options():
        if action.nargs != 0 and action.option_strings[:1] and action.option_strings[0] in counts:
            seen.add(action.option_strings[0])
            with pytest.raises(argparse.ArgumentTypeError, match="must be at most"):
                action.type(str(10**12))
    assert seen == counts


def test_the_bounds_agree_with_the_limits_they_stand_for():
    from xrlflight.flights.suites import MAX_SUITE_PROFILES
    from xrlflight.runs.config import SEED_LIMIT
    from xrlflight.studies.plan import MAX_SEEDS

    assert common.MAX_RUNS == MAX_SEEDS
    assert common.MAX_PROFILES == MAX_SUITE_PROFILES
    assert common.seed_int(str(SEED_LIMIT - 1)) == SEED_LIMIT - 1
    assert common.episodes_int("7000") == 7000


def test_episodes_past_the_trainers_step_counter_are_refused():
    from xrlflight.common.config_io import ConfigError
    from xrlflight.runs.config import TrainConfig

    spec = TrainConfig().spec
    most = (2**31 - 1) // spec.max_steps
    assert TrainConfig(episodes=most).episodes == most
    with pytest.raises(ConfigError, match=f"episodes {most + 1}: .*at most {most:,} episodes"):
        TrainConfig(episodes=most + 1)


def test_calibrate_refuses_an_agent_file_it_could_not_rewrite_before_the_flights(
    tiny_agent_path, tmp_path, monkeypatch, capsys
):
    import shutil

    from xrlflight.common import files
    from xrlflight.flights import calibration

    agent = tmp_path / "agent.npz"
    shutil.copy(tiny_agent_path, agent)

    def measure(*args, **kwargs):
        raise AssertionError("flown before the agent file was checked")

    def mkstemp(prefix="", suffix="", dir=None):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(calibration, "measure_bounds", measure)
    monkeypatch.setattr(files.tempfile, "mkstemp", mkstemp)
    assert main(["calibrate", str(agent)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"xrlflight calibrate: error: AGENT {agent}: cannot write in "), err
    assert agent.read_bytes() == tiny_agent_path.read_bytes()
