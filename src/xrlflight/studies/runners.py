"""Runners: the pairs' tasks on a local pool of processes or on a Ray cluster.

The local pool runs one process per core (spawned fresh for each task), each pinned to its
core and to one XLA thread, with the study's JAX compilation cache; a worker that dies reports
its pairs as failed and the others go on. Ray runs each task as a task of one CPU, on a Ray
instance started for the call or on a running cluster.

This module imports no JAX at import time: worker processes set their thread flags first.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing as mp
import os
import queue
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from xrlflight.common.config_io import ConfigError
from xrlflight.studies.plan import RunSpec
from xrlflight.studies.state import failure
from xrlflight.studies.tasks import execute_task

SINGLE_THREAD_FLAGS = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
CACHE_DIR = ".jax_cache"  # JAX's persistent compilation cache, shared by a study's workers


def _prepare_worker(cpu: int | None, study_dir: str | Path | None = None) -> None:
    """In a fresh worker process, before JAX initialises: one core, one XLA thread, the
    study's compilation cache (seeds of a group compile the same program), and die with the
    parent."""
    if study_dir is not None:
        os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(Path(study_dir) / CACHE_DIR))
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_multi_thread_eigen" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {SINGLE_THREAD_FLAGS}".strip()
    os.environ["OMP_NUM_THREADS"] = "1"
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, {cpu})
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PDEATHSIG


def _local_worker(
    task_id: int,
    specs: list,
    study_dir: str,
    cpu: int | None,
    results,
    parent: int,
    stop_after_episodes: int | None,
) -> None:
    _prepare_worker(cpu, study_dir)
    if os.getppid() != parent:  # the parent died before the death signal was armed
        return
    specs = [RunSpec(**s) for s in specs]
    try:
        execute_task(specs, study_dir, lambda o: results.put((task_id, o)), stop_after_episodes)
    except BaseException as err:  # reported; the others go on
        for s in specs:
            results.put((task_id, failure(s, err, traceback.format_exc())))
    results.put((task_id, None))


def available_cpus() -> list[int]:
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def run_local(
    tasks: list[list[RunSpec]],
    study_dir: Path,
    workers: int,
    on_outcome: Callable[[dict], None],
    stop_after_episodes: int | None = None,
    pin: bool = True,
) -> None:
    """A pool of `workers` processes (spawned fresh, one task each), worker slot i pinned to
    the i-th allowed core. A process that dies reports its pairs as failed."""
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    cpus = available_cpus()
    slots = deque(range(workers))
    pending = deque(enumerate(tasks))
    running: dict[int, tuple[Any, int, set]] = {}  # task id -> (process, slot, seeds left)
    try:
        while pending or running:
            while pending and slots:
                tid, specs = pending.popleft()
                slot = slots.popleft()
                cpu = cpus[slot % len(cpus)] if pin else None
                p = ctx.Process(
                    target=_local_worker,
                    args=(
                        tid,
                        [dataclasses.asdict(s) for s in specs],
                        str(study_dir),
                        cpu,
                        results,
                        os.getpid(),
                        stop_after_episodes,
                    ),
                    daemon=True,
                )
                p.start()
                running[tid] = (p, slot, {s.run_dir: s for s in specs})
            finished = _drain(results, running, on_outcome, timeout=0.5)
            for tid in list(running):
                p, slot, left = running[tid]
                if tid in finished or not p.is_alive():
                    if tid not in finished:
                        # It may have exited right after its last message: read what is left.
                        finished |= _drain(results, running, on_outcome, timeout=1.0)
                    p.join(timeout=5)
                    for spec in left.values():  # died without reporting these
                        on_outcome(failure(spec, f"worker process died (exit code {p.exitcode})"))
                    left.clear()
                    del running[tid]
                    slots.append(slot)
    finally:
        for p, _, _ in running.values():
            if p.is_alive():
                p.terminate()
        for p, _, _ in running.values():
            p.join(timeout=10)


def _drain(results, running, on_outcome, timeout: float) -> set:
    finished = set()
    deadline = time.monotonic() + timeout
    while True:
        try:
            tid, o = results.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            return finished
        if o is None:
            finished.add(tid)
        elif tid in running and running[tid][2].pop(o["run_dir"], None) is not None:
            on_outcome(o)  # the first word on a pair counts


def _ray_task(specs: list, study_dir: str, stop_after_episodes: int | None) -> list[dict]:
    _prepare_worker(None, study_dir)
    return execute_task(
        [RunSpec(**s) for s in specs], study_dir, stop_after_episodes=stop_after_episodes
    )


def run_ray(
    tasks: list[list[RunSpec]],
    study_dir: Path,
    address: str,
    workers: int | None,
    on_outcome: Callable[[dict], None],
    log: Callable[[str], None],
    stop_after_episodes: int | None = None,
) -> None:
    """Run the tasks as Ray tasks (one CPU each). address: 'local' starts a Ray instance for
    this call (workers CPUs) and stops it after; 'auto' or HOST:PORT or ray://... joins a
    running cluster. The study folder must be on a file system every node sees."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--ray needs Ray, an optional dependency: pip install 'xrlflight[ray]'"
        ) from None
    env_vars = {
        "XLA_FLAGS": SINGLE_THREAD_FLAGS,
        "OMP_NUM_THREADS": "1",
        "JAX_COMPILATION_CACHE_DIR": os.environ.get(
            "JAX_COMPILATION_CACHE_DIR", str(Path(study_dir) / CACHE_DIR)
        ),
    }
    if "JAX_PLATFORMS" in os.environ:
        env_vars["JAX_PLATFORMS"] = os.environ["JAX_PLATFORMS"]
    own = address == "local"
    if ray.is_initialized():
        own = False
    elif own:
        ray.init(
            num_cpus=workers or len(available_cpus()),
            include_dashboard=False,
            log_to_driver=False,
            runtime_env={"env_vars": env_vars},
        )
    else:
        ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": env_vars})
    try:
        n_cpus = int(ray.cluster_resources().get("CPU", 1))
        log(f"ray: {n_cpus} CPUs in the cluster ({'started here' if own else address})")
        remote = ray.remote(num_cpus=1, max_retries=2)(_ray_task)
        limit = workers if (workers and not own) else len(tasks)
        pending = deque(tasks)
        refs: dict = {}
        while pending or refs:
            while pending and len(refs) < max(1, limit):
                specs = pending.popleft()
                ref = remote.remote(
                    [dataclasses.asdict(s) for s in specs], str(study_dir), stop_after_episodes
                )
                refs[ref] = specs
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=1.0)
            for ref in ready:
                specs = refs.pop(ref)
                try:
                    for o in ray.get(ref):
                        on_outcome(o)
                except Exception as err:  # a crashed worker or node
                    for s in specs:
                        on_outcome(failure(s, f"ray task failed: {type(err).__name__}: {err}"))
    finally:
        if own:
            ray.shutdown()
