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

from xrlflight.agents import drdqn, networks
from xrlflight.agents import trainer as trainer_mod
from xrlflight.cliffworld_study.protocol import ACTIONS, METHOD_LABELS, METHODS, TYPES, StudyConfig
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

    The n start states come from ``jax.random.PRNGKey(seed)`` (the same every call). The rollout
    is vmapped over the episodes and scanned over the time limit; a finished episode stays
    frozen. Also returns the start cells as an int array [n, 2] (row, col).
    """
    keys = jax.random.split(jax.random.PRNGKey(seed), n_episodes)

    def episode(params, key):
        k_reset, k_steps = jax.random.split(key)
        state, obs = env.reset(k_reset, env.params)

        def body(carry, k):
            state, obs, active, ret, length = carry
            action = drdqn.greedy_action(params, obs)
            new, obs2, reward, term, trunc = env.step(k, state, action, env.params)
            state = jax.tree_util.tree_map(lambda n, o: jnp.where(active, n, o), new, state)
            obs = jnp.where(active, obs2, obs)
            ret = ret + jnp.where(active, reward, 0.0)
            length = length + active.astype(jnp.int32)
            active = active & ~(term | trunc)
            return (state, obs, active, ret, length), None

        init = (state, obs, jnp.ones((), bool), jnp.zeros(env.num_rewards), jnp.int32(0))
        steps = jax.random.split(k_steps, env.max_steps)
        (_, _, _, ret, length), _ = jax.lax.scan(body, init, steps)
        return ret, length

    evaluate = jax.jit(lambda params: jax.vmap(episode, in_axes=(None, 0))(params, keys))
    starts = jax.vmap(lambda k: env.reset(jax.random.split(k)[0], env.params)[0])(keys)
    cells = np.stack([np.asarray(starts.row), np.asarray(starts.col)], axis=-1)
    return evaluate, cells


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
    trainer = _trainer(method, cfg.eval_every)
    n_chunks = cfg.episodes // cfg.eval_every
    under_chunk = cfg.undertrained_episode // cfg.eval_every
    train_time = 0.0
    if cfg.vectorise:
        out = _train_vectorised(trainer, cfg, evaluate, n_chunks, under_chunk, log)
    else:
        out = {k: [] for k in ("ret", "loss", "steps", "score", "q", "q_under")}
        for r, seed in enumerate(cfg.seeds):
            t_run = time.perf_counter()
            carry = trainer.init(jax.random.PRNGKey(seed))
            rets, losses, scores, q_under, t_train = [], [], [], None, 0.0
            for k in range(1, n_chunks + 1):
                t0 = time.perf_counter()
                carry, m = trainer.train_chunk(carry)  # donates the old carry
                m = jax.device_get(m)
                t_train += time.perf_counter() - t0
                rets.append(np.asarray(m["return"]))
                losses.append(np.asarray(m["loss"]))
                ret, _ = evaluate(carry.params)
                scores.append(float(np.asarray(ret).sum(-1).mean()))
                if k == under_chunk:
                    q_under = q_table(carry.params)
            out["ret"].append(np.concatenate(rets))
            out["loss"].append(np.concatenate(losses))
            out["steps"].append(int(carry.global_step))
            out["score"].append(scores)
            out["q"].append(q_table(carry.params))
            out["q_under"].append(q_under)
            train_time += t_train
            log(
                f"{METHOD_LABELS[method]} run {r + 1}/{cfg.runs} (seed {seed}): "
                f"{cfg.episodes} episodes, {int(carry.global_step):,} steps, "
                f"{time.perf_counter() - t_run:.1f} s; final evaluation score {scores[-1]:+.2f}"
            )
        out = {k: np.asarray(v) for k, v in out.items()}
    if cfg.vectorise:
        train_time = out.pop("train_time")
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
def _trainer(method: str, chunk_episodes: int) -> trainer_mod.Trainer:
    """One compiled trainer per (method, chunk) and process, so that repeated studies (tests)
    compile once."""
    env = cw.make_cliffworld()
    return trainer_mod.make_trainer(
        env, preset(f"cliffworld-{method}").agent, chunk_episodes=chunk_episodes
    )


def _train_vectorised(trainer, cfg, evaluate, n_chunks, under_chunk, log) -> dict:
    """All runs at once: jax.vmap over the seeds of init and train_chunk (same results)."""
    init = jax.jit(jax.vmap(trainer.init))
    chunk = jax.jit(jax.vmap(trainer.train_chunk), donate_argnums=0)
    evaluate_all = jax.jit(jax.vmap(evaluate))
    q_all = jax.jit(jax.vmap(_q_all))
    shape = (cfg.runs, cw.NUM_ROWS, cw.NUM_COLS, len(ACTIONS), len(TYPES))
    carry = init(jnp.stack([jax.random.PRNGKey(s) for s in cfg.seeds]))
    rets, losses, scores, q_under, t_train = [], [], [], None, 0.0
    for k in range(1, n_chunks + 1):
        t0 = time.perf_counter()
        carry, m = chunk(carry)
        m = jax.device_get(m)
        t_train += time.perf_counter() - t0
        rets.append(np.asarray(m["return"]))
        losses.append(np.asarray(m["loss"]))
        ret, _ = evaluate_all(carry.params)
        scores.append(np.asarray(ret).sum(-1).mean(-1))
        if k == under_chunk:
            q_under = np.asarray(q_all(carry.params), np.float64).reshape(shape)
    log(
        f"{METHOD_LABELS[trainer.cfg.method]}: {cfg.runs} runs vectorised, {cfg.episodes} "
        f"episodes, {t_train:.1f} s"
    )
    return {
        "ret": np.concatenate(rets, axis=1),
        "loss": np.concatenate(losses, axis=1),
        "steps": np.asarray(carry.global_step),
        "score": np.stack(scores, axis=1),
        "q": np.asarray(q_all(carry.params), np.float64).reshape(shape),
        "q_under": q_under,
        "train_time": t_train,
    }
