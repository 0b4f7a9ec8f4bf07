"""Nothing lost, nothing silent: bad input ends in a message that names the problem and exit
status 2 (no traceback), and leaves nothing behind that blocks the next try.

The table covers the commands' argument and file checks; the functions below it cover the
resumes (a half-written log row, a log that does not reach the checkpoint), a full disk, and
what `--overwrite` may remove.
"""

import csv
import errno
import io
import json
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from tiny_configs import tiny_agent

from xrlflight.cli import main
from xrlflight.common import config_io
from xrlflight.runs import checkpoint
from xrlflight.runs.config import TrainConfig
from xrlflight.runs.run_folder import MetricsLogError
from xrlflight.runs.training import train_run
from xrlflight.studies import state

QUIET = {"progress": False, "log": lambda s: None}


def tiny_cfg(**kw):
    agent = tiny_agent(epsilon_decay_episodes=6)
    base = dict(episodes=6, seed=1, chunk_episodes=2, checkpoint_every_episodes=2, agent=agent)
    return TrainConfig(**(base | kw))


# ---- files the cases start from -------------------------------------------------------------


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _nan_agent(tmp: Path, agent: Path) -> None:
    """The tiny agent with one weight set to NaN (its metadata kept)."""
    with np.load(agent, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    key = next(k for k, v in arrays.items() if k != "__meta__" and v.dtype.kind == "f")
    arrays[key] = arrays[key].copy()
    arrays[key].flat[0] = np.nan
    (tmp / "nan.npz").write_bytes(_npz_bytes(**arrays))


def _agent_without_config(tmp: Path, agent: Path) -> None:
    """The tiny agent with the configuration taken out of its metadata."""
    with np.load(agent, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(arrays["__meta__"].tobytes().decode())
    del meta["config"]
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    (tmp / "noconfig.npz").write_bytes(_npz_bytes(**arrays))


def _zip_with_garbage() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("weights.npy", b"not an array")
    return buf.getvalue()


def _npy_bytes() -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.zeros(3))
    return buf.getvalue()


def _resume_folder_with(tmp: Path, data: bytes) -> None:
    """A run folder whose checkpoint.npz holds `data`."""
    run = tmp / "run"
    run.mkdir()
    config_io.save(tiny_cfg(), run / "config.toml")
    (run / "checkpoint.npz").write_bytes(data)


SETUPS = {
    "file": lambda tmp, agent: (tmp / "afile").write_text("not a folder\n"),
    "tiny.toml": lambda tmp, agent: config_io.save(tiny_cfg(), tmp / "tiny.toml"),
    "yaml": lambda tmp, agent: (tmp / "tiny.yaml").write_text("episodes: 20\n"),
    "cfg": lambda tmp, agent: (tmp / "cfg").write_text("episodes = 20\n"),
    "latin1": lambda tmp, agent: (tmp / "latin.toml").write_bytes(
        "episodes = 20 # Durchläufe\n".encode("latin-1")
    ),
    "batch": lambda tmp, agent: (tmp / "batch.toml").write_text(
        "[agent]\nbatch_size = 64\nbuffer_size = 32\n"
    ),
    "badtoml": lambda tmp, agent: (tmp / "cfg.toml").write_text("episodes = [\n"),
    "badjson": lambda tmp, agent: (tmp / "cfg.json").write_text('{"episodes": \n'),
    "envbad": lambda tmp, agent: (tmp / "env.toml").write_text(
        'episodes = 2\nchunk_episodes = 2\n[env_config]\nreference = "no-such-profile.csv"\n'
    ),
    "junk": lambda tmp, agent: [
        (tmp / "junk").mkdir(),
        (tmp / "junk" / "a.txt").write_text("a"),
        (tmp / "junk" / "b.txt").write_text("b"),
    ],
    "nan_agent": _nan_agent,
    "no_config_agent": _agent_without_config,
    "random": lambda tmp, agent: (tmp / "random.npz").write_bytes(
        np.random.default_rng(0).bytes(300)
    ),
    "pickle": lambda tmp, agent: (tmp / "pickle.npz").write_bytes(
        b"\x80\x04\x95" + bytes(range(64))
    ),
    "empty": lambda tmp, agent: (tmp / "empty.npz").write_bytes(b""),
    "npy": lambda tmp, agent: (tmp / "array.npz").write_bytes(_npy_bytes()),
    "object": lambda tmp, agent: (tmp / "object.npz").write_bytes(
        _npz_bytes(w=np.array([{"a": 1}], dtype=object))
    ),
    "zipjunk": lambda tmp, agent: (tmp / "zip.npz").write_bytes(_zip_with_garbage()),
    "cut": lambda tmp, agent: (tmp / "cut.npz").write_bytes(
        agent.read_bytes()[: agent.stat().st_size // 2]
    ),
    "random_ckpt": lambda tmp, agent: _resume_folder_with(
        tmp, np.random.default_rng(1).bytes(500)
    ),
    "json": lambda tmp, agent: (tmp / "r.json").write_text("{}\n"),
    "hidden": lambda tmp, agent: (tmp / "hidden.toml").write_text(
        "episodes = 2\n[agent]\nhidden = [100000, 100000]\n"
    ),
    "buffer": lambda tmp, agent: (tmp / "buffer.toml").write_text(
        "episodes = 2\n[agent]\nbuffer_size = 100000000000\n"
    ),
    "dt_tiny": lambda tmp, agent: (tmp / "dt.toml").write_text(
        "episodes = 2\n[env_config]\ndt_s = 1e-9\n"
    ),
    "dt_nan": lambda tmp, agent: (tmp / "dt.toml").write_text(
        "episodes = 2\n[env_config]\ndt_s = nan\n"
    ),
    "deltas_nan": lambda tmp, agent: (tmp / "dt.toml").write_text(
        "episodes = 2\n[env_config]\naction_deltas_deg = [nan, 0.0, 0.1]\n"
    ),
    "suite_family": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\nprofiles = ["family"]\n'
    ),
    "suite_training": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\nprofiles = ["scenario-1", "training"]\n'
    ),
    "suite_nan": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\n[random]\nfirst_seed = 100000\nlast_seed = 100001\nduration_s = nan\n'
    ),
    "suite_long": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\n[random]\nfirst_seed = 100000\nlast_seed = 100001\n'
        "duration_s = 1e300\n"
    ),
    "suite_negative_segment": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\n[random]\nfirst_seed = 100000\nlast_seed = 100001\n'
        "min_segment_s = -5\n"
    ),
    "suite_training_seeds": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\n[random]\nfirst_seed = 0\nlast_seed = 3\n'
    ),
    "suite_many": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\n[random]\nfirst_seed = 100000\nlast_seed = 199999\n'
    ),
    "profile_15": lambda tmp, agent: (tmp / "p.csv").write_text(
        "t_s,theta_ref_deg\n0,0\n5,15.0000001\n30,2\n"
    ),
    "dangling": lambda tmp, agent: (tmp / "link").symlink_to(tmp / "nowhere"),
    "unfinished_study": lambda tmp, agent: (tmp / "st" / "runs" / "g" / "seed_0").mkdir(
        parents=True
    ),
    "big_suite": lambda tmp, agent: (tmp / "s.toml").write_text(
        'name = "s"\nprofiles = ["scenario-1"]\n' + "#" * 1_000_000 + "\n"
    ),
    "big_config": lambda tmp, agent: (tmp / "big.toml").write_text(
        "episodes = 2\n" + "# padding\n" * 100_000
    ),
    "many_cases": lambda tmp, agent: (tmp / "c.toml").write_text(
        'name = "x"\nsuite = "pitch-family"\nbaseline = "c0"\n'
        + "".join(f'[[case]]\nname = "c{i}"\n' for i in range(101))
    ),
    "episodes_overflow": lambda tmp, agent: (tmp / "ep.toml").write_text("episodes = 4000000\n"),
    "perturbed_config": lambda tmp, agent: (tmp / "pert.toml").write_text(
        "episodes = 2\n[env_config.perturbations]\nelevator_effectiveness = 1e308\n"
    ),
    "perturbed_cases": lambda tmp, agent: [
        (tmp / "s.toml").write_text('name = "s"\nprofiles = ["scenario-1"]\n'),
        (tmp / "c.toml").write_text(
            'name = "x"\nsuite = "s.toml"\nbaseline = "n"\n[[case]]\nname = "n"\n'
            '[[case]]\nname = "gusty"\ngust = "1-cosine"\ngust_amplitude_m_s = 400.0\n'
        ),
    ],
}


@dataclass(frozen=True)
class Case:
    argv: tuple[str, ...]  # {tmp}: the test's folder, {agent}: a small trained agent
    says: tuple[str, ...]  # fragments the message must hold
    setup: tuple[str, ...] = ()
    never: tuple[str, ...] = ()  # fragments it must not hold
    once: tuple[str, ...] = ()  # fragments it must hold exactly once
    absent: tuple[str, ...] = ()  # paths (under {tmp}) that must not exist afterwards
    no_temporary_files: bool = False


NEVER = ("allow_pickle", "Traceback", "OverflowError", "IndexError")
TINY = ("--config", "{tmp}/tiny.toml")

CASES = {
    # 2. seeds are checked before anything is written
    "train-seed-too-large": Case(
        ("train", *TINY, "--seed", "99999999999999999999999", "--out", "{tmp}/r"),
        ("argument --seed", "2**31"), ("tiny.toml",), absent=("r",),
    ),
    "train-seed-2**31": Case(
        ("train", *TINY, "--seed", str(2**31), "--out", "{tmp}/r"),
        ("argument --seed: must be at most 2147483647",), ("tiny.toml",), absent=("r",),
    ),
    "train-seed-negative": Case(
        ("train", *TINY, "--seed", "-1", "--out", "{tmp}/r"),
        ("argument --seed: must be at least 0",), ("tiny.toml",), absent=("r",),
    ),
    "cliffworld-seed-too-large": Case(
        ("cliffworld", "--seed", "99999999999999999999", "--out", "{tmp}/cw", "--no-progress"),
        ("argument --seed", "2**31"), absent=("cw",),
    ),
    "cliffworld-last-seed-too-large": Case(
        ("cliffworld", "--seed", str(2**31 - 1), "--runs", "2", "--out", "{tmp}/cw"),
        ("seed + runs - 1 < 2**31",), absent=("cw",),
    ),
    "cliffworld-seed-negative": Case(
        ("cliffworld", "--seed", "-3", "--out", "{tmp}/cw"),
        ("argument --seed: must be at least 0",), absent=("cw",),
    ),
    # 2. an environment that cannot be built leaves no folder
    "train-environment-error": Case(
        ("train", "--config", "{tmp}/env.toml", "--out", "{tmp}/r"),
        ("no-such-profile.csv",), ("envbad",), absent=("r",),
    ),
    # 3. a file where a folder goes, a folder where a file goes
    "train-out-is-a-file": Case(
        ("train", *TINY, "--out", "{tmp}/afile"),
        ("afile is a file, not a folder",), ("file", "tiny.toml"),
    ),
    "train-out-below-a-file": Case(
        ("train", *TINY, "--out", "{tmp}/afile/run"),
        ("afile", "Not a directory"), ("file", "tiny.toml"),
    ),
    "demo-out-is-a-file": Case(
        ("demo", "--agent", "{agent}", "--out", "{tmp}/afile", "--no-verify", "--no-figures"),
        ("afile is a file, not a folder",), ("file",),
    ),
    "verify-out-is-a-file": Case(
        ("verify", "--agent", "{agent}", "--out", "{tmp}/afile"),
        ("afile is a file, not a folder",), ("file",),
    ),
    "cliffworld-out-is-a-file": Case(
        ("cliffworld", "--runs", "1", "--episodes", "25", "--undertrained-episode", "25",
         "--out", "{tmp}/afile", "--no-progress"),
        ("afile is a file, not a folder",), ("file",),
    ),
    "study-out-is-a-file": Case(
        ("study", *TINY, "--seeds", "1", "--out", "{tmp}/afile", "--no-figures"),
        ("afile is a file, not a folder",), ("file", "tiny.toml"),
    ),
    "report-out-is-a-folder": Case(
        ("report", "--agent", "{agent}", "--out", "{tmp}", "--no-verify"),
        ("is a folder; give the HTML file",), no_temporary_files=True,
    ),
    "report-out-below-a-file": Case(
        ("report", "--agent", "{agent}", "--out", "{tmp}/afile/r.html", "--no-verify"),
        ("afile is a file, not a folder",), ("file",), no_temporary_files=True,
    ),
    # 7. and 10. agent and checkpoint files that are not ours, or damaged
    "agent-with-nan-weights": Case(
        ("evaluate", "--agent", "{tmp}/nan.npz"), ("corrupted", "non-finite"), ("nan_agent",),
    ),
    "agent-without-its-configuration": Case(
        ("evaluate", "--agent", "{tmp}/noconfig.npz"),
        ("noconfig.npz", "not a complete agent file", "no key 'config'"), ("no_config_agent",),
        never=("KeyError",),
    ),
    "agent-random-bytes": Case(
        ("evaluate", "--agent", "{tmp}/random.npz"),
        ("random.npz", "not an xrlflight agent file"), ("random",), never=("pickle",),
    ),
    "agent-pickle-stream": Case(
        ("evaluate", "--agent", "{tmp}/pickle.npz"),
        ("not an xrlflight agent file",), ("pickle",), never=("unsafely",),
    ),
    "agent-empty-file": Case(
        ("evaluate", "--agent", "{tmp}/empty.npz"),
        ("empty", "not an xrlflight agent file"), ("empty",),
    ),
    "agent-npy-array": Case(
        ("evaluate", "--agent", "{tmp}/array.npz"),
        ("not an .npz archive", "not an xrlflight agent file"), ("npy",),
    ),
    "agent-object-arrays": Case(
        ("explain", "--agent", "{tmp}/object.npz", "--at", "1"),
        ("pickled Python objects", "not an xrlflight agent file"), ("object",),
    ),
    "agent-zip-of-garbage": Case(
        ("evaluate", "--agent", "{tmp}/zip.npz"),
        ("not a plain array", "not an xrlflight agent file"), ("zipjunk",),
    ),
    "agent-cut-in-half": Case(
        ("evaluate", "--agent", "{tmp}/cut.npz"),
        ("truncated or corrupted", "not an xrlflight agent file"), ("cut",),
    ),
    "checkpoint-random-bytes": Case(
        ("train", "--resume", "{tmp}/run", "--no-progress"),
        ("checkpoint.npz", "not an xrlflight checkpoint file"), ("random_ckpt",),
        never=("pickle",),
    ),
    # 8.
    "cliffworld-undertrained-after-the-end": Case(
        ("cliffworld", "--episodes", "50", "--undertrained-episode", "500", "--out",
         "{tmp}/cw"),
        ("--undertrained-episode (500) must not exceed --episodes (50)",), absent=("cw",),
    ),
    # 9.
    "study-project-negative": Case(
        ("study", "--project", "drdqn=-1"), ("--project drdqn", "positive"),
    ),
    "study-project-zero": Case(("study", "--project", "dqn=0"), ("positive",)),
    "study-project-nan": Case(("study", "--project", "dqn=nan"), ("positive",)),
    "study-project-not-a-number": Case(
        ("study", "--project", "dqn=fast"), ("METHOD=SECONDS",),
    ),
    "threads-negative": Case(("--threads", "-1", "model"), ("--threads must be 1 or 0",)),
    "threads-two": Case(("--threads", "2", "train"), ("--threads must be 1 or 0", "got 2")),
    "study-vectorize-zero": Case(
        ("study", *TINY, "--vectorize", "0", "--out", "{tmp}/st"),
        ("argument --vectorize: must be at least 1",), ("tiny.toml",), absent=("st",),
    ),
    "study-workers-zero": Case(
        ("study", *TINY, "--workers", "0", "--out", "{tmp}/st"),
        ("argument --workers: must be at least 1",), ("tiny.toml",), absent=("st",),
    ),
    "train-resume-and-out": Case(
        ("train", "--resume", "{tmp}/a", "--out", "{tmp}/b"), ("not both",),
        absent=("a", "b"),
    ),
    "train-resume-and-overwrite": Case(
        ("train", "--resume", "{tmp}/a", "--overwrite"), ("give one of them",), absent=("a",),
    ),
    "train-config-yaml": Case(
        ("train", "--config", "{tmp}/tiny.yaml", "--out", "{tmp}/r"),
        ("tiny.yaml", "'.yaml'", ".toml or .json"), ("yaml",), absent=("r",),
    ),
    "train-config-without-suffix": Case(
        ("train", "--config", "{tmp}/cfg", "--out", "{tmp}/r"),
        ("(no suffix)",), ("cfg",), absent=("r",),
    ),
    # 11.
    "train-config-not-utf8": Case(
        ("train", "--config", "{tmp}/latin.toml", "--out", "{tmp}/r"),
        ("latin.toml", "not UTF-8"), ("latin1",), once=("latin.toml",), absent=("r",),
    ),
    "study-config-not-utf8": Case(
        ("study", "--config", "{tmp}/latin.toml", "--out", "{tmp}/st"),
        ("latin.toml", "not UTF-8"), ("latin1",), absent=("st",),
    ),
    # 12.
    "batch-larger-than-buffer": Case(
        ("train", "--config", "{tmp}/batch.toml", "--out", "{tmp}/r"),
        ("agent.batch_size (64) must not exceed agent.buffer_size (32)",), ("batch",),
        never=("agent: agent",), absent=("r",),
    ),
    "config-not-toml": Case(
        ("train", "--config", "{tmp}/cfg.toml", "--out", "{tmp}/r"),
        ("not valid TOML",), ("badtoml",), once=("cfg.toml",), absent=("r",),
    ),
    "config-not-json": Case(
        ("train", "--config", "{tmp}/cfg.json", "--out", "{tmp}/r"),
        ("not valid JSON",), ("badjson",), once=("cfg.json",), absent=("r",),
    ),
    # issue 24: nothing overwritten without --overwrite, refused before any work
    "jsbsim-export-exists": Case(
        ("jsbsim", "--agent", "{agent}", "--export", "{tmp}/empty.npz"),
        ("--export", "empty.npz exists", "--overwrite"), ("empty",),
    ),
    "jsbsim-export-any-suffix": Case(
        ("jsbsim", "--agent", "{agent}", "--export", "{tmp}/agent.toml"),
        ("--export", "ends in .npz", "'.toml'"),
    ),
    "jsbsim-export-a-folder": Case(
        ("jsbsim", "--agent", "{agent}", "--export", "{tmp}", "--overwrite"),
        ("--export", "is a folder"),
    ),
    "jsbsim-export-over-a-run-agent": Case(
        ("jsbsim", "--agent", "{agent}", "--export", "{agent}", "--overwrite"),
        ("is a file of the run",),
    ),
    "jsbsim-unknown-aircraft": Case(
        ("jsbsim", "--agent", "{agent}", "--aircraft", "nosuch"),
        ("--aircraft nosuch", "unknown JSBSim aircraft"),
    ),
    "report-out-exists": Case(
        ("report", "--agent", "{agent}", "--out", "{tmp}/afile", "--no-verify"),
        ("afile exists", "--overwrite"), ("file",),
    ),
    "robustness-out-exists": Case(
        ("robustness", "--agent", "{agent}", "--out", "{tmp}/r.json", "--no-progress"),
        ("r.json exists", "--overwrite"), ("json",),
    ),
    "tune-pid-out-a-folder": Case(
        ("tune-pid", "--out", "{tmp}", "--overwrite", "--no-progress"), ("is a folder",),
    ),
    # bounds on size-like options, and on sizes in files
    "verify-continuations-huge": Case(
        ("verify", "--agent", "{agent}", "--continuations", "99999999999"),
        ("--continuations", "at most 1024", "got 99999999999"), never=("MemoryError",),
    ),
    "explain-continuations-huge": Case(
        ("explain", "--agent", "{agent}", "--continuations", "1000000"),
        ("--continuations", "at most 1024"),
    ),
    "report-continuations-huge": Case(
        ("report", "--agent", "{agent}", "--out", "{tmp}/r.html", "--continuations",
         "99999999999"), ("--continuations", "at most 1024"),
    ),
    "truth-continuations-huge": Case(
        ("truth", "{tmp}", "--continuations", "99999999999"), ("at most 1024",),
    ),
    "study-seeds-huge": Case(
        ("study", *TINY, "--seeds", "2147483647", "--out", "{tmp}/st"),
        ("--seeds 2147483647", "at most 1000 seeds"), ("tiny.toml",), absent=("st",),
    ),
    "train-network-huge": Case(
        ("train", "--config", "{tmp}/hidden.toml", "--out", "{tmp}/r"),
        ("agent.hidden [100000, 100000]", "parameters"), ("hidden",), absent=("r",),
    ),
    "train-buffer-huge": Case(
        ("train", "--config", "{tmp}/buffer.toml", "--out", "{tmp}/r"),
        ("agent.buffer_size 100000000000", "GiB"), ("buffer",), absent=("r",),
    ),
    "train-dt-tiny": Case(
        ("train", "--config", "{tmp}/dt.toml", "--out", "{tmp}/r"),
        ("dt.toml", "1e-09", "at most 100,000"), ("dt_tiny",), absent=("r",),
    ),
    "suite-of-training-profiles": Case(
        ("evaluate", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("profiles[0]", "'family' names training profiles"), ("suite_family",),
    ),
    "suite-with-the-training-tasks": Case(
        ("verify", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("profiles[1]", "'training' names training profiles"), ("suite_training",),
    ),
    "suite-of-training-seeds": Case(
        ("evaluate", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("(0..3)", "must be evaluation seeds"), ("suite_training_seeds",),
    ),
    "suite-too-many-profiles": Case(
        ("evaluate", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("100000 profiles", "at most 1000"), ("suite_many",),
    ),
    # tracebacks and silent acceptance of numbers that are not finite or not in range
    "suite-duration-nan": Case(
        ("evaluate", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("key 'random.duration_s' must be a finite number > 0", "got nan"), ("suite_nan",),
    ),
    "suite-duration-1e300": Case(
        ("evaluate", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("random.duration_s", "<= 3600", "got 1e+300"), ("suite_long",),
    ),
    "suite-negative-segment": Case(
        ("evaluate", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("random.min_segment_s", "got -5"), ("suite_negative_segment",),
    ),
    "train-dt-nan": Case(
        ("train", "--config", "{tmp}/dt.toml", "--out", "{tmp}/r"),
        ("dt_s must be a finite number > 0, got nan",), ("dt_nan",),
        never=("cannot convert",), absent=("r",),
    ),
    "train-action-delta-nan": Case(
        ("train", "--config", "{tmp}/dt.toml", "--out", "{tmp}/r"),
        ("action_deltas_deg[0] must be a finite number, got nan",), ("deltas_nan",),
        absent=("r",),
    ),
    "profile-value-shown-as-given": Case(
        ("evaluate", "--agent", "{agent}", "--reference", "{tmp}/p.csv"),
        ("theta_ref_deg = 15.0000001 is outside",), ("profile_15",), never=("= 15 is",),
    ),
    # silent wrong results refused up front
    "verify-suite-and-reference": Case(
        ("verify", "--agent", "{agent}", "--suite", "pitch-family", "--reference", "scenario-1"),
        ("not allowed with",),
    ),
    "robustness-only-empty": Case(
        ("robustness", "--agent", "{agent}", "--only", "", "--no-progress"),
        ("--only wants case names",),
    ),
    "robustness-only-empty-item": Case(
        ("robustness", "--agent", "{agent}", "--only", "nominal,,x", "--no-progress"),
        ("--only wants case names", "'nominal,,x'"),
    ),
    "study-seeds-empty-item": Case(
        ("study", *TINY, "--seeds", "1,,2", "--out", "{tmp}/st"),
        ("--seeds '1,,2' has an empty item",), ("tiny.toml",), absent=("st",),
    ),
    "study-seeds-not-a-number": Case(
        ("study", *TINY, "--seeds", "3,a", "--out", "{tmp}/st"),
        ("--seeds", "'a' in '3,a' is not one"), ("tiny.toml",), never=("int()",),
        absent=("st",),
    ),
    "study-methods-empty": Case(
        ("study", *TINY, "--methods", "", "--seeds", "1", "--out", "{tmp}/st"),
        ("--methods wants method names",), ("tiny.toml",), absent=("st",),
    ),
    "study-methods-unknown": Case(
        ("study", *TINY, "--methods", "foo", "--seeds", "1", "--out", "{tmp}/st"),
        ("--methods foo", "agent.method must be one of"), ("tiny.toml",), absent=("st",),
    ),
    "sweep-param-seed": Case(
        ("sweep", *TINY, "--param", "seed=1,2", "--seeds", "1", "--out", "{tmp}/sw"),
        ("--param seed", "--seeds"), ("tiny.toml",), absent=("sw",),
    ),
    "truth-no-finished-run": Case(
        ("truth", "{tmp}/st"), ("no finished run",), ("unfinished_study",),
    ),
    # messages that name the option, and the right exit code
    "verify-seed-negative": Case(
        ("verify", "--agent", "{agent}", "--seed", "-1"),
        ("argument --seed: must be at least 0, got -1",),
    ),
    "model-unknown-aircraft": Case(
        ("model", "--aircraft", "nosuch", "--no-figures"),
        ("--aircraft nosuch", "unknown JSBSim aircraft"),
    ),
    "evaluate-gains-missing": Case(
        ("evaluate", "--agent", "{agent}", "--controller", "pid", "--gains", "{tmp}/no.toml"),
        ("--gains", "gains file not found"), never=("configuration file",),
    ),
    # every size-like option of every command is bounded (cli.common), before any work
    "cliffworld-runs-huge": Case(
        ("cliffworld", "--runs", "100000000", "--out", "{tmp}/cw", "--no-progress"),
        ("argument --runs: must be at most 1000", "got 100000000"), absent=("cw",),
    ),
    "cliffworld-episodes-huge": Case(
        ("cliffworld", "--episodes", "99999999999", "--out", "{tmp}/cw", "--no-progress"),
        ("argument --episodes: must be at most 1000000",), absent=("cw",),
    ),
    "cliffworld-undertrained-huge": Case(
        ("cliffworld", "--undertrained-episode", "99999999999", "--out", "{tmp}/cw"),
        ("argument --undertrained-episode: must be at most 1000000",), absent=("cw",),
    ),
    "train-episodes-huge": Case(
        ("train", *TINY, "--episodes", "99999999999999", "--out", "{tmp}/r"),
        ("argument --episodes: must be at most 1000000",), ("tiny.toml",), absent=("r",),
    ),
    "train-episodes-past-the-step-counter": Case(
        ("train", "--config", "{tmp}/ep.toml", "--out", "{tmp}/r"),
        ("ep.toml", "episodes 4000000", "2**31", "at most 3,579,139 episodes of 600 steps"),
        ("episodes_overflow",), absent=("r",),
    ),
    "study-episodes-huge": Case(
        ("study", *TINY, "--episodes", "99999999999", "--seeds", "1", "--out", "{tmp}/st"),
        ("argument --episodes: must be at most 1000000",), ("tiny.toml",), absent=("st",),
    ),
    "study-first-seed-huge": Case(
        ("study", *TINY, "--first-seed", "99999999999", "--out", "{tmp}/st"),
        ("argument --first-seed", "2**31"), ("tiny.toml",), absent=("st",),
    ),
    "study-workers-huge": Case(
        ("study", "--project", "dqn=1", "--workers", "99999999999"),
        ("argument --workers: must be at most 1024",), never=("MemoryError",),
    ),
    "study-vectorize-huge": Case(
        ("study", *TINY, "--vectorize", "1000000", "--out", "{tmp}/st"),
        ("argument --vectorize: must be at most 1024",), ("tiny.toml",), absent=("st",),
    ),
    "study-machines-huge": Case(
        ("study", "--project", "dqn=1", "--machines", "1,999999999999"),
        ("--machines 1,999999999999", "at most 1000 machines"), never=("MemoryError",),
    ),
    "truth-verify-profiles-huge": Case(
        ("truth", "{tmp}", "--verify-profiles", "99999999999"),
        ("argument --verify-profiles: must be at most 1000",),
    ),
    "robustness-profiles-huge": Case(
        ("robustness", "--agent", "{agent}", "--profiles", "99999999999", "--no-progress"),
        ("argument --profiles: must be at most 1000",),
    ),
    # one check that a perturbation is finite and in range, in case files and configurations
    "robustness-too-many-cases": Case(
        ("robustness", "--agent", "{agent}", "--cases", "{tmp}/c.toml", "--no-progress"),
        ("c.toml", "101 cases, more than the 100 allowed"), ("many_cases",),
    ),
    "robustness-case-out-of-range": Case(
        ("robustness", "--agent", "{agent}", "--cases", "{tmp}/c.toml", "--no-progress"),
        ("case file", "c.toml", "case[1] (gusty)", "perturbations.gust_amplitude_m_s",
         ">= -30 and <= 30", "got 400"), ("perturbed_cases",),
    ),
    "train-perturbation-out-of-range": Case(
        ("train", "--config", "{tmp}/pert.toml", "--out", "{tmp}/r"),
        ("pert.toml", "perturbations.elevator_effectiveness", "> 0 and <= 10", "got 1e+308"),
        ("perturbed_config",), absent=("r",),
    ),
    "sweep-param-invalid-value": Case(
        ("sweep", *TINY, "--param", "agent.hidden=16x", "--seeds", "1", "--out", "{tmp}/sw"),
        ("--param agent.hidden=16x", "agent.hidden"), ("tiny.toml",), absent=("sw",),
    ),
    "sweep-param-rejected-value": Case(
        ("sweep", *TINY, "--param", "agent.learning_rate=1e-3,-1", "--seeds", "1", "--out",
         "{tmp}/sw"), ("--param agent.learning_rate=-1",), ("tiny.toml",), absent=("sw",),
    ),
    # a settings file far larger than one is refused before it is read
    "suite-file-too-large": Case(
        ("evaluate", "--agent", "{agent}", "--suite", "{tmp}/s.toml"),
        ("suite", "s.toml", "bytes, more than the 1,000,000"), ("big_suite",),
    ),
    "config-file-too-large": Case(
        ("train", "--config", "{tmp}/big.toml", "--out", "{tmp}/r"),
        ("big.toml", "bytes, more than the 1,000,000"), ("big_config",),
        absent=("r",),
    ),
    "train-out-dangling-link": Case(
        ("train", *TINY, "--out", "{tmp}/link"),
        ("link is a link to", "which does not exist"), ("dangling", "tiny.toml"),
        never=("File exists",),
    ),
    "out-holds-unrelated-files": Case(
        ("train", *TINY, "--out", "{tmp}/junk"),
        ("holds files that are not a run: a.txt, b.txt", "--overwrite"), ("junk", "tiny.toml"),
        never=("already holds a run",),
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_refused_with_a_message(name, tmp_path, tiny_agent_path, capsys):
    case = CASES[name]
    for s in case.setup:
        SETUPS[s](tmp_path, tiny_agent_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    argv = [a.format(tmp=tmp_path, agent=tiny_agent_path) for a in case.argv]
    rc = main(argv)
    err = capsys.readouterr().err
    command = next(a for a in argv if not a.startswith("-") and not a.lstrip("-").isdigit())
    assert rc == 2, err
    assert err.startswith(f"xrlflight {command}: error: "), err
    assert err.count("\n") == 1, err  # one line, no traceback
    for text in case.says:
        assert text in err, (text, err)
    for text in (*NEVER, *case.never):
        assert text not in err, (text, err)
    for text in case.once:
        assert err.count(text) == 1, (text, err)
    for rel in case.absent:
        assert not (tmp_path / rel).exists(), rel
    if case.no_temporary_files:
        assert not list(tmp_path.rglob("*.tmp"))
    # No lock file stays behind, and no folder the command created.
    after = sorted(p.name for p in tmp_path.rglob("*"))
    assert after == before


def test_checkpoint_readers_never_suggest_unpickling(tmp_path, tiny_agent_path):
    """Every numpy error path of read_npz (and the metadata-only reader the studies use)."""
    for name in ("random", "pickle", "empty", "npy", "object", "zipjunk", "cut"):
        SETUPS[name](tmp_path, tiny_agent_path)
    for path in sorted(tmp_path.iterdir()):
        for read in (checkpoint.read_npz, checkpoint.read_npz_meta):
            with pytest.raises(checkpoint.CheckpointError) as info:
                read(path, checkpoint.CHECKPOINT_FORMAT)
            assert "allow_pickle" not in str(info.value)
            assert "not an xrlflight" in str(info.value), str(info.value)
        (tmp_path / "run").mkdir(exist_ok=True)
        shutil.copy(path, tmp_path / "run" / "checkpoint.npz")
        with pytest.raises(checkpoint.CheckpointError, match="not an xrlflight"):
            state.checkpoint_position(tmp_path / "run")


# ---- resumes, a full disk, --overwrite (real, seconds-long trainings) ---------------------


def read_rows(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_time_s")
    return rows


def agent_bytes(run):
    with np.load(run / "agent.npz", allow_pickle=False) as data:
        return {k: data[k] for k in data.files if k != "__meta__"}


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "run"
    train_run(tiny_cfg(), out, **QUIET)
    return out


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory):
    """The same run stopped after its checkpoint of episode 2 (copy it before changing it)."""
    out = tmp_path_factory.mktemp("stopped") / "run"
    with pytest.raises(KeyboardInterrupt):
        train_run(tiny_cfg(), out, stop_after_episodes=2, **QUIET)
    return out


def assert_same_run(a, b):
    assert read_rows(a / "metrics.csv") == read_rows(b / "metrics.csv")
    pa, pb = agent_bytes(a), agent_bytes(b)
    assert pa.keys() == pb.keys()
    for k in pa:
        np.testing.assert_array_equal(pa[k], pb[k])


@pytest.mark.parametrize("cut", ["in-the-episode-number", "mid-row", "before-the-newline"])
def test_resume_drops_a_half_written_last_row(cut, full_run, stopped_run, tmp_path, capsys):
    """A kill while rows 3 and 4 were appended: row 3 whole, row 4 cut (no newline)."""
    run = tmp_path / "run"
    shutil.copytree(stopped_run, run)
    lines = (full_run / "metrics.csv").read_bytes().splitlines(keepends=True)
    row3, row4 = lines[3], lines[4]
    assert row3.startswith(b"3,") and row4.startswith(b"4,")
    at = {"in-the-episode-number": 1, "mid-row": len(row4) // 2,
          "before-the-newline": len(row4.rstrip())}[cut]
    with open(run / "metrics.csv", "ab") as f:
        f.write(row3 + row4[:at])
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0, capsys.readouterr().err
    assert_same_run(run, full_run)


def _drop_row(run, episode):
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    (run / "metrics.csv").write_text("".join(x for x in lines if not x.startswith(f"{episode},")))


def _set_header(run, text):
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    (run / "metrics.csv").write_text(text + "".join(lines[1:]))


def _bad_row(run, episode):
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    (run / "metrics.csv").write_text(
        "".join(x if not x.startswith(f"{episode},") else f"{episode},600,1,2\n" for x in lines)
    )


@pytest.mark.parametrize(
    ("damage", "says"),
    [
        (lambda run: (run / "metrics.csv").unlink(), "metrics.csv is missing"),
        (lambda run: _drop_row(run, 2), "holds episodes 1..1 (1 rows)"),
        (lambda run: _drop_row(run, 1), "holds episodes 2..2 (1 rows)"),
        (lambda run: (run / "metrics.csv").write_text(""), "unexpected columns"),
        (lambda run: _set_header(run, "episode,reward\n"), "unexpected columns"),
        (lambda run: _bad_row(run, 1), "line 2: not a metrics row (4 values for 13 columns)"),
    ],
    ids=["deleted", "row-2-missing", "row-1-missing", "emptied", "foreign-columns", "short-row"],
)
def test_resume_refuses_a_log_that_does_not_reach_the_checkpoint(
    damage, says, stopped_run, tmp_path, capsys
):
    run = tmp_path / "run"
    shutil.copytree(stopped_run, run)
    damage(run)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert says in err, err
    assert "checkpoint (checkpoint.npz) is at episode 2" in err and "--overwrite" in err
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before  # nothing written
    with pytest.raises(MetricsLogError):
        train_run(None, run, resume=True, **QUIET)


def _full_disk_at(monkeypatch, episode):
    """The checkpoint write of `episode` fails as on a full disk (inside the atomic write)."""
    real = np.savez

    def savez(f, **arrays):
        meta = json.loads(arrays["__meta__"].tobytes().decode())
        if meta.get("format") == checkpoint.CHECKPOINT_FORMAT and meta["episode"] == episode:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(f, **arrays)

    monkeypatch.setattr(checkpoint.np, "savez", savez)


def test_a_full_disk_stops_training_with_what_is_intact(full_run, tmp_path, monkeypatch, capsys):
    config_io.save(tiny_cfg(), tmp_path / "tiny.toml")
    run = tmp_path / "run"
    _full_disk_at(monkeypatch, 4)
    argv = ["train", "--config", str(tmp_path / "tiny.toml"), "--out", str(run), "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    for text in (f"could not write {run / 'checkpoint.npz'}", "the disk is full",
                 "after episode 4", "previous checkpoint (episode 2)", "is intact",
                 f"xrlflight train --resume {run}", "once space is freed"):
        assert text in err, (text, err)
    monkeypatch.undo()  # space freed
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert_same_run(run, full_run)


def test_a_full_disk_before_the_first_checkpoint_leaves_nothing(tmp_path, monkeypatch, capsys):
    config_io.save(tiny_cfg(episodes=2), tmp_path / "tiny.toml")
    run = tmp_path / "run"
    _full_disk_at(monkeypatch, 2)
    argv = ["train", "--config", str(tmp_path / "tiny.toml"), "--out", str(run), "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "the disk is full" in err and "no checkpoint yet" in err, err
    assert not run.exists()  # so the same command can be given again
    monkeypatch.undo()
    assert main(argv) == 0


def test_a_failure_in_the_first_chunk_leaves_no_folder(tmp_path, monkeypatch):
    from xrlflight.runs.run_folder import RunFolder

    def broken(self, rows):
        raise RuntimeError("broken on purpose")

    monkeypatch.setattr(RunFolder, "append", broken)
    with pytest.raises(RuntimeError, match="on purpose"):
        train_run(tiny_cfg(episodes=2), tmp_path / "run", **QUIET)
    assert not (tmp_path / "run").exists()


def test_overwrite_removes_only_the_runs_own_files(tmp_path, capsys):
    config_io.save(tiny_cfg(episodes=2), tmp_path / "tiny.toml")
    run = tmp_path / "run"
    run.mkdir()
    (run / "notes.txt").write_text("mine")
    (run / "sub").mkdir()
    argv = ["train", "--config", str(tmp_path / "tiny.toml"), "--out", str(run), "--no-progress"]
    assert main(argv) == 2
    assert "holds files that are not a run: notes.txt, sub" in capsys.readouterr().err
    assert main([*argv, "--overwrite"]) == 0  # written beside them
    assert (run / "notes.txt").read_text() == "mine" and (run / "sub").is_dir()
    assert (run / "agent.npz").is_file()
    (run / ".metrics.csv.abc123.tmp").write_text("left by a killed writer")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--resume" in err
    assert main([*argv, "--overwrite", "--seed", "5"]) == 0  # the run replaced
    assert (run / "notes.txt").read_text() == "mine" and (run / "sub").is_dir()
    assert not (run / ".metrics.csv.abc123.tmp").exists()
    assert config_io.load(TrainConfig, run / "config.toml").seed == 5


def _no_permission(monkeypatch):
    """Every atomic write is refused as in a folder without write permission."""
    from xrlflight.common import files

    def mkstemp(prefix="", suffix="", dir=None):
        raise PermissionError(errno.EACCES, "Permission denied", f"{dir}/{prefix}x{suffix}")

    monkeypatch.setattr(files.tempfile, "mkstemp", mkstemp)


def test_no_permission_names_the_file_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    config_io.save(tiny_cfg(), tmp_path / "tiny.toml")
    _no_permission(monkeypatch)
    run = tmp_path / "run"
    rc = main(["train", "--config", str(tmp_path / "tiny.toml"), "--out", str(run),
               "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert f"could not write {run / 'config.toml'} (Permission denied)" in err, err
    assert "has no checkpoint yet" in err and "once that is fixed" in err, err
    assert not run.exists()


def test_os_errors_of_a_report_name_the_file(tmp_path, tiny_agent_path, monkeypatch, capsys):
    _no_permission(monkeypatch)
    out = tmp_path / "r.html"
    rc = main(["report", "--agent", str(tiny_agent_path), "--out", str(out), "--no-verify"])
    err = capsys.readouterr().err
    assert rc == 2
    # refused before the flight: the folder is probed when --out is checked
    assert err == (f"xrlflight report: error: --out {out}: cannot write in {tmp_path} "
                   "(Permission denied); choose another place, or fix the folder's "
                   "permissions\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_study_seeds_beyond_the_range_are_refused_before_anything_is_made(tmp_path):
    from xrlflight.common.config_io import ConfigError
    from xrlflight.studies.plan import parse_seeds

    with pytest.raises(ConfigError, match=r"below 2\*\*31"):
        parse_seeds("0,3,99999999999")
    with pytest.raises(ConfigError, match=r"below 2\*\*31"):
        parse_seeds(2, first=2**31 - 1)
