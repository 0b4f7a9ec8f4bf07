"""Studies: many resumable training runs (method x seed, or parameter value x seed) at once.

run_study trains every pair of a plan (studies/plan.py) that is not finished yet, then writes
the results (studies/summary.py); docs/studies.md is the manual. Runs go through one runner
(studies/runners.py): a local pool of processes (one per core, each pinned to its core and to
one XLA thread) or a Ray cluster. Every pair is a resumable run, so calling the study again
skips finished pairs and resumes broken ones; a pair that fails is reported with its error
and the others go on. With `vectorize=K`, up to K seeds of one group share one process and
one compiled program (studies/tasks.py, studies/vector.py), each still writing its own run
folder.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from xrlflight.common.config_io import ConfigError
from xrlflight.studies.plan import STUDY_FILE, Plan, check_same_study, load_plan, save_plan
from xrlflight.studies.runners import available_cpus, run_local, run_ray
from xrlflight.studies.state import FAILED, SKIPPED, failure, outcome, run_info, run_state
from xrlflight.studies.summary import write_results
from xrlflight.studies.tasks import make_tasks
from xrlflight.studies.timing import projection


@dataclass
class StudyResult:
    study_dir: Path
    outcomes: list[dict] = field(default_factory=list)
    summary: dict | None = None

    @property
    def failed(self) -> list[dict]:
        return [o for o in self.outcomes if o["status"] == FAILED]


def run_study(
    plan: Plan,
    study_dir: str | Path,
    *,
    workers: int | None = None,
    ray_address: str | None = None,
    vectorize: int = 1,
    figures: bool = True,
    machines: Sequence[int] = (1, 2, 5, 10, 25),
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr, flush=True),
    stop_after_episodes: int | None = None,
) -> StudyResult:
    """Train every pair of the plan not yet finished, then write the aggregate, the summary
    and the figures. Never raises for a failed pair: see StudyResult.failed."""
    study_dir = Path(study_dir).resolve()
    # Checks that need no folder come before it is created.
    if vectorize < 1:
        raise ConfigError(f"--vectorize must be at least 1, got {vectorize}")
    n_workers = len(available_cpus()) if workers is None else workers
    if n_workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {n_workers}")
    if study_dir.exists() and not study_dir.is_dir():
        raise NotADirectoryError(f"{study_dir} is a file, not a folder for the study")
    if (study_dir / STUDY_FILE).is_file():
        check_same_study(load_plan(study_dir)[0], plan)
    study_dir.mkdir(parents=True, exist_ok=True)
    save_plan(
        plan,
        study_dir,
        {
            "workers": n_workers,
            "vectorize": vectorize,
            "runner": f"ray:{ray_address}" if ray_address else "local",
        },
    )

    result = StudyResult(study_dir)
    specs = plan.pairs()
    pending = []
    for s in specs:  # what needs no worker: invalid pairs, finished pairs, foreign folders
        if s.config is None:
            result.outcomes.append(failure(s, ConfigError(s.error or "invalid configuration")))
            continue
        try:
            state = run_state(study_dir / s.run_dir, s.config)
        except Exception as err:
            result.outcomes.append(failure(s, err))
            continue
        if state == "done":
            result.outcomes.append(outcome(s, SKIPPED, **run_info(study_dir / s.run_dir)))
        else:
            pending.append(s)
    for o in result.outcomes:
        log(_describe(o))
    log(
        f"{len(specs)} pairs: {len(specs) - len(pending)} need no training, {len(pending)} to "
        f"train ({'ray ' + ray_address if ray_address else f'{n_workers} local worker(s)'}"
        f"{f', up to {vectorize} seeds per process' if vectorize > 1 else ''})"
    )

    total, done_count = len(pending), 0
    t0 = time.perf_counter()

    def on_outcome(o):
        nonlocal done_count
        done_count += 1
        result.outcomes.append(o)
        log(f"[{done_count}/{total}, {time.perf_counter() - t0:.0f} s] {_describe(o)}")

    if pending:
        tasks = make_tasks(pending, study_dir, vectorize)
        if ray_address:
            run_ray(tasks, study_dir, ray_address, workers, on_outcome, log, stop_after_episodes)
        else:
            run_local(tasks, study_dir, min(n_workers, len(tasks)), on_outcome, stop_after_episodes)
    result.summary = write_results(
        plan,
        study_dir,
        result.outcomes,
        figures=figures,
        machines=machines,
        workers=n_workers,
        log=log,
    )
    return result


def _describe(o: dict) -> str:
    who = f"{o['group']} seed {o['seed']}"
    if o["status"] == FAILED:
        return f"{who}: FAILED: {o.get('error')}"
    if o["status"] == SKIPPED:
        return f"{who}: finished before, skipped"
    text = f"{who}: trained {o.get('episodes')} episodes in {o.get('training_time_s')} s"
    if o.get("resumed_from"):
        text += f", resumed at episode {o['resumed_from']}"
    if o.get("group_size", 1) > 1:
        text += f", {o['group_size']} seeds in one process"
    if o.get("final_moving_average") is not None:
        text += f"; final moving average {o['final_moving_average']:.1f}"
    return text


def projection_only(per_episode_s: dict[str, float], **kw) -> dict:
    """The projection of the thesis-scale study from hand-given seconds per episode."""
    return projection(
        {
            m: {"process_s_per_episode": s, "seeds_per_process": 1, "overhead_s": 0.0}
            for m, s in per_episode_s.items()
        },
        **kw,
    )
