"""Training the study's agents: the compiled greedy evaluation, the learned Q-table, and every
run of one method with evaluations between chunks (sequential, or vmapped over the seeds).

The evaluation is one compiled, batched rollout (vmap over the evaluation episodes, scan over
the step limit), the same start cells every call.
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
    training_time_s: float  # inside the compiled training calls (compilation included)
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


@functools.lru_cache(maxsize=8)
def _trainer(method: str, chunk_episodes: int, num_seeds: int) -> trainer_mod.Trainer:
    """One compiled trainer per (method, chunk, seeds) and process, so that repeated studies
    (tests) compile once."""
    env = cw.make_cliffworld()
    return trainer_mod.make_trainer(
        env, preset(f"cliffworld-{method}").agent, chunk_episodes=chunk_episodes,
        num_seeds=num_seeds,
    )


def _train_seeds(method, seeds, cfg, evaluate, n_chunks, under_chunk) -> tuple[dict, float]:
    """Train `seeds` together (one trainer, K = len(seeds)), evaluating after every chunk."""
    k = len(seeds)
    tr = _trainer(method, cfg.eval_every, k)
    carry = tr.init(jax.random.PRNGKey(seeds[0]) if k == 1 else trainer_mod.seed_keys(seeds))
    per_seed = (lambda c: [c]) if k == 1 else (lambda c: trainer_mod.unstack(c, k))
    rets, losses, scores, q_under, t_train = [], [], [], None, 0.0
    for chunk in range(1, n_chunks + 1):
        t0 = time.perf_counter()
        carry, m = tr.train_chunk(carry)  # donates the old carry
        m = jax.device_get(m)
        t_train += time.perf_counter() - t0
        if k == 1:
            m = {name: np.asarray(v)[None] for name, v in m.items()}
        rets.append(np.asarray(m["return"]))
        losses.append(np.asarray(m["loss"]))
        seeds_now = per_seed(carry)
        scores.append([float(np.asarray(evaluate(c.params)[0]).sum(-1).mean()) for c in seeds_now])
        if chunk == under_chunk:
            q_under = [q_table(c.params) for c in seeds_now]
    seeds_now = per_seed(carry)
    res = {
        "ret": list(np.concatenate(rets, axis=1)),
        "loss": list(np.concatenate(losses, axis=1)),
        "steps": [int(c.global_step) for c in seeds_now],
        "score": [list(s) for s in np.asarray(scores).T],
        "q": [q_table(c.params) for c in seeds_now],
        "q_under": q_under,
    }
    return res, t_train
