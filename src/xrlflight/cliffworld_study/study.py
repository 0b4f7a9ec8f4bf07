"""The CliffWorld study of thesis 3.2.3-3.2.4: drDQN and drDSARSA, 5 runs, explanations.

Protocol (thesis 3.2.2-3.2.3, SPEC section 6): for each method and each run r the preset
``cliffworld-<method>`` trains for 2000 episodes from seed ``seed + r`` (the same seeds for
both methods); after every 25 training episodes the greedy agent (epsilon = 0) plays 50
evaluation episodes whose start cells come from one fixed key (the same 50 starts for every
evaluation, run and method). The evaluation is one compiled, batched rollout (vmap over the 50
episodes, scan over the 50-step limit). The Q-networks of every run are also kept at an early
point (episode 250 by default: the "under-trained" agent of figures 3.29 and 3.30).

From this the study computes what figures 3.4-3.30 show (training score with its 150-episode
moving average, loss, evaluation score, the final policy, and the explanations at states (0,0),
(1,1), (1,2) and (0,2) for the trained and the under-trained drDQN) and checks the claims the
thesis makes of drDQN against the exact values of :mod:`xrlflight.envs.cliffworld_exact`.

Convergence episode: the training episode of the first evaluation such that it and every later
evaluation have a run-averaged score within ``convergence_tol`` (0.1) of the optimum (the mean
optimal return over the 50 evaluation starts); None if the last evaluation is outside. Per
run, the same with the run's own score equal to the optimum (to 1e-6); "every run optimal
from" is the largest of those.

:func:`run_study` runs the pieces in order: :mod:`.training` (the runs), :mod:`.analysis` (the
summary) and :mod:`.figures`, under the protocol of :mod:`.protocol`.
docs/cliffworld-study.md is the manual.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

from xrlflight.cliffworld_study.analysis import curves_csv, summarise
from xrlflight.cliffworld_study.figures import write_figures
from xrlflight.cliffworld_study.protocol import StudyConfig
from xrlflight.cliffworld_study.training import shared_evaluator, train_method
from xrlflight.common.files import folder_lock, write_text_atomic


def run_study(
    cfg: StudyConfig | None = None,
    out_dir: str | Path | None = None,
    *,
    figures: bool = True,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> dict:
    """Run the study, write summary.json (+ curves.csv and figures) to out_dir, return it.

    out_dir is held with the one folder lock (common.files.folder_lock) from the start: a
    second study writing the same folder is refused before it trains."""
    cfg = cfg or StudyConfig()
    if out_dir is None:
        return _run(cfg, None, figures, log)
    with folder_lock(out_dir):
        return _run(cfg, Path(out_dir), figures, log)


def _run(cfg: StudyConfig, out: Path | None, figures: bool, log) -> dict:
    t0, c0 = time.perf_counter(), time.process_time()
    evaluate, starts = shared_evaluator(cfg.eval_episodes, cfg.eval_seed)
    results = {m: train_method(m, cfg, evaluate, log) for m in cfg.methods}
    summary = summarise(cfg, results, starts)
    if out is not None:
        write_text_atomic(out / "curves.csv", curves_csv(results, cfg.moving_average))
        paths = [out / "curves.csv"]
        if figures:
            paths += write_figures(results, summary, out)
        summary["files"] = [p.name for p in paths] + ["summary.json"]
    summary["wall_time_s"] = round(time.perf_counter() - t0, 2)
    summary["cpu_time_s"] = round(time.process_time() - c0, 2)
    if out is not None:
        write_text_atomic(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    return summary
