"""A training run on disk: configuration, metrics log, checkpoints, resume, export, figure.

Layout of a run folder:
    config.toml        the TrainConfig (the run's single source of settings)
    metrics.csv        one row per episode (plain CSV: pandas.read_csv works)
    checkpoint.npz     the full training state at the last checkpoint (resume from here)
    agent.npz          the exported agent (parameters + configuration + metadata)
    learning_curve.png total reward per episode and its moving average
    run.json           version, seed, episodes, steps, wall time, steps per second
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import jax
import numpy as np

from xrlflight import __version__
from xrlflight.agents import trainer as trainer_mod
from xrlflight.common import config_io
from xrlflight.common.files import write_text_atomic
from xrlflight.runs import checkpoint
from xrlflight.runs.agent_file import save_agent
from xrlflight.runs.config import TrainConfig, make_env

CONFIG_FILE = "config.toml"
METRICS_FILE = "metrics.csv"
CHECKPOINT_FILE = "checkpoint.npz"
AGENT_FILE = "agent.npz"
RUN_FILE = "run.json"


class RunExistsError(FileExistsError):
    pass


def slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def metric_columns(reward_names, q_names) -> list[str]:
    cols = ["episode", "env_steps"]
    cols += [f"return_{slug(n)}" for n in reward_names]
    cols += ["return_total", "return_total_ma"]
    cols += [f"loss_{slug(n)}" for n in q_names]
    cols += ["epsilon", "updates", "wall_time_s"]
    return cols


@dataclass
class RunResult:
    out_dir: Path
    episodes: int
    env_steps: int
    wall_time_s: float
    steps_per_s: float
    final_moving_average: float


def _q_names(cfg: TrainConfig, reward_names) -> tuple[str, ...]:
    return tuple(reward_names) if cfg.agent.decomposed else ("total",)


def _effective_chunk(cfg: TrainConfig) -> int:
    # Chunks must tile the run exactly, so that a resumed run replays the same computation.
    return math.gcd(cfg.episodes, cfg.chunk_episodes, cfg.checkpoint_every)


def train_run(
    cfg: TrainConfig | None,
    out_dir: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    stop_after_episodes: int | None = None,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> RunResult:
    """Train (or resume) a run in out_dir. stop_after_episodes simulates an interruption."""
    out = Path(out_dir)
    if resume:
        if not (out / CONFIG_FILE).is_file():
            raise FileNotFoundError(f"nothing to resume in {out}: no {CONFIG_FILE}")
        saved = config_io.load(TrainConfig, out / CONFIG_FILE)
        if cfg is not None and cfg != saved:
            raise config_io.ConfigError(
                f"--resume uses the configuration saved in {out / CONFIG_FILE}; "
                "the one given differs (drop it, or start a new run)"
            )
        cfg = saved
    else:
        cfg = cfg or TrainConfig()
        if out.exists() and any(out.iterdir()):
            if not overwrite:
                raise RunExistsError(
                    f"{out} already holds a run; use --resume to continue it or --overwrite "
                    "to replace it"
                )
            for name in (
                CONFIG_FILE,
                METRICS_FILE,
                CHECKPOINT_FILE,
                AGENT_FILE,
                RUN_FILE,
                "learning_curve.png",
            ):
                (out / name).unlink(missing_ok=True)
        out.mkdir(parents=True, exist_ok=True)
        config_io.save(cfg, out / CONFIG_FILE)

    env = make_env(cfg)
    chunk = _effective_chunk(cfg)
    trainer = trainer_mod.make_trainer(env, cfg.agent, chunk_episodes=chunk)
    q_names = _q_names(cfg, env.reward_names)
    columns = metric_columns(env.reward_names, q_names)

    carry = trainer.init(jax.random.PRNGKey(cfg.seed))
    wall_before = 0.0
    rows: list[list] = []
    if resume and (out / CHECKPOINT_FILE).is_file():
        carry, meta = load_checkpoint(out / CHECKPOINT_FILE, carry)
        wall_before = float(meta["wall_time_s"])
        rows = _read_metrics(out / METRICS_FILE, columns, int(carry.episode))
        log(f"resuming {out} at episode {int(carry.episode)} of {cfg.episodes}")
    elif resume:
        log(f"no checkpoint in {out} yet: starting from episode 0")
    _write_metrics(out / METRICS_FILE, columns, rows)

    done = int(carry.episode)
    totals = [r[columns.index("return_total")] for r in rows]
    bar = _progress(progress, cfg.episodes, done)
    t_start = time.perf_counter()
    steps_at_start = int(carry.global_step)
    try:
        while done < cfg.episodes:
            steps_before = int(carry.global_step)
            carry, m = trainer.train_chunk(carry)
            m = jax.device_get(m)
            steps_after_episode = steps_before + np.cumsum(np.asarray(m["length"]))
            wall = wall_before + time.perf_counter() - t_start
            new_rows = []
            for i in range(chunk):
                ep = done + i + 1
                ret = np.asarray(m["return"][i], float)
                totals.append(float(ret.sum()))
                window = totals[-cfg.moving_average_episodes :]
                new_rows.append(
                    [
                        ep,
                        int(steps_after_episode[i]),
                        *ret.tolist(),
                        float(ret.sum()),
                        float(np.mean(window)),
                        *np.asarray(m["loss"][i], float).tolist(),
                        float(m["epsilon"][i]),
                        int(m["updates"][i]),
                        round(wall, 3),
                    ]
                )
            rows.extend(new_rows)
            _append_metrics(out / METRICS_FILE, new_rows)
            done = int(carry.episode)
            elapsed = time.perf_counter() - t_start
            sps = (int(carry.global_step) - steps_at_start) / max(elapsed, 1e-9)
            if bar is not None:
                bar.set_postfix_str(
                    f"{sps:,.0f} steps/s, avg {np.mean(totals[-cfg.moving_average_episodes :]):.1f}"
                )
                bar.update(chunk)
            if done % cfg.checkpoint_every == 0 or done >= cfg.episodes:
                save_checkpoint(out / CHECKPOINT_FILE, carry, cfg, wall)
            if (
                stop_after_episodes is not None
                and done >= stop_after_episodes
                and done < cfg.episodes
            ):
                raise KeyboardInterrupt(f"stopped after {done} episodes")
    finally:
        if bar is not None:
            bar.close()

    wall = wall_before + time.perf_counter() - t_start
    steps = int(carry.global_step)
    meta = {
        "version": __version__,
        "seed": cfg.seed,
        "episodes": done,
        "env_steps": steps,
        "training_time_s": round(wall, 2),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "method": cfg.agent.method,
    }
    save_agent(out / AGENT_FILE, carry.params, cfg, meta)
    sps = steps / max(wall, 1e-9)
    run_info = meta | {
        "steps_per_s": round(sps, 1),
        "final_moving_average": float(np.mean(totals[-cfg.moving_average_episodes :])),
    }
    write_text_atomic(out / RUN_FILE, json.dumps(run_info, indent=2) + "\n")
    try:
        from xrlflight.runs.figures import learning_curve

        learning_curve(
            out / METRICS_FILE,
            out / "learning_curve.png",
            title=f"{cfg.agent.method}, seed {cfg.seed}",
        )
    except Exception as err:  # a figure must never lose a finished run
        log(f"warning: could not draw the learning curve: {err}")
    return RunResult(out, done, steps, wall, sps, run_info["final_moving_average"])


def save_checkpoint(path: Path, carry, cfg: TrainConfig, wall_time_s: float) -> Path:
    meta = {
        "format": checkpoint.CHECKPOINT_FORMAT,
        "version": __version__,
        "config": config_io.to_dict(cfg),
        "episode": int(carry.episode),
        "global_step": int(carry.global_step),
        "wall_time_s": wall_time_s,
    }
    return checkpoint.save_npz(path, carry, meta)


def load_checkpoint(path: Path, template):
    arrays, meta = checkpoint.read_npz(path, checkpoint.CHECKPOINT_FORMAT)
    return checkpoint.restore_tree(arrays, template, path), meta


def _progress(enabled: bool, total: int, initial: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="ep", desc="training", dynamic_ncols=True)


def _write_metrics(path: Path, columns, rows) -> None:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(columns)
    w.writerows(rows)
    write_text_atomic(path, buf.getvalue())


def _append_metrics(path: Path, rows) -> None:
    with open(path, "a", newline="") as f:
        csv.writer(f).writerows(rows)


def _read_metrics(path: Path, columns, episodes: int) -> list[list]:
    """The rows up to the checkpoint's episode (later rows are redone after a resume)."""
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header != columns:
            raise checkpoint.CheckpointError(f"{path}: unexpected columns {header}")
        rows = []
        for r in reader:
            if r and int(r[0]) <= episodes:
                rows.append(
                    [
                        int(r[0]),
                        int(r[1]),
                        *map(float, r[2:-3]),
                        float(r[-3]),
                        int(r[-2]),
                        float(r[-1]),
                    ]
                )
    return rows
