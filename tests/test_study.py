"""Studies and sweeps: the plan, the local process pool, resume after a kill, failures, the
vectorised (vmapped) mode, the aggregate, summary, projection and figures."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tiny_configs import tiny_agent

from xrlflight.common import config_io
from xrlflight.common.config_io import ConfigError
from xrlflight.runs.config import TrainConfig, preset
from xrlflight.runs.figures import read_metrics
from xrlflight.runs.training import train_run
from xrlflight.studies import aggregate, runners, state, study, tasks, timing
from xrlflight.studies import plan as plans
from xrlflight.studies import summary as study_summary

QUIET = {"progress": False, "log": lambda s: None}


def tiny_cfg(**kw):
    agent = tiny_agent(epsilon_decay_episodes=4)
    base = dict(
        episodes=4,
        seed=0,
        chunk_episodes=2,
        checkpoint_every_episodes=2,
        agent=agent,
        moving_average_episodes=3,
    )
    return TrainConfig(**(base | kw))


def rows_of(run_dir):
    with open(Path(run_dir) / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_time_s")
    return rows


def assert_same_metrics(a, b, rtol=1e-3, atol=1e-5, loss_rtol=None):
    """Equal episodes and counters; returns and losses equal to float tolerance (losses to
    loss_rtol where given)."""
    ra, rb = rows_of(a), rows_of(b)
    assert [r["episode"] for r in ra] == [r["episode"] for r in rb]
    for x, y in zip(ra, rb, strict=True):
        assert x.keys() == y.keys()
        for k in x:
            if k in ("episode", "env_steps", "updates", "epsilon"):
                assert x[k] == y[k], k
            else:
                tol = loss_rtol if loss_rtol is not None and k.startswith("loss") else rtol
                assert float(x[k]) == pytest.approx(float(y[k]), rel=tol, abs=atol), k


def mtimes(run_dir):
    return {
        n: (Path(run_dir) / n).stat().st_mtime_ns
        for n in ("run.json", "agent.npz", "metrics.csv", "checkpoint.npz")
    }


# ------------------------------------------------------------------------------------------
# The plan (no training)


def test_parse_values_and_dotted_settings():
    base = preset("thesis-dqn")
    assert config_io.set_dotted(base, "agent.hidden", "128x128").agent.hidden == (128, 128)
    assert config_io.set_dotted(base, "agent.hidden", "none").agent.hidden == ()
    assert config_io.set_dotted(base, "agent.learning_rate", "5e-4").agent.learning_rate == 5e-4
    assert config_io.set_dotted(base, "agent.batch_size", "256").agent.batch_size == 256
    assert (
        config_io.set_dotted(
            base, "agent.target_update_steps", "3.2768e4"
        ).agent.target_update_steps
        == 32768
    )
    assert config_io.set_dotted(base, "agent.init_std", "none").agent.init_std is None
    assert config_io.set_dotted(base, "episodes", "20").episodes == 20
    with pytest.raises(ConfigError, match="unknown setting 'agent.lr'"):
        config_io.set_dotted(base, "agent.lr", "1")
    with pytest.raises(ConfigError, match="agent.batch_size: expected an integer"):
        config_io.set_dotted(base, "agent.batch_size", "6.5")
    with pytest.raises(ConfigError, match="table of settings"):
        config_io.set_dotted(base, "agent", "1")
    with pytest.raises(ConfigError, match="learning_rate"):
        config_io.set_dotted(base, "agent.learning_rate", "-1")
    assert plans.parse_param("agent.hidden=128x128x128, 64x64") == (
        "agent.hidden",
        ("128x128x128", "64x64"),
    )
    with pytest.raises(ConfigError):
        plans.parse_param("agent.hidden")
    assert plans.parse_seeds("3") == (0, 1, 2)
    assert plans.parse_seeds("3", first=10) == (10, 11, 12)
    assert plans.parse_seeds("4,1") == (4, 1)
    with pytest.raises(ConfigError):
        plans.parse_seeds("1,1")


def test_plans():
    base = tiny_cfg()
    p = plans.study_plan(base, ["drdqn", "dqn"], (0, 1))
    pairs = p.pairs()
    assert [(s.group, s.seed, s.run_dir) for s in pairs] == [
        ("drdqn", 0, "runs/drdqn/seed_0"),
        ("drdqn", 1, "runs/drdqn/seed_1"),
        ("dqn", 0, "runs/dqn/seed_0"),
        ("dqn", 1, "runs/dqn/seed_1"),
    ]
    cfg = config_io.from_dict(TrainConfig, pairs[3].config)
    assert cfg.seed == 1 and cfg.agent.method == "dqn" and cfg.agent.hidden == (16,)
    assert plans.Plan.from_dict(json.loads(json.dumps(p.to_dict()))) == p
    with pytest.raises(ConfigError):
        plans.study_plan(base, ["dqn", "dqn"], (0,))

    s = plans.sweep_plan(
        base, [("agent.hidden", ("8x8", "16")), ("agent.learning_rate", ("1e-3", "5e-4"))], (0,)
    )
    assert [g.label for g in s.groups] == [
        "agent.hidden=8x8",
        "agent.hidden=16",
        "agent.learning_rate=1e-3",
        "agent.learning_rate=5e-4",
    ]
    assert s.groups[0].config["agent"]["hidden"] == [8, 8]
    assert s.groups[0].config["agent"]["learning_rate"] == 1e-3  # the others at base values
    # An invalid value is refused before anything is made, naming it (as --methods).
    for bad in ("-1", "fast"):
        with pytest.raises(ConfigError, match=rf"--param agent.learning_rate={bad}: .*learning"):
            plans.sweep_plan(base, [("agent.learning_rate", ("1e-3", bad))], (0,))
    with pytest.raises(ConfigError, match="unknown setting"):
        plans.sweep_plan(base, [("agent.nope", ("1",))], (0,))
    # A folder keeps its base configuration.
    other = plans.study_plan(base.replace(episodes=5), ["dqn"], (0,))
    with pytest.raises(ConfigError, match="episodes: 4 -> 5"):
        plans.check_same_study(p, other)


def test_projection_and_scheduling():
    assert timing.lpt_makespan([3, 3, 2, 2], 2) == 5
    assert timing.lpt_makespan([3, 3, 2, 2, 2], 2) == 7  # LPT, not the optimum 6
    assert timing.lpt_makespan([5], 4) == 5
    p = timing.projection(
        {
            "drdqn": {"process_s_per_episode": 0.45, "seeds_per_process": 1, "overhead_s": 10},
            "dqn": {"process_s_per_episode": 0.15, "seeds_per_process": 1, "overhead_s": 10},
        },
        slots_per_machine=2,
        machines=(1, 25),
    )
    run_d, run_q = 10 + 7000 * 0.45, 10 + 7000 * 0.15
    assert p["core_hours"] == pytest.approx(25 * (run_d + run_q) / 3600, abs=0.01)
    one, many = p["wall_time"]
    assert one["worker_slots"] == 2
    total = 25 * (run_d + run_q)
    assert total / 2 <= one["wall_hours"] * 3600 + 2 <= total / 2 + run_d
    assert many["wall_hours"] == pytest.approx(run_d / 3600, abs=1e-3)  # 50 slots, 50 runs
    p = study.projection_only({"dqn": 1.0}, slots_per_machine=1, machines=(1,))
    assert p["per_method"]["dqn"]["processes"] == 25
    assert p["wall_time"][0]["wall_hours"] == pytest.approx(25 * 7000 / 3600, abs=1e-3)
    # Vectorised: 25 seeds in groups of 4 make 7 processes.
    p = timing.projection(
        {"dqn": {"process_s_per_episode": 2.0, "seeds_per_process": 4}},
        slots_per_machine=7,
        machines=(1,),
    )
    assert p["per_method"]["dqn"]["processes"] == 7
    assert p["wall_time"][0]["wall_hours"] == pytest.approx(2.0 * 7000 / 3600, abs=1e-3)


def test_trailing_mean_is_the_training_logs():
    x = np.array([1.0, 2, 3, 4, 5])
    assert aggregate.trailing_mean(x, 2).tolist() == [1, 1.5, 2.5, 3.5, 4.5]
    assert aggregate.trailing_mean(x, 10).tolist() == [1, 1.5, 2, 2.5, 3]


# ------------------------------------------------------------------------------------------
# The local pool, through the command line, killed and resumed


def _wait_for(path: Path, proc, timeout=300):
    t0 = time.monotonic()
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"the study ended before {path} appeared: {proc.returncode}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"{path} did not appear in {timeout} s")
        time.sleep(0.05)


def _gone(pgid, timeout=60):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """`xrlflight study` on the local pool (one worker), SIGKILLed once the second pair has
    its first checkpoint, then run again to the end."""
    tmp = tmp_path_factory.mktemp("study")
    cfg_file = tmp / "tiny.toml"
    config_io.save(tiny_cfg(episodes=6), cfg_file)
    out = tmp / "s"
    args = [
        "study",
        "--config",
        str(cfg_file),
        "--seeds",
        "2",
        "--methods",
        "drdqn,dqn",
        "--out",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "xrlflight.cli", *args],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for(out / "runs/drdqn/seed_1/checkpoint.npz", proc)
        first = mtimes(out / "runs/drdqn/seed_0")
        # Kill the parent only: its worker must die with it (and so free the run folder).
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        assert _gone(proc.pid), "a worker outlived the killed study"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    broken = json.loads((out / "study.json").read_text())
    assert not (out / "runs/drdqn/seed_1/run.json").exists()

    plan = plans.load_plan(out)[0]
    t0 = time.perf_counter()
    res = study.run_study(plan, out, log=lambda s: None)  # one worker per allowed core
    return {
        "out": out,
        "result": res,
        "first": first,
        "plan": broken,
        "seconds": time.perf_counter() - t0,
        "args": args,
    }


def test_killed_study_resumes_without_redoing_finished_pairs(killed_and_resumed, capsys):
    r = killed_and_resumed
    out = r["out"]
    by_pair = {(o["group"], o["seed"]): o for o in r["result"].outcomes}
    assert r["result"].failed == []
    assert by_pair[("drdqn", 0)]["status"] == state.SKIPPED
    assert mtimes(out / "runs/drdqn/seed_0") == r["first"]  # finished before: untouched
    # The broken pair was resumed from its checkpoint (episode 2, or 4 if the kill came
    # late), not started over; the others were trained.
    assert by_pair[("drdqn", 1)]["status"] == state.TRAINED
    assert by_pair[("drdqn", 1)]["resumed_from"] in (2, 4)
    assert by_pair[("dqn", 0)]["status"] == by_pair[("dqn", 1)]["status"] == state.TRAINED
    for m in ("drdqn", "dqn"):
        for s in (0, 1):
            info = json.loads((out / f"runs/{m}/seed_{s}/run.json").read_text())
            assert info["episodes"] == 6 and info["seed"] == s and info["method"] == m
            assert [int(x["episode"]) for x in rows_of(out / f"runs/{m}/seed_{s}")] == list(
                range(1, 7)
            )
    with open(out / "runs/drdqn/seed_1/metrics.csv") as f:
        walls = [float(row["wall_time_s"]) for row in csv.DictReader(f)]
    assert walls == sorted(walls)  # the resumed run's clock went on from its checkpoint
    # A third call has nothing to train.
    from xrlflight.cli import main

    before = {p: mtimes(p) for p in (out / "runs").glob("*/seed_*")}
    capsys.readouterr()
    assert main(r["args"]) == 0
    assert {p: mtimes(p) for p in (out / "runs").glob("*/seed_*")} == before
    assert "drdqn" in capsys.readouterr().out


def test_study_results(killed_and_resumed):
    out = killed_and_resumed["out"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "study" and summary["failed"] == []
    g = summary["groups"]
    assert g["drdqn"]["runs_finished"] == 2 and g["dqn"]["runs_finished"] == 2
    assert g["drdqn"]["training_time_s"]["n"] == 2
    ratio = summary["time_ratio_drdqn_dqn"]["training_time_per_run"]
    assert ratio == pytest.approx(
        g["drdqn"]["cost_per_run_s"]["mean"] / g["dqn"]["cost_per_run_s"]["mean"], rel=1e-2
    )
    proj = summary["projection"]
    assert set(proj["per_method"]) == {"drdqn", "dqn"} and proj["seeds"] == 25
    assert [r["machines"] for r in proj["wall_time"]] == [1, 2, 5, 10, 25]
    hours = [r["wall_hours"] for r in proj["wall_time"]]
    assert hours == sorted(hours, reverse=True) and hours[0] > 0
    md = (out / "summary.md").read_text()
    assert "drDQN / DQN training time" in md and "| machines |" in md
    for name in (
        "learning_curves.png",
        "loss_curves.png",
        "reward_types.png",
        "loss_types_drdqn.png",
    ):
        assert (out / "figures" / name).stat().st_size > 1000, name

    # The aggregate is the mean and sample sigma over the runs' own metrics.
    agg = read_metrics(out / "aggregate/drdqn.csv")
    runs = [read_metrics(out / f"runs/drdqn/seed_{s}/metrics.csv") for s in (0, 1)]
    assert agg["episode"].tolist() == list(range(1, 7)) and set(agg["runs"]) == {2}
    for col in ("return_total", "return_altitude", "return_total_ma", "loss_theta_tracking"):
        x = np.stack([r[col] for r in runs])
        np.testing.assert_allclose(agg[f"{col}_mean"], x.mean(0), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(agg[f"{col}_std"], x.std(0, ddof=1), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(
            agg[f"{col}_hi"] - agg[f"{col}_lo"], 2 * x.std(0, ddof=1), rtol=1e-4, atol=1e-5
        )
    sums = [sum(r[c] for c in r if c.startswith("loss_")) for r in runs]
    np.testing.assert_allclose(agg["loss_sum_mean"], np.mean(sums, axis=0), rtol=1e-5, atol=1e-6)
    # The per-type moving average uses the run's window (3 here), like return_total_ma.
    ma = np.mean([aggregate.trailing_mean(r["return_altitude"], 3) for r in runs], axis=0)
    np.testing.assert_allclose(agg["return_altitude_ma_mean"], ma, rtol=1e-5, atol=1e-6)
    dqn = read_metrics(out / "aggregate/dqn.csv")
    assert "loss_total_mean" in dqn and "loss_theta_tracking_mean" not in dqn


def test_summary_only_redoes_results(killed_and_resumed, capsys):
    from xrlflight.cli import main

    out = killed_and_resumed["out"]
    (out / "summary.md").unlink()
    assert (
        main(["study", "--out", str(out), "--summary-only", "--no-figures", "--machines", "1,3"])
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert [r["machines"] for r in summary["projection"]["wall_time"]] == [1, 3]
    assert (out / "summary.md").is_file()
    # Another base configuration in the same folder is refused.
    capsys.readouterr()
    assert main(["study", "--preset", "thesis", "--episodes", "4", "--out", str(out)]) == 2
    assert "another base configuration" in capsys.readouterr().err


def test_projection_flag(capsys):
    from xrlflight.cli import main

    assert (
        main(
            [
                "study",
                "--project",
                "drdqn=0.45,dqn=0.15",
                "--workers",
                "2",
                "--machines",
                "1,10",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "| 1 | 2 |" in text and "| 10 | 20 |" in text and "drdqn" in text
    assert main(["study", "--seeds", "2"]) == 2  # no --out


# ------------------------------------------------------------------------------------------
# Failures


def test_failed_pairs_are_reported_and_the_others_finish(tmp_path, capsys):
    """A sweep where one pair's worker raises (corrupt checkpoint); an invalid value is refused
    before anything runs (test_plans, test_bad_input)."""
    from xrlflight.cli import main

    cfg_file = tmp_path / "tiny.toml"
    config_io.save(tiny_cfg(), cfg_file)
    out = tmp_path / "sweep"
    bad = out / "runs/agent.learning_rate=1e-3/seed_1"
    bad.mkdir(parents=True)
    config_io.save(tiny_cfg(seed=1), bad / "config.toml")
    (bad / "checkpoint.npz").write_bytes(b"not a checkpoint")
    rc = main(
        [
            "sweep",
            "--config",
            str(cfg_file),
            "--param",
            "agent.learning_rate=1e-3",
            "--seeds",
            "2",
            "--out",
            str(out),
            "--no-figures",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 1
    summary = json.loads((out / "summary.json").read_text())
    failed = {(f["group"], f["seed"]): f["error"] for f in summary["failed"]}
    assert set(failed) == {("agent.learning_rate=1e-3", 1)}
    assert "CheckpointError" in failed[("agent.learning_rate=1e-3", 1)]
    assert "FAILED" in err
    good = summary["groups"]["agent.learning_rate=1e-3"]
    assert good["runs_finished"] == 1 and good["seeds_finished"] == [0]
    assert (out / "runs/agent.learning_rate=1e-3/seed_0/agent.npz").is_file()
    assert "## Failed pairs" in (out / "summary.md").read_text()


def test_a_dying_worker_is_reported(tmp_path):
    """A worker process that dies without a word (here: killed by a signal) fails its pair."""
    import multiprocessing
    import threading

    plan = plans.study_plan(tiny_cfg(), ["dqn"], (0,))
    (spec,) = plan.pairs()
    seen = []
    before = {p.pid for p in multiprocessing.active_children()}
    t = threading.Thread(target=runners.run_local, args=([[spec]], tmp_path, 1, seen.append))
    t.start()
    try:
        t0 = time.monotonic()
        while True:
            new = [p for p in multiprocessing.active_children() if p.pid not in before]
            if new or time.monotonic() - t0 > 60:
                break
            time.sleep(0.01)
        assert new, "no worker process started"
        os.kill(new[0].pid, signal.SIGKILL)
    finally:
        t.join(timeout=120)
    (o,) = seen
    assert o["status"] == state.FAILED and "worker process died (exit code -9)" in o["error"]


def test_sweep_figures(tmp_path):
    """Figures 5.1-5.12 style: one curve per value, from finished runs (made here directly)."""
    base = tiny_cfg(episodes=2, chunk_episodes=1, checkpoint_every_episodes=1)
    plan = plans.sweep_plan(base, [("agent.batch_size", ("32", "64"))], (0, 1))
    for spec in plan.pairs():
        # Fake finished runs: real folders would take training; the report only reads files.
        d = tmp_path / spec.run_dir
        d.mkdir(parents=True)
        config_io.save(config_io.from_dict(TrainConfig, spec.config), d / "config.toml")
        cols = [
            "episode",
            "env_steps",
            "return_theta_tracking",
            "return_load_factor",
            "return_altitude",
            "return_total",
            "return_total_ma",
            "loss_total",
            "epsilon",
            "updates",
            "wall_time_s",
        ]
        rng = np.random.default_rng(spec.seed)
        with open(d / "metrics.csv", "w") as f:
            f.write(",".join(cols) + "\n")
            for ep in (1, 2):
                r = rng.normal(size=3)
                f.write(
                    f"{ep},{600 * ep},{r[0]},{r[1]},{r[2]},{r.sum()},{r.sum()},0.5,0.7,"
                    f"600,{ep * 1.5}\n"
                )
        (d / "agent.npz").write_bytes(b"x")
        (d / "run.json").write_text(
            json.dumps({"episodes": 2, "training_time_s": 3.0, "final_moving_average": -1.0})
        )
    summary = study_summary.write_results(plan, tmp_path, [], workers=1)
    assert summary["figures"] == [
        "figures/sweep_agent.batch_size_learning.png",
        "figures/sweep_agent.batch_size_loss.png",
    ]
    assert "projection" not in summary
    assert summary["groups"]["agent.batch_size=64"]["process_s_per_episode"]["mean"] == 1.5


# ------------------------------------------------------------------------------------------
# Vectorised: several seeds in one vmapped program


def test_vectorised_seeds_match_seeds_trained_alone(tmp_path):
    """Seeds trained as one vmapped group (and resumed from their own checkpoints, and mixed
    with a seed that was trained alone for a while) give the metrics of each seed alone.

    Tolerance rtol 1e-3 on returns, 1e-2 on losses (counters exact): a batched matrix product
    may round differently from a single one (float32, relative 1e-7 per operation; the
    losses drift by up to 3e-3 over these 2400 updates as measured with JAX 0.10), while any
    real difference (another key, a missed update, a wrong slice) changes them at order 1.
    Actions are random (epsilon 1), so that rounding never flips a greedy choice."""
    # Random actions (epsilon 1): a greedy agent turns rounding into an argmax that flips;
    # and Adam's epsilon at 1e-4: with 1e-8, a weight whose gradient is rounding noise moves
    # by a full step of the learning rate every update (m / sqrt(v) is +-1 for any noise).
    cfg = tiny_cfg(agent=tiny_agent(epsilon_start=1.0, epsilon_end=1.0, adam_eps=1e-4))
    alone = tmp_path / "alone"
    for s in (1, 2, 3):
        train_run(cfg.replace(seed=s), alone / f"seed_{s}", **QUIET)

    plan = plans.study_plan(cfg, ["drdqn"], (1, 2, 3))
    specs = plan.pairs()
    sdir = tmp_path / "group"
    with pytest.raises(KeyboardInterrupt):  # seed 1 trained alone to episode 2, then stopped
        train_run(cfg.replace(seed=1), sdir / specs[0].run_dir, stop_after_episodes=2, **QUIET)
    # Seeds 2 and 3 start together; seed 1 goes on from its checkpoint (another subgroup).
    # The group is stopped at episode 2 like a killed study.
    got = tasks.execute_task(specs, sdir, stop_after_episodes=2)
    by_seed = {o["seed"]: o for o in got}
    assert by_seed[1]["status"] == state.TRAINED and by_seed[1]["resumed_from"] == 2
    assert by_seed[2]["status"] == by_seed[3]["status"] == state.FAILED
    assert "interrupted" in by_seed[2]["error"]
    # Resume: seed 1 is skipped; seeds 2 and 3 go on together from their own checkpoints.
    got = tasks.execute_task(specs, sdir)
    by_seed = {o["seed"]: o for o in got}
    assert by_seed[1]["status"] == state.SKIPPED
    assert by_seed[2]["resumed_from"] == by_seed[3]["resumed_from"] == 2
    assert by_seed[2]["group_size"] == 2
    for s in (1, 2, 3):
        assert_same_metrics(alone / f"seed_{s}", sdir / f"runs/drdqn/seed_{s}", loss_rtol=1e-2)
    info = json.loads((sdir / "runs/drdqn/seed_3/run.json").read_text())
    assert info["group_size"] == 2 and info["group_seeds"] == [2, 3]
    # Each seed's folder is an ordinary run folder: its agent loads on its own.
    from xrlflight.runs.agent_file import load_agent

    a = load_agent(sdir / "runs/drdqn/seed_2")
    b = load_agent(alone / "seed_2")
    import jax

    for x, y in zip(
        jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params), strict=True
    ):
        # measured drift 3e-3 after 2400 updates (JAX 0.10); another seed's or another
        # slice's weights differ everywhere, and its returns above already differ
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-2, atol=1e-2)
