"""Training the study's agents: the compiled greedy evaluation, the learned Q-table, and every
run of one method with evaluations between chunks (one seed at a time, or all seeds in one
program with `vectorise`).

The runs go through the project's one host driver (`xrlflight.runs.training.train_group`, run
folders kept in memory) with the preset `cliffworld-<method>`; the evaluation after every chunk
is one compiled, batched rollout (`xrlflight.agents.rollout`) from the same start cells.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import networks, rollout
from xrlflight.agents import trainer as trainer_mod
from xrlflight.cliffworld_study.protocol import METHOD_LABELS, METHODS, StudyConfig
from xrlflight.envs import cliffworld as cw
from xrlflight.runs.config import preset
from xrlflight.runs.run_folder import RunFolder, q_names
from xrlflight.runs.training import train_group


@dataclass
class MethodResult:
    """Everything one method's runs produced (arrays stacked over runs first)."""

    method: str
    seeds: list[int]
    train_return: np.ndarray  # [R, E, C] per-episode return vector
    loss: np.ndarray  # [R, E, C] per-episode mean loss of each network
    env_steps: np.ndarray  # [R]
    eval_episode: np.ndarray  # [K] training episodes completed at each evaluation
    eval_score: np.ndarray  # [R, K] mean total return over the evaluation episodes
    q_final: np.ndarray  # [R, 4, 5, 4, 6]
    q_under: np.ndarray  # [R, 4, 5, 4, 6] at StudyConfig.undertrained_episode
    training_time_s: float  # in the training driver (compilation included, evaluations not)
    wall_time_s: float  # the whole method: training, evaluations, host work
    cpu_time_s: float  # process CPU time of the whole method (robust to a shared core)


# ---- compiled pieces ---------------------------------------------------------------------


def make_evaluator(env, n_episodes: int, seed: int):
    """A compiled greedy evaluation: ``evaluate(params) -> (returns [n, C], lengths [n])``.

    The n start states come from ``jax.random.PRNGKey(seed)`` (the same every call); the
    episodes fly together through the one batched rollout (`xrlflight.agents.rollout`), a
    finished episode frozen. Also returns the start cells as an int array [n, 2] (row, col).
    """
    keys = jax.random.split(jax.random.PRNGKey(seed), n_episodes)
    starts, obs = jax.vmap(lambda k: env.reset(jax.random.split(k)[0], env.params))(keys)

    def evaluate_one(params):
        traj = rollout.rollout(env, params, starts, obs, env.max_steps)
        return traj.reward.sum(axis=1), traj.alive.sum(axis=1).astype(jnp.int32)

    cells = np.stack([np.asarray(starts.row), np.asarray(starts.col)], axis=-1)
    return jax.jit(evaluate_one), cells


@functools.lru_cache(maxsize=4)
def shared_evaluator(n_episodes: int, seed: int):
    """make_evaluator on CliffWorld, compiled once per (n_episodes, seed) and process."""
    return make_evaluator(cw.make_cliffworld(), n_episodes, seed)


_OBS_ALL = jnp.eye(cw.NUM_CELLS, dtype=jnp.float32)


@jax.jit
def _q_all(params):
    return networks.q_values(params, _OBS_ALL)


def q_table(params) -> np.ndarray:
    """Learned Q_c(s, a) on every cell: float64 [4, 5, 4 actions, 6 types] (host copy)."""
    q = np.asarray(_q_all(params), dtype=np.float64)
    return q.reshape(cw.NUM_ROWS, cw.NUM_COLS, *q.shape[1:])


# ---- training ----------------------------------------------------------------------------


def train_method(
    method: str,
    cfg: StudyConfig,
    evaluate,
    log: Callable[[str], None] = lambda s: None,
) -> MethodResult:
    """Train every run of one method with evaluations between chunks (see module docstring)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    t_method, c_method = time.perf_counter(), time.process_time()
    n_chunks = cfg.episodes // cfg.eval_every
    under_chunk = cfg.undertrained_episode // cfg.eval_every
    seed_groups = [cfg.seeds] if cfg.vectorise else [[s] for s in cfg.seeds]
    out = {k: [] for k in ("ret", "loss", "steps", "score", "q", "q_under")}
    train_time = 0.0
    for seeds in seed_groups:
        t_run = time.perf_counter()
        res, t_train = _train_seeds(method, seeds, cfg, evaluate, n_chunks, under_chunk)
        for k, v in res.items():
            out[k].extend(v)
        train_time += t_train
        label = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}"
        log(
            f"{METHOD_LABELS[method]} {label}: {cfg.episodes} episodes, "
            f"{sum(res['steps']):,} steps, {time.perf_counter() - t_run:.1f} s; final "
            f"evaluation score {np.mean([s[-1] for s in res['score']]):+.2f}"
        )
    out = {k: np.asarray(v) for k, v in out.items()}
    return MethodResult(
        method=method,
        seeds=cfg.seeds,
        train_return=out["ret"],
        loss=out["loss"],
        env_steps=out["steps"],
        eval_episode=cfg.eval_every * np.arange(1, n_chunks + 1),
        eval_score=out["score"],
        q_final=out["q"],
        q_under=out["q_under"],
        training_time_s=train_time,
        wall_time_s=time.perf_counter() - t_method,
        cpu_time_s=time.process_time() - c_method,
    )


def _train_seeds(method, seeds, cfg, evaluate, n_chunks, under_chunk) -> tuple[dict, float]:
    """Train `seeds` together through the one host driver (in-memory run folders), evaluating
    after every chunk."""
    base = preset(f"cliffworld-{method}").replace(
        episodes=cfg.episodes,
        chunk_episodes=cfg.eval_every,
        checkpoint_every_episodes=cfg.eval_every,
        moving_average_episodes=cfg.moving_average,
    )
    folders = [RunFolder(None, base.replace(seed=s)) for s in seeds]
    for f in folders:
        f.start_new()
    k = len(seeds)
    per_seed = (lambda c: [c]) if k == 1 else (lambda c: trainer_mod.unstack(c, k))
    scores, q_under, final, t_host = [], None, {}, [0.0]

    def on_chunk(carry, done: int) -> None:
        nonlocal q_under
        t_start = time.perf_counter()
        now = per_seed(carry)
        scores.append([float(np.asarray(evaluate(c.params)[0]).sum(-1).mean()) for c in now])
        if done == under_chunk * cfg.eval_every:
            q_under = [q_table(c.params) for c in now]
        if done == n_chunks * cfg.eval_every:
            final["q"] = [q_table(c.params) for c in now]
            final["steps"] = [int(c.global_step) for c in now]
        t_host[0] += time.perf_counter() - t_start

    t0 = time.perf_counter()
    train_group(folders, on_chunk=on_chunk)
    t_train = time.perf_counter() - t0 - t_host[0]  # the evaluations are not training
    n_types, n_nets = base.spec.num_rewards, len(q_names(base))
    rows = [np.asarray(f.rows, float) for f in folders]
    res = {
        "ret": [r[:, 2 : 2 + n_types] for r in rows],
        "loss": [r[:, 4 + n_types : 4 + n_types + n_nets] for r in rows],
        "steps": final["steps"],
        "score": [list(s) for s in np.asarray(scores).T],
        "q": final["q"],
        "q_under": q_under,
    }
    return res, t_train
