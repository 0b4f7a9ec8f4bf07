"""Several seeds of one configuration trained in one process as one vmapped program.

Each seed keeps its own ordinary run folder (the layout of experiments/training.py): its own
config.toml, metrics.csv, checkpoint.npz (its slice of the group's state), agent.npz, run.json
and learning curve. So a seed trained here can be resumed alone by `train_run(...,
resume=True)` or `xrlflight train --resume`, and a seed trained alone can join a group later.

A group resumes from its seeds' own checkpoints. Seeds that stand at different points (a study
killed between two seeds' checkpoint writes, or a seed that was trained alone for a while) are
split into subgroups that each stand at one point, and each subgroup is trained as one
program. The wall time of a seed is the group's wall time (run.json adds `group_size`).
"""

from __future__ import annotations

import dataclasses
import json
import time
import traceback
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

import jax
import numpy as np

from xrlflight import __version__
from xrlflight.agents import multiseed
from xrlflight.common import config_io
from xrlflight.common.files import write_text_atomic
from xrlflight.runs import training
from xrlflight.runs.agent_file import save_agent
from xrlflight.runs.config import TrainConfig, make_env
from xrlflight.studies.study import (
    SKIPPED,
    TRAINED,
    RunSpec,
    _failure,
    _run_info,
    _train_config,
    outcome,
    run_lock,
    run_state,
)


@dataclasses.dataclass
class _Seed:
    spec: RunSpec
    cfg: TrainConfig
    out: Path
    carry: object = None  # loaded checkpoint state, or None to start from the key
    wall_before: float = 0.0
    rows: list = dataclasses.field(default_factory=list)
    start: int = 0


def execute_group(
    specs: list[RunSpec],
    study_dir: Path,
    emit: Callable[[dict], None],
    stop_after_episodes: int | None = None,
) -> None:
    """Train the seeds of `specs` (one group: configurations equal but for the seed)."""
    seeds: list[_Seed] = []
    for spec in specs:
        try:
            if spec.config is None:
                raise config_io.ConfigError(spec.error or "invalid configuration")
            state = run_state(study_dir / spec.run_dir, spec.config)
            if state == "done":
                emit(outcome(spec, SKIPPED, **_run_info(study_dir / spec.run_dir)))
                continue
            seeds.append(_Seed(spec, _train_config(spec.config), study_dir / spec.run_dir))
            seeds[-1].start = -1 if state == "resume" else 0
        except Exception as err:
            emit(_failure(spec, err, traceback.format_exc()))
    if not seeds:
        return
    base = seeds[0].cfg.replace(seed=0)
    for s in seeds[1:]:
        if s.cfg.replace(seed=0) != base:
            raise ValueError("a vectorised group must share its configuration but the seed")

    locks = []
    try:
        for s in seeds:
            lock = run_lock(s.out)
            lock.__enter__()
            locks.append(lock)
        env = make_env(base)
        chunk = training._effective_chunk(base)
        q_names = training._q_names(base, env.reward_names)
        columns = training.metric_columns(env.reward_names, q_names)
        template = None
        ready: list[_Seed] = []
        for s in seeds:
            try:
                template = template or _template(env, base, chunk)
                _prepare(s, columns, template)
                ready.append(s)
            except Exception as err:
                emit(_failure(s.spec, err, traceback.format_exc()))
        # Subgroups that stand at one episode (and, in lockstep, one step count too).
        lockstep = multiseed.default_mode(env) == "lockstep"
        parts: dict[tuple[int, int], list[_Seed]] = {}
        for s in ready:
            pos = (0, 0) if s.carry is None else (int(s.carry.episode), int(s.carry.global_step))
            pos = pos if lockstep else (pos[0], 0)
            parts.setdefault(pos, []).append(s)
        for part in parts.values():
            try:
                _train_part(part, env, base, chunk, columns, emit, stop_after_episodes)
            except KeyboardInterrupt as err:
                for s in part:
                    emit(_failure(s.spec, f"interrupted ({err})" if str(err) else "interrupted"))
            except Exception as err:
                tb = traceback.format_exc()
                for s in part:
                    emit(_failure(s.spec, err, tb))
    finally:
        for lock in reversed(locks):
            lock.__exit__(None, None, None)


def _template(env, cfg: TrainConfig, chunk: int):
    from xrlflight.agents import trainer as trainer_mod

    return trainer_mod.make_trainer(env, cfg.agent, chunk_episodes=chunk).init(
        jax.random.PRNGKey(0)
    )


def _prepare(s: _Seed, columns, template) -> None:
    """Start a new run folder, or load a resumed one's checkpoint and metrics."""
    if s.start == 0:  # new: the same preparation as train_run(..., overwrite=True)
        s.out.mkdir(parents=True, exist_ok=True)
        for name in (
            training.CONFIG_FILE,
            training.METRICS_FILE,
            training.CHECKPOINT_FILE,
            training.AGENT_FILE,
            training.RUN_FILE,
            "learning_curve.png",
        ):
            (s.out / name).unlink(missing_ok=True)
        config_io.save(s.cfg, s.out / training.CONFIG_FILE)
        training._write_metrics(s.out / training.METRICS_FILE, columns, [])
        return
    path = s.out / training.CHECKPOINT_FILE
    if path.is_file():
        s.carry, meta = training.load_checkpoint(path, template)
        s.wall_before = float(meta["wall_time_s"])
        s.rows = training._read_metrics(
            s.out / training.METRICS_FILE, columns, int(s.carry.episode)
        )
    training._write_metrics(s.out / training.METRICS_FILE, columns, s.rows)
    s.start = 0 if s.carry is None else int(s.carry.episode)


def _train_part(
    part: list[_Seed],
    env,
    base: TrainConfig,
    chunk: int,
    columns,
    emit,
    stop_after_episodes: int | None,
) -> None:
    k = len(part)
    mt = multiseed.make_multiseed_trainer(env, base.agent, k, chunk_episodes=chunk)
    carry = mt.init(multiseed.seed_keys([s.cfg.seed for s in part]))
    if any(s.carry is not None for s in part):
        fresh = multiseed.unstack(carry, k)
        carry = multiseed.stack(
            [s.carry if s.carry is not None else f for s, f in zip(part, fresh, strict=True)]
        )
        del fresh
    for s in part:
        s.carry = None  # the group's carry holds it now
    totals = [[r[columns.index("return_total")] for r in s.rows] for s in part]
    done = part[0].start
    window = base.moving_average_episodes
    t_start = time.perf_counter()
    while done < base.episodes:
        steps_before = np.asarray(carry.global_step)
        carry, m = mt.train_chunk(carry)
        m = jax.device_get(m)
        if bool(m["desync"]):
            raise RuntimeError("the seeds of a lockstep group ended episodes on different steps")
        elapsed = time.perf_counter() - t_start
        for j, s in enumerate(part):
            steps_after = int(steps_before[j]) + np.cumsum(np.asarray(m["length"][j]))
            wall = s.wall_before + elapsed
            new_rows = []
            for i in range(chunk):
                ret = np.asarray(m["return"][j, i], float)
                totals[j].append(float(ret.sum()))
                new_rows.append(
                    [
                        done + i + 1,
                        int(steps_after[i]),
                        *ret.tolist(),
                        float(ret.sum()),
                        float(np.mean(totals[j][-window:])),
                        *np.asarray(m["loss"][j, i], float).tolist(),
                        float(m["epsilon"][j, i]),
                        int(m["updates"][j, i]),
                        round(wall, 3),
                    ]
                )
            s.rows.extend(new_rows)
            training._append_metrics(s.out / training.METRICS_FILE, new_rows)
        done += chunk
        if done % base.checkpoint_every == 0 or done >= base.episodes:
            for j, s in enumerate(part):
                training.save_checkpoint(
                    s.out / training.CHECKPOINT_FILE,
                    multiseed.select(carry, j),
                    s.cfg,
                    s.wall_before + elapsed,
                )
        if stop_after_episodes is not None and stop_after_episodes <= done < base.episodes:
            raise KeyboardInterrupt(f"stopped after {done} episodes")

    elapsed = time.perf_counter() - t_start
    for j, s in enumerate(part):
        wall = s.wall_before + elapsed
        one = multiseed.select(carry, j)
        steps = int(one.global_step)
        meta = {
            "version": __version__,
            "seed": s.cfg.seed,
            "episodes": done,
            "env_steps": steps,
            "training_time_s": round(wall, 2),
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "method": s.cfg.agent.method,
            "group_size": k,
            "group_seeds": [p.cfg.seed for p in part],
            "multiseed_mode": mt.mode,
        }
        save_agent(s.out / training.AGENT_FILE, one.params, s.cfg, meta)
        info = meta | {
            "steps_per_s": round(steps / max(wall, 1e-9), 1),
            "final_moving_average": float(np.mean(totals[j][-window:])),
        }
        write_text_atomic(s.out / training.RUN_FILE, json.dumps(info, indent=2) + "\n")
        try:
            from xrlflight.runs.figures import learning_curve

            learning_curve(
                s.out / training.METRICS_FILE,
                s.out / "learning_curve.png",
                title=f"{s.cfg.agent.method}, seed {s.cfg.seed}",
            )
        except Exception:  # a figure must never lose a finished run
            pass
        emit(
            outcome(
                s.spec,
                TRAINED,
                **_run_info(s.out)
                | {"resumed_from": s.start, "group_size": k, "seconds": round(elapsed, 2)},
            )
        )
