"""A tiny study on a local Ray instance started by the runner (`--ray local`).

Ray is an optional dependency (pip install 'xrlflight[ray]'); CI installs it with the test
extra so that this runs there. Ray's start-up takes some tens of seconds: one test only.
"""

import json

import pytest

ray = pytest.importorskip("ray")

from tiny_configs import tiny_agent  # noqa: E402

from xrlflight.common import config_io  # noqa: E402
from xrlflight.runs.config import TrainConfig  # noqa: E402


# Ray launches its daemons with fork + exec; JAX warns about any fork in its process.
@pytest.mark.filterwarnings("ignore:os.fork\\(\\) was called:RuntimeWarning")
def test_study_on_a_local_ray_instance(tmp_path, capsys):
    from xrlflight.cli import main

    cfg = TrainConfig(
        episodes=4,
        chunk_episodes=2,
        checkpoint_every_episodes=2,
        moving_average_episodes=3,
        agent=tiny_agent(epsilon_decay_episodes=4),
    )
    config_io.save(cfg, tmp_path / "tiny.toml")
    out = tmp_path / "study"
    # Two tasks: one per method, each two seeds vmapped in one Ray worker.
    args = ["study", "--config", str(tmp_path / "tiny.toml"), "--seeds", "2"]
    args += ["--out", str(out), "--ray", "local", "--workers", "2", "--vectorize", "2"]
    assert main([*args, "--no-figures"]) == 0
    assert not ray.is_initialized()  # the instance it started is stopped again
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == []
    assert json.loads((out / "study.json").read_text())["runner"] == "ray:local"
    for m in ("drdqn", "dqn"):
        g = summary["groups"][m]
        assert g["runs_finished"] == 2 and g["seeds_per_process"] == 2
        for s in (0, 1):
            info = json.loads((out / f"runs/{m}/seed_{s}/run.json").read_text())
            assert info["episodes"] == 4 and info["group_size"] == 2
    assert "time_ratio_drdqn_dqn" in summary and "projection" in summary
    capsys.readouterr()
