"""Tasks: the work one worker process does (any process: local pool, Ray, or this one).

A task is one pair trained alone, or up to `vectorize` seeds of one group that stand at the
same episode, trained in one process as one vmapped program (studies/vector.py). Every pair
is a resumable run: a finished one is skipped, a started one resumed from its checkpoint.

This module imports no JAX at import time: worker processes set their thread flags first.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

from xrlflight.common.config_io import ConfigError
from xrlflight.common.files import folder_lock
from xrlflight.studies.plan import RunSpec, train_config
from xrlflight.studies.state import (
    SKIPPED,
    TRAINED,
    checkpoint_position,
    failure,
    outcome,
    run_info,
    run_state,
)


def make_tasks(specs: list[RunSpec], study_dir: Path, vectorize: int) -> list[list[RunSpec]]:
    """Tasks for the pending pairs: single pairs, or up to `vectorize` seeds of one group that
    stand at the same episode in one task."""
    if vectorize <= 1:
        return [[s] for s in specs]
    by_key: dict[tuple, list[RunSpec]] = {}
    for s in specs:
        try:
            pos = checkpoint_position(study_dir / s.run_dir)[0]
        except Exception:  # the worker reports it
            pos = -1
        by_key.setdefault((s.group, pos), []).append(s)
    tasks = []
    for group_specs in by_key.values():
        for i in range(0, len(group_specs), vectorize):
            tasks.append(group_specs[i : i + vectorize])
    # Longest first: whole groups before leftovers, so that the pool drains evenly.
    return sorted(tasks, key=len, reverse=True)


def execute_task(
    specs: Sequence[RunSpec],
    study_dir: str | Path,
    report: Callable[[dict], None] = lambda o: None,
    stop_after_episodes: int | None = None,
) -> list[dict]:
    """Train the pairs of one task: one pair alone, or several seeds of one group vmapped.
    Returns one outcome per pair (never raises for a pair's failure); `report` is called
    with each outcome as soon as it is known."""
    study_dir = Path(study_dir)
    out = []

    def emit(o):
        out.append(o)
        report(o)

    if len(specs) == 1:
        emit(execute_one(specs[0], study_dir, stop_after_episodes))
        return out
    from xrlflight.studies import vector  # JAX: only once the worker is set up

    vector.execute_group(list(specs), study_dir, emit, stop_after_episodes)
    return out


def execute_one(spec: RunSpec, study_dir: Path, stop_after_episodes: int | None) -> dict:
    """Train one pair alone (or skip it when finished); its outcome, never an exception."""
    from xrlflight.runs.training import train_run

    run_dir = study_dir / spec.run_dir
    messages: list[str] = []
    t0 = time.perf_counter()
    try:
        if spec.config is None:
            raise ConfigError(spec.error or "invalid configuration")
        state = run_state(run_dir, spec.config)
        if state == "done":
            return outcome(spec, SKIPPED, **run_info(run_dir))
        cfg = train_config(spec.config)
        with folder_lock(run_dir):
            start = checkpoint_position(run_dir)[0] if state == "resume" else 0
            train_run(
                cfg if state == "new" else None,
                run_dir,
                resume=state == "resume",
                overwrite=state == "new",
                progress=False,
                log=messages.append,
                stop_after_episodes=stop_after_episodes,
            )
        return outcome(
            spec,
            TRAINED,
            **run_info(run_dir)
            | {
                "resumed_from": start,
                "group_size": 1,
                "seconds": round(time.perf_counter() - t0, 2),
                "log": messages,
            },
        )
    except KeyboardInterrupt as err:
        return failure(spec, f"interrupted ({err})" if str(err) else "interrupted")
    except Exception as err:
        return failure(spec, err, traceback.format_exc())
