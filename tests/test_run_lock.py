"""The one folder lock (common.files.folder_lock): a second process writing the same folder is
refused at once, by `train`, the study's trainers, `report`, `verify`, `cliffworld` and
`demo`; the lock goes with the process that holds it, a crash included."""

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
from tiny_configs import tiny_agent

from xrlflight.cli import main
from xrlflight.common import config_io, files
from xrlflight.common.files import LOCK_FILE, FolderInUseError, folder_lock
from xrlflight.runs.config import TrainConfig
from xrlflight.studies import state, tasks, vector
from xrlflight.studies.plan import RunSpec

HOLD = """
import sys
from xrlflight.common.files import folder_lock
with folder_lock(sys.argv[1]):
    print("held", flush=True)
    sys.stdin.readline()  # until the test closes our stdin
"""


def tiny_cfg(**kw):
    base = dict(episodes=4, seed=1, chunk_episodes=2, checkpoint_every_episodes=2,
                agent=tiny_agent(epsilon_decay_episodes=4))
    return TrainConfig(**(base | kw))


@contextlib.contextmanager
def held_by_another_process(folder: Path):
    """`folder` locked by a separate Python process while the block runs (it then lets go
    and ends); yields the process."""
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "held"
        yield p
    finally:
        p.stdin.close()
        try:
            p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        p.stdout.close()


def test_train_and_the_studies_share_one_lock():
    assert tasks.folder_lock is files.folder_lock and vector.folder_lock is files.folder_lock
    assert not hasattr(state, "run_lock")


def test_a_second_train_is_refused_while_another_process_writes(tmp_path, capsys):
    config_io.save(tiny_cfg(), tmp_path / "tiny.toml")
    run = tmp_path / "r"
    with held_by_another_process(run) as holder:
        rc = main(["train", "--config", str(tmp_path / "tiny.toml"), "--seed", "2", "--out",
                   str(run), "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2, err
        assert err == (
            f"xrlflight train: error: {run} is in use: another process (pid {holder.pid}) is "
            "writing it; wait until it is done, or choose another folder\n"
        )
        assert sorted(p.name for p in run.iterdir()) == [LOCK_FILE]  # nothing written


def test_two_trains_started_together_never_mix(tmp_path):
    """The reported case: `train --seed 1 --out r &` and `train --seed 2 --out r &`."""
    config_io.save(tiny_cfg(), tmp_path / "tiny.toml")
    run = tmp_path / "r"
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "xrlflight.cli", "train", "--config",
             str(tmp_path / "tiny.toml"), "--seed", str(seed), "--out", str(run),
             "--no-progress"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        for seed in (1, 2)
    ]
    results = [(p.wait(timeout=300), p.stdout.read(), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(rc for rc, _, _ in results)
    assert codes == [0, 2], results
    loser = next(err for rc, _, err in results if rc == 2)
    assert "is in use: another process" in loser or "already holds a run" in loser, loser
    winner = 1 + [rc for rc, _, _ in results].index(0)
    assert config_io.load(TrainConfig, run / "config.toml").seed == winner
    lines = (run / "metrics.csv").read_text().splitlines()
    assert [int(x.split(",")[0]) for x in lines[1:]] == [1, 2, 3, 4]
    assert not (run / LOCK_FILE).exists()


@pytest.mark.parametrize(
    "argv",
    [
        ("train", "--resume", "{held}", "--no-progress"),
        ("report", "--agent", "{agent}", "--out", "{held}/report.html", "--no-verify"),
        ("verify", "--agent", "{agent}", "--out", "{held}"),
        ("demo", "--agent", "{agent}", "--out", "{held}", "--no-verify", "--no-figures"),
        ("cliffworld", "--runs", "1", "--episodes", "25", "--undertrained-episode", "25",
         "--out", "{held}", "--no-progress"),
    ],
    ids=lambda a: a[0] + ("-resume" if "--resume" in a else ""),
)
def test_every_command_that_writes_a_folder_takes_its_lock(argv, tmp_path, tiny_agent_path,
                                                            capsys):
    held = tmp_path / "held"
    held.mkdir()
    config_io.save(tiny_cfg(), held / "config.toml")  # something to resume
    before = sorted(p.name for p in held.iterdir())
    with held_by_another_process(held):
        rc = main([a.format(held=held, agent=tiny_agent_path) for a in argv])
        err = capsys.readouterr().err
    assert rc == 2, err
    assert f"{held} is in use: another process" in err and "is writing it" in err, err
    assert sorted(p.name for p in held.iterdir()) == before  # nothing written; no lock left


def test_a_study_pair_held_by_another_process_fails_with_the_message(tmp_path):
    run_dir = "runs/drdqn/seed_1"
    spec = RunSpec("drdqn", 1, run_dir, config_io.to_dict(tiny_cfg()))
    (tmp_path / run_dir).mkdir(parents=True)
    with held_by_another_process(tmp_path / run_dir):
        o = tasks.execute_one(spec, tmp_path, None)
    assert o["status"] == state.FAILED
    assert "FolderInUseError" in o["error"] and "another process" in o["error"], o["error"]
    assert not (tmp_path / run_dir / "config.toml").exists()


def test_the_lock_goes_with_a_killed_process(tmp_path):
    folder = tmp_path / "f"
    with held_by_another_process(folder) as holder:
        with pytest.raises(FolderInUseError, match=f"pid {holder.pid}"), folder_lock(folder):
            pass
        holder.kill()  # SIGKILL: no cleanup runs
        holder.wait()
        assert (folder / LOCK_FILE).exists()  # left behind, but no longer locked
        with folder_lock(folder):
            assert (folder / LOCK_FILE).read_text().strip() == str(os.getpid())
    assert folder.is_dir() and not (folder / LOCK_FILE).exists()


def test_the_lock_is_reentrant_in_one_process_and_cleans_up(tmp_path):
    new = tmp_path / "a" / "b"
    with folder_lock(new):
        with folder_lock(new), folder_lock(tmp_path / "a" / ".." / "a" / "b"):
            assert (new / LOCK_FILE).is_file()
        assert (new / LOCK_FILE).is_file()  # still held by the outer block
    assert not new.exists()  # created by the lock and left empty: removed
    assert (tmp_path / "a").is_dir()  # (only the folder itself)
    kept = tmp_path / "kept"
    kept.mkdir()
    with folder_lock(kept):
        (kept / "x.txt").write_text("x")
    assert sorted(p.name for p in kept.iterdir()) == ["x.txt"]
    made = tmp_path / "made"
    with folder_lock(made):
        (made / "y.txt").write_text("y")
    assert sorted(p.name for p in made.iterdir()) == ["y.txt"]  # not empty: kept


def test_a_file_is_not_a_folder_to_lock(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(NotADirectoryError, match="is a file, not a folder"), folder_lock(
        tmp_path / "f"
    ):
        pass
