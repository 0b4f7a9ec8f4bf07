"""Several seeds of one configuration trained in one process as one vmapped program.

Each seed keeps its own ordinary run folder (the layout of xrlflight.runs.run_folder): its own
config.toml, metrics.csv, checkpoint.npz (its slice of the group's state), agent.npz, run.json
and learning curve. So a seed trained here can be resumed alone by `train_run(...,
resume=True)` or `xrlflight train --resume`, and a seed trained alone can join a group later.

A group resumes from its seeds' own checkpoints. Seeds that stand at different points (a study
killed between two seeds' checkpoint writes, or a seed that was trained alone for a while) are
split into subgroups that each stand at one point, and each subgroup is trained as one
program. The wall time of a seed is the group's wall time (run.json adds `group_size`).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from pathlib import Path

from xrlflight.common import config_io
from xrlflight.common.files import folder_lock
from xrlflight.runs import training
from xrlflight.runs.run_folder import RunFolder
from xrlflight.studies.plan import RunSpec, train_config
from xrlflight.studies.state import (
    SKIPPED,
    TRAINED,
    failure,
    outcome,
    run_info,
    run_state,
)


def execute_group(
    specs: list[RunSpec],
    study_dir: Path,
    emit: Callable[[dict], None],
    stop_after_episodes: int | None = None,
) -> None:
    """Train the seeds of `specs` (one group: configurations equal but for the seed)."""
    folders: list[tuple[RunSpec, RunFolder, bool]] = []
    for spec in specs:
        try:
            if spec.config is None:
                raise config_io.ConfigError(spec.error or "invalid configuration")
            state = run_state(study_dir / spec.run_dir, spec.config)
            if state == "done":
                emit(outcome(spec, SKIPPED, **run_info(study_dir / spec.run_dir)))
                continue
            folder = RunFolder(study_dir / spec.run_dir, train_config(spec.config))
            folders.append((spec, folder, state == "resume"))
        except Exception as err:
            emit(failure(spec, err, traceback.format_exc()))
    if not folders:
        return
    base = folders[0][1].cfg.replace(seed=0)
    for _, f, _ in folders[1:]:
        if f.cfg.replace(seed=0) != base:
            raise ValueError("a vectorised group must share its configuration but the seed")

    locks = []
    try:
        for _, f, _ in folders:
            lock = folder_lock(f.out)
            lock.__enter__()
            locks.append(lock)
        template = training.checkpoint_template(base)
        parts: dict[int, list[tuple[RunSpec, RunFolder, int]]] = {}
        for spec, f, resume in folders:
            try:
                if resume:
                    f.load(template)
                else:
                    f.start_new()
                parts.setdefault(f.episode, []).append((spec, f, f.episode))
            except Exception as err:
                emit(failure(spec, err, traceback.format_exc()))
        # Subgroups that stand at one episode train as one program each.
        for part in parts.values():
            _train_part(part, emit, stop_after_episodes)
    finally:
        for lock in reversed(locks):
            lock.__exit__(None, None, None)


def _train_part(part, emit, stop_after_episodes: int | None) -> None:
    t0 = time.perf_counter()
    try:
        training.train_group(
            [f for _, f, _ in part], stop_after_episodes=stop_after_episodes
        )
    except KeyboardInterrupt as err:
        for spec, _, _ in part:
            emit(failure(spec, f"interrupted ({err})" if str(err) else "interrupted"))
        return
    except Exception as err:
        tb = traceback.format_exc()
        for spec, _, _ in part:
            emit(failure(spec, err, tb))
        return
    seconds = round(time.perf_counter() - t0, 2)
    for spec, f, start in part:
        info = run_info(f.out) | {"resumed_from": start, "group_size": len(part)}
        emit(outcome(spec, TRAINED, **info | {"seconds": seconds}))
