"""A study's training times, read from its run folders, and the projection of the thesis's
study (every method, 25 seeds, 7000 episodes) onto 1..N machines like this one."""

from __future__ import annotations

import heapq
import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from xrlflight.runs.figures import read_metrics

THESIS_SEEDS = 25
THESIS_EPISODES = 7000
FULL_BASIS = "episodes with an update on every step"


def process_seconds_per_episode(run_dir: Path) -> tuple[float, str]:
    """Steady wall seconds per episode of the process that trained a run, from the wall time
    logged at each chunk end: over the chunks whose every episode updated on every step (the
    first chunk, which holds the compilation, never counts). Returns (seconds, basis)."""
    m = read_metrics(run_dir / "metrics.csv")
    wall, ep, upd, steps = m["wall_time_s"], m["episode"], m["updates"], m["env_steps"]
    ends = np.flatnonzero(np.diff(np.concatenate([wall, [np.inf]])) != 0)  # chunk ends
    per_ep_steps = np.diff(np.concatenate([[0.0], steps]))
    full_t = full_e = any_t = any_e = 0.0
    for a, b in itertools.pairwise(ends):
        dt, de = wall[b] - wall[a], ep[b] - ep[a]
        any_t, any_e = any_t + dt, any_e + de
        if np.all(upd[a + 1 : b + 1] >= per_ep_steps[a + 1 : b + 1]):
            full_t, full_e = full_t + dt, full_e + de
    if full_e > 0:
        return full_t / full_e, FULL_BASIS
    if any_e > 0:
        return any_t / any_e, "all chunks after the first (some episodes without updates)"
    return float(wall[-1]) / max(float(ep[-1]), 1.0), "whole run, compilation included"


def stats(x: Sequence[float]) -> dict:
    """n, mean, sample standard deviation, min and max of x (rounded), or n 0."""
    a = np.asarray(list(x), float)
    if a.size == 0:
        return {"n": 0}
    return {
        "n": int(a.size),
        "mean": round(float(a.mean()), 4),
        "std": round(float(a.std(ddof=1)) if a.size > 1 else 0.0, 4),
        "min": round(float(a.min()), 4),
        "max": round(float(a.max()), 4),
    }


def group_timing(run_dirs: Sequence[Path]) -> dict:
    times, costs, spe, overhead, bases, sizes = [], [], [], [], set(), []
    for d in run_dirs:
        info = json.loads((d / "run.json").read_text())
        k = int(info.get("group_size", 1))
        t = float(info["training_time_s"])
        s, basis = process_seconds_per_episode(d)
        times.append(t)
        costs.append(t / k)
        spe.append(s)
        overhead.append(max(0.0, t - s * float(info["episodes"])))
        bases.add(basis)
        sizes.append(k)
    return {
        "training_time_s": stats(times),
        "cost_per_run_s": stats(costs),
        "process_s_per_episode": stats(spe),
        "overhead_s": stats(overhead),
        "seeds_per_process": max(sizes) if sizes else 1,
        "basis": sorted(bases),
    }


def lpt_makespan(jobs: Sequence[float], slots: int) -> float:
    """Wall time of independent jobs on `slots` equal workers, longest job first to the least
    loaded worker (within 4/3 of the best schedule)."""
    loads = [0.0] * max(1, slots)
    heapq.heapify(loads)
    for j in sorted(jobs, reverse=True):
        heapq.heappush(loads, heapq.heappop(loads) + j)
    return max(loads)


def projection(
    per_method: dict[str, dict],
    *,
    slots_per_machine: int,
    machines: Sequence[int] = (1, 2, 5, 10, 25),
    seeds: int = THESIS_SEEDS,
    episodes: int = THESIS_EPISODES,
) -> dict:
    """Projected wall time of the thesis's study (every method, `seeds` seeds, `episodes`
    episodes) on 1..N machines like this one, each with `slots_per_machine` worker slots.

    per_method[m]: process_s_per_episode (steady), seeds_per_process (K of --vectorize) and
    overhead_s (start-up and compilation per process)."""
    jobs, methods = [], {}
    for m, t in per_method.items():
        k = max(1, int(t.get("seeds_per_process", 1)))
        run_s = float(t.get("overhead_s", 0.0)) + episodes * float(t["process_s_per_episode"])
        n_jobs = math.ceil(seeds / k)
        jobs += [run_s] * n_jobs
        methods[m] = {
            "process_s_per_episode": round(float(t["process_s_per_episode"]), 5),
            "seeds_per_process": k,
            "process_hours": round(run_s / 3600, 3),
            "processes": n_jobs,
        }
    rows = []
    for n in machines:
        wall = lpt_makespan(jobs, n * slots_per_machine)
        rows.append(
            {
                "machines": int(n),
                "worker_slots": int(n * slots_per_machine),
                "wall_hours": round(wall / 3600, 3),
            }
        )
    return {
        "study": f"{len(per_method)} method(s) x {seeds} seeds x {episodes} episodes",
        "seeds": seeds,
        "episodes": episodes,
        "slots_per_machine": slots_per_machine,
        "per_method": methods,
        "core_hours": round(sum(jobs) / 3600, 2),
        "wall_time": rows,
        "assumptions": (
            "per-episode times as measured here (with this study's workers side by side), "
            "steady after learning starts; machines like this one; a process per worker slot; "
            "longest-first scheduling"
        ),
    }
