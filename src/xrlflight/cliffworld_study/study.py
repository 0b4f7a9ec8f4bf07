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
from" is the largest of those. docs/cliffworld-study.md is the manual.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import drdqn, networks
from xrlflight.agents import trainer as trainer_mod
from xrlflight.common.files import write_text_atomic
from xrlflight.common.plotting import pyplot
from xrlflight.envs import cliffworld as cw
from xrlflight.envs.cliffworld_exact import exact_policy, exact_q
from xrlflight.explain import comparison_sentence, explain_comparison
from xrlflight.runs.config import preset

SCHEMA = "xrlflight-cliffworld-study/1"
METHODS = ("drdqn", "drdsarsa")
METHOD_LABELS = {"drdqn": "drDQN", "drdsarsa": "drDSARSA"}
METHOD_COLOURS = {"drdqn": "#000000", "drdsarsa": "#882255"}
UP, DOWN, LEFT, RIGHT = range(4)
ACTIONS = cw.ACTION_NAMES
TYPES = cw.REWARD_NAMES
STATES: tuple[tuple[int, int], ...] = ((0, 0), (1, 1), (1, 2), (0, 2))

# Figure 3.9: the final policy of both methods in the thesis (grey cells: None).
FIGURE_3_9: tuple[tuple[str | None, ...], ...] = (
    ("Down", "Right", "Right", "Right", None),
    ("Down", "Left", "Down", "Up", None),
    ("Down", None, None, None, None),
    ("Right", "Right", "Right", "Right", "Up"),
)
# In (1,2) Up, Down and Right are all worth 0 undiscounted; any of them is accepted.
FIGURE_3_9_ALTERNATIVES = {(1, 2): ("Up", "Down", "Right")}

# The comparisons (a1 over a2) of the thesis's figures at each state.
COMPARISONS: dict[tuple[int, int], tuple[tuple[int, int], ...]] = {
    (0, 0): ((DOWN, RIGHT),),  # figures 3.19, 3.20
    (1, 1): ((LEFT, RIGHT),),  # figures 3.22, 3.23
    (1, 2): ((DOWN, LEFT), (DOWN, RIGHT), (DOWN, UP)),  # 3.25-3.28; 3.13, 3.14
    (0, 2): ((RIGHT, DOWN),),  # figures 3.15-3.17
}
# The under-trained agent's extra comparison (figure 3.30: Right vs Up in (0,0)).
UNDERTRAINED_EXTRA: dict[tuple[int, int], tuple[tuple[int, int], ...]] = {
    (0, 0): ((RIGHT, UP),),
}

GREY_LABELS = {
    (0, 4): "coin\n+4",
    (1, 4): "monster\n-20",
    (2, 1): "cliff\n-10",
    (2, 2): "cliff -10\ngold +10",
    (2, 3): "cliff\n-10",
    (2, 4): "treasure\n+15",
}


@dataclass(frozen=True)
class StudyConfig:
    """The study protocol (defaults: the thesis's)."""

    runs: int = 5
    episodes: int = 2000
    seed: int = 0  # run r trains from seed + r, for every method
    eval_every: int = 25  # also the episodes per compiled training call
    eval_episodes: int = 50
    eval_seed: int = 2024  # the fixed key of the evaluation start cells
    undertrained_episode: int = 250
    moving_average: int = 150
    convergence_tol: float = 0.1
    q_tol: float = 0.5  # the claim: learned Q_c at the four states within this of exact
    methods: tuple[str, ...] = METHODS
    vectorise: bool = False  # jax.vmap the runs (measured slower on CPU; see the docs)

    def __post_init__(self):
        if self.runs < 1:
            raise ValueError(f"runs must be at least 1, got {self.runs}")
        if self.eval_every < 1 or self.eval_episodes < 1 or self.moving_average < 1:
            raise ValueError("eval_every, eval_episodes and moving_average must be >= 1")
        if self.episodes < self.eval_every or self.episodes % self.eval_every:
            raise ValueError(
                f"episodes ({self.episodes}) must be a positive multiple of eval_every "
                f"({self.eval_every})"
            )
        u = self.undertrained_episode
        if not (0 < u <= self.episodes) or u % self.eval_every:
            raise ValueError(
                f"undertrained_episode ({u}) must be a multiple of eval_every "
                f"({self.eval_every}) in (0, episodes]"
            )
        if not self.methods or any(m not in METHODS for m in self.methods):
            raise ValueError(f"methods must be among {', '.join(METHODS)}, got {self.methods}")
        if self.convergence_tol < 0 or self.q_tol < 0:
            raise ValueError("convergence_tol and q_tol must be >= 0")

    @property
    def seeds(self) -> list[int]:
        return [self.seed + r for r in range(self.runs)]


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
def _evaluator(n_episodes: int, seed: int):
    return make_evaluator(cw.make_cliffworld(), n_episodes, seed)


_TERMINAL = cw.layout_arrays()[1]  # [4, 5] bool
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


# ---- analysis ----------------------------------------------------------------------------


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """argmax_a sum_c Q_c per cell: int [4, 5], -1 on grey cells. q: [4, 5, 4, 6]."""
    return np.where(_TERMINAL, -1, np.argmax(np.asarray(q).sum(-1), axis=-1))


def policy_names(policy: np.ndarray) -> list[list[str | None]]:
    return [[ACTIONS[a] if a >= 0 else None for a in row] for row in np.asarray(policy)]


def matches_figure_3_9(policy: np.ndarray) -> bool:
    """True if the greedy policy is Figure 3.9 (in (1,2) any of Up, Down, Right)."""
    names = policy_names(policy)
    for r, row in enumerate(FIGURE_3_9):
        for c, want in enumerate(row):
            allowed = FIGURE_3_9_ALTERNATIVES.get((r, c), (want,))
            if names[r][c] not in allowed:
                return False
    return True


def policy_differences(policy: np.ndarray) -> list[dict]:
    """The cells where the policy differs from Figure 3.9 (beyond the (1,2) tie)."""
    names = policy_names(policy)
    out = []
    for r, row in enumerate(FIGURE_3_9):
        for c, want in enumerate(row):
            if names[r][c] not in FIGURE_3_9_ALTERNATIVES.get((r, c), (want,)):
                out.append({"cell": [r, c], "learned": names[r][c], "figure_3_9": want})
    return out


def q_error_greedy(q: np.ndarray, exact: np.ndarray) -> float:
    """max over white cells s and types c of |Q_c(s, g(s)) - exact_c(s, g(s))|, g greedy."""
    g = greedy_policy(q)
    white = g >= 0
    idx = np.where(white, g, 0)[..., None, None]
    learned = np.take_along_axis(q, idx, axis=2)[..., 0, :]
    ref = np.take_along_axis(np.nan_to_num(exact), idx, axis=2)[..., 0, :]
    return float(np.abs(learned - ref)[white].max())


def q_error_states(q: np.ndarray, exact: np.ndarray, states=STATES) -> float:
    """max |Q_c(s, a) - exact_c(s, a)| over the given states, every action and type."""
    return float(max(np.abs(q[s] - exact[s]).max() for s in states))


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last `window` values (fewer at the start), along the last axis."""
    x = np.asarray(x, np.float64)
    c = np.cumsum(x, axis=-1)
    out = np.empty_like(c)
    n = x.shape[-1]
    for i in range(n):
        lo = i - window
        out[..., i] = (c[..., i] - (c[..., lo] if lo >= 0 else 0.0)) / (i - max(lo, -1))
    return out


def convergence_episode(episodes, scores, optimum: float, tol: float) -> int | None:
    """First evaluation episode from which every later score is within tol of the optimum."""
    ok = np.abs(np.asarray(scores, np.float64) - optimum) <= tol
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return int(episodes[0])
    if bad[-1] == len(ok) - 1:
        return None
    return int(episodes[bad[-1] + 1])


def evaluation_optimum(start_cells: np.ndarray) -> float:
    """Mean undiscounted optimal return over the evaluation start cells (the score's ceiling)."""
    q = exact_q(1.0).sum(-1)  # [4, 5, 4], NaN on grey cells
    v = np.where(np.isnan(q), -np.inf, q).max(axis=-1)
    return float(np.mean([v[r, c] for r, c in start_cells]))


def explain_state(q_state: np.ndarray, pairs) -> list[dict]:
    """The comparisons at one state: RDX, alarm, MSX with and without the boundary rule."""
    out = []
    for a1, a2 in pairs:
        on = explain_comparison(q_state, a1, a2)
        off = explain_comparison(q_state, a1, a2, boundary_rule=False)
        out.append(
            {
                "a1": ACTIONS[a1],
                "a2": ACTIONS[a2],
                "rdx": _round(on.delta),
                "totals": _round(on.totals),
                "alarm": on.alarm,
                "scale": _round(on.scale),
                "msx_plus": [TYPES[i] for i in off.plus],
                "msx_minus": [TYPES[i] for i in off.minus],
                "msx_plus_boundary_rule": [TYPES[i] for i in on.plus],
                "boundary_added": None if on.boundary_added is None else TYPES[on.boundary_added],
                "disadvantage": _round(on.disadvantage),
                "just_insufficient": _round(on.just_insufficient),
                "sentence": comparison_sentence(on, None, ACTIONS, TYPES, agent="the agent"),
            }
        )
    return out


def explanations(q: np.ndarray, undertrained: bool = False) -> dict:
    """Q-value bars and the thesis's comparisons at the four states of one agent."""
    out = {}
    for s in STATES:
        pairs = COMPARISONS[s] + (UNDERTRAINED_EXTRA.get(s, ()) if undertrained else ())
        out[_state_key(s)] = {
            "q": _round(q[s]),
            "totals": _round(q[s].sum(-1)),
            "greedy": ACTIONS[int(np.argmax(q[s].sum(-1)))],
            "comparisons": explain_state(q[s], pairs),
        }
    return out


def claim_checks(q: np.ndarray, exact: np.ndarray, q_tol: float) -> dict:
    """The issue's must-hold properties of one trained agent q [4, 5, 4, 6]."""
    policy = greedy_policy(q)
    alarm = explain_comparison(q[1, 2], DOWN, RIGHT)
    alarm_up = explain_comparison(q[1, 2], DOWN, UP)
    on = explain_comparison(q[0, 2], RIGHT, DOWN)
    off = explain_comparison(q[0, 2], RIGHT, DOWN, boundary_rule=False)
    cliff, coin = TYPES.index("cliff"), TYPES.index("coin")
    return {
        "policy_figure_3_9": matches_figure_3_9(policy),
        "q_four_states_within_tol": q_error_states(q, exact) <= q_tol,
        "alarm_1_2_down_vs_right": bool(alarm.alarm),
        "alarm_1_2_down_vs_up": bool(alarm_up.alarm),  # figure 3.14; not among the claims
        "msx_plus_0_2_paper": [TYPES[i] for i in off.plus],
        "msx_plus_0_2_boundary_rule": [TYPES[i] for i in on.plus],
        "boundary_rule_cliff_to_cliff_coin": off.plus == (cliff,) and on.plus == (cliff, coin),
        "msx_plus_0_2_with_rule_cliff_coin": on.plus == (cliff, coin),
    }


# ---- the study ---------------------------------------------------------------------------


def run_study(
    cfg: StudyConfig | None = None,
    out_dir: str | Path | None = None,
    *,
    figures: bool = True,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> dict:
    """Run the study, write summary.json (+ curves.csv and figures) to out_dir, return it."""
    cfg = cfg or StudyConfig()
    t0, c0 = time.perf_counter(), time.process_time()
    evaluate, starts = _evaluator(cfg.eval_episodes, cfg.eval_seed)
    results = {m: train_method(m, cfg, evaluate, log) for m in cfg.methods}
    summary = summarise(cfg, results, starts)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "curves.csv", curves_csv(results, cfg.moving_average))
        paths = [out / "curves.csv"]
        if figures:
            paths += write_figures(results, summary, out)
        summary["files"] = [p.name for p in paths] + ["summary.json"]
    summary["wall_time_s"] = round(time.perf_counter() - t0, 2)
    summary["cpu_time_s"] = round(time.process_time() - c0, 2)
    if out_dir is not None:
        write_text_atomic(Path(out_dir) / "summary.json", json.dumps(summary, indent=1) + "\n")
    return summary


def summarise(cfg: StudyConfig, results: dict[str, MethodResult], starts: np.ndarray) -> dict:
    gamma = preset("cliffworld-drdqn").agent.gamma
    exact = exact_q(gamma)
    optimum = evaluation_optimum(starts)
    methods = {}
    for m, res in results.items():
        mean_score = res.eval_score.mean(axis=0)
        per_run_conv = [
            convergence_episode(res.eval_episode, s, optimum, 1e-6) for s in res.eval_score
        ]
        policies = [greedy_policy(q) for q in res.q_final]
        totals = res.train_return.sum(-1)  # [R, E]
        agent = dataclasses.asdict(preset(f"cliffworld-{m}").agent)
        agent["hidden"] = list(agent["hidden"])
        methods[m] = {
            "label": METHOD_LABELS[m],
            "agent": agent,
            "seeds": res.seeds,
            "wall_time_s": round(res.wall_time_s, 2),
            "training_time_s": round(res.training_time_s, 2),
            "cpu_time_s": round(res.cpu_time_s, 2),
            "env_steps": [int(x) for x in res.env_steps],
            "policy": {
                "consensus": policy_names(_consensus(policies)),
                "runs": [policy_names(p) for p in policies],
                "matches_figure_3_9": [matches_figure_3_9(p) for p in policies],
                "differences_from_figure_3_9": [policy_differences(p) for p in policies],
            },
            "q_four_states": {
                _state_key(s): {
                    "mean": _round(res.q_final[:, s[0], s[1]].mean(0)),
                    "runs": [_round(q[s]) for q in res.q_final],
                }
                for s in STATES
            },
            "q_error_greedy": {
                "runs": [_round(q_error_greedy(q, exact)) for q in res.q_final],
                "max": _round(max(q_error_greedy(q, exact) for q in res.q_final)),
            },
            "q_error_four_states": {
                "runs": [_round(q_error_states(q, exact)) for q in res.q_final],
                "max": _round(max(q_error_states(q, exact) for q in res.q_final)),
            },
            "evaluation": {
                "episodes": [int(e) for e in res.eval_episode],
                "mean_score": _round(mean_score),
                "scores": [_round(s) for s in res.eval_score],
            },
            "convergence_episode": convergence_episode(
                res.eval_episode, mean_score, optimum, cfg.convergence_tol
            ),
            "convergence_episode_runs": per_run_conv,
            "every_run_optimal_from": (
                None if any(c is None for c in per_run_conv) else max(per_run_conv)
            ),
            "final_evaluation_gap": _round(optimum - mean_score[-1]),
            "final_moving_average": _round(moving_average(totals.mean(0), cfg.moving_average)[-1]),
            "final_loss": _round(res.loss[:, -cfg.moving_average :].sum(-1).mean()),
            "checks": [claim_checks(q, exact, cfg.q_tol) for q in res.q_final],
            "explanations": {
                "run": 0,
                "seed": res.seeds[0],
                "trained": explanations(res.q_final[0]),
                "undertrained": {
                    "episode": cfg.undertrained_episode,
                    "policy": policy_names(greedy_policy(res.q_under[0])),
                    "q_error_four_states": _round(q_error_states(res.q_under[0], exact)),
                    "states": explanations(res.q_under[0], undertrained=True),
                },
            },
        }
    claims = {}
    if "drdqn" in methods:
        checks = methods["drdqn"]["checks"]
        claims = {
            "drdqn_policy_figure_3_9_every_run": all(c["policy_figure_3_9"] for c in checks),
            "drdqn_q_four_states_within_tol_every_run": all(
                c["q_four_states_within_tol"] for c in checks
            ),
            "drdqn_alarm_1_2_down_vs_right_every_run": all(
                c["alarm_1_2_down_vs_right"] for c in checks
            ),
            "drdqn_msx_plus_0_2_with_rule_cliff_coin_every_run": all(
                c["msx_plus_0_2_with_rule_cliff_coin"] for c in checks
            ),
            "drdqn_boundary_rule_cliff_to_cliff_coin_runs": sum(
                c["boundary_rule_cliff_to_cliff_coin"] for c in checks
            ),
            "drdqn_alarm_1_2_down_vs_up_runs": sum(c["alarm_1_2_down_vs_up"] for c in checks),
            "runs": cfg.runs,
        }
    protocol = dataclasses.asdict(cfg)
    protocol["methods"] = list(cfg.methods)
    return {
        "schema": SCHEMA,
        "protocol": protocol,
        "exact": {
            "gamma": gamma,
            "policy": policy_names(exact_policy(gamma)),
            "q_four_states": {_state_key(s): _round(exact[s]) for s in STATES},
        },
        "evaluation": {
            "start_cells": starts.tolist(),
            "optimum": _round(optimum),
            "convergence_definition": (
                "the training episode of the first evaluation such that it and every later "
                "evaluation have a run-averaged score within "
                f"{cfg.convergence_tol:g} of the optimum; per run: with the run's own score "
                "equal to the optimum (to 1e-6)"
            ),
        },
        "methods": methods,
        "claims": claims,
        "training_time_s": round(sum(r.training_time_s for r in results.values()), 2),
    }


def curves_csv(results: dict[str, MethodResult], window: int) -> str:
    """Per-episode run-averaged curves: total return, its moving average, summed loss."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    header = ["episode"]
    cols = []
    for m, res in results.items():
        total = res.train_return.sum(-1).mean(0)
        header += [f"{m}_return_mean", f"{m}_return_ma{window}", f"{m}_loss_mean"]
        cols += [total, moving_average(total, window), res.loss.sum(-1).mean(0)]
    w.writerow(header)
    n = len(cols[0]) if cols else 0
    for i in range(n):
        w.writerow([i + 1, *(f"{c[i]:.6g}" for c in cols)])
    return buf.getvalue()


def json_report(summary: dict) -> dict:
    """What `xrlflight cliffworld --json` prints: per method the greedy policy per cell, the
    learned Q_c at the four states, the largest Q errors, convergence and the wall time."""
    keys = (
        "label",
        "seeds",
        "policy",
        "q_four_states",
        "q_error_greedy",
        "q_error_four_states",
        "convergence_episode",
        "convergence_episode_runs",
        "every_run_optimal_from",
        "final_evaluation_gap",
        "wall_time_s",
        "training_time_s",
        "cpu_time_s",
    )
    return {
        "schema": summary["schema"],
        "protocol": summary["protocol"],
        "evaluation_optimum": summary["evaluation"]["optimum"],
        "convergence_definition": summary["evaluation"]["convergence_definition"],
        "exact_q_four_states": summary["exact"]["q_four_states"],
        "methods": {m: {k: v[k] for k in keys if k in v} for m, v in summary["methods"].items()},
        "claims": summary["claims"],
        "training_time_s": summary["training_time_s"],
        "wall_time_s": summary.get("wall_time_s"),
        "cpu_time_s": summary.get("cpu_time_s"),
    }


def format_summary(summary: dict) -> str:
    """The study's headline numbers as text."""
    lines = []
    opt = summary["evaluation"]["optimum"]
    for m in summary["methods"].values():
        lines.append(f"{m['label']} ({len(m['seeds'])} runs, seeds {m['seeds']}):")
        lines.append("  final policy (majority over runs):")
        for r, row in enumerate(m["policy"]["consensus"]):
            lines.append(f"    row {r}: " + " ".join(f"{(n or '#'):<5}" for n in row).rstrip())
        match = m["policy"]["matches_figure_3_9"]
        lines.append(f"  Figure 3.9 in {sum(match)}/{len(match)} runs")
        for i, diff in enumerate(m["policy"]["differences_from_figure_3_9"]):
            if diff:
                cells = ", ".join(f"({d['cell'][0]},{d['cell'][1]}) {d['learned']}" for d in diff)
                lines.append(f"    run {i}: differs at {cells}")
        lines.append(
            f"  largest |learned - exact| Q_c: {m['q_error_greedy']['max']:.4f} over greedy "
            f"actions, {m['q_error_four_states']['max']:.4f} at the four states (all actions)"
        )
        conv = m["convergence_episode"]
        lines.append(
            f"  convergence episode: {conv if conv is not None else 'not reached'} "
            f"(every run optimal from {m['every_run_optimal_from']}; per run "
            f"{m['convergence_episode_runs']}); final evaluation score "
            f"{m['evaluation']['mean_score'][-1]:+.3f} (optimum {opt:+.3f})"
        )
        lines.append(
            f"  wall time {m['wall_time_s']:.1f} s (inside the training calls "
            f"{m['training_time_s']:.1f} s; CPU time {m['cpu_time_s']:.1f} s)"
        )
    c = summary.get("claims") or {}
    if c:
        n = c["runs"]
        lines.append("drDQN claims:")
        lines.append(
            f"  policy = Figure 3.9 in every run: {c['drdqn_policy_figure_3_9_every_run']}"
        )
        lines.append(
            "  Q_c at the four states within "
            f"{summary['protocol']['q_tol']:g} of exact in every run: "
            f"{c['drdqn_q_four_states_within_tol_every_run']}"
        )
        lines.append(
            "  alarm at (1,2) Down vs Right in every run: "
            f"{c['drdqn_alarm_1_2_down_vs_right_every_run']}"
        )
        lines.append(
            "  MSX+ at (0,2) Right vs Down with the boundary rule = {cliff, coin} in every run: "
            f"{c['drdqn_msx_plus_0_2_with_rule_cliff_coin_every_run']}; the rule turned "
            f"{{cliff}} into {{cliff, coin}} in {c['drdqn_boundary_rule_cliff_to_cliff_coin_runs']}"
            f"/{n} runs (in the others the paper's MSX+ is already {{cliff, coin}})"
        )
        lines.append(
            "  (not claimed) alarm at (1,2) Down vs Up (figure 3.14) in "
            f"{c['drdqn_alarm_1_2_down_vs_up_runs']}/{n} runs"
        )
    lines.append(
        f"training {summary['training_time_s']:.1f} s; whole study "
        f"{summary.get('wall_time_s', float('nan')):.1f} s wall, "
        f"{summary.get('cpu_time_s', float('nan')):.1f} s CPU"
    )
    return "\n".join(lines)


# ---- figures -----------------------------------------------------------------------------


ALARM_COLOUR = "#D55E00"
LOSS_SMOOTHING = 25  # episodes averaged in the per-network loss curves


def write_figures(results: dict[str, MethodResult], summary: dict, out: Path) -> list[Path]:
    """Our versions of figures 3.4-3.30 into out (docs/cliffworld-study.md maps them)."""
    out = Path(out)
    paths = []
    window = summary["protocol"]["moving_average"]
    numbers = {"drdqn": ("3_4", "3_6"), "drdsarsa": ("3_5", "3_7")}
    for m, res in results.items():
        score_no, loss_no = numbers[m]
        paths.append(
            plot_training_score(res, window, out / f"fig{score_no}_{m}_training_score.png")
        )
        paths.append(plot_loss(res, out / f"fig{loss_no}_{m}_loss.png"))
    paths.append(plot_evaluation(results, summary, out / "fig3_8_evaluation_score.png"))
    for m, res in results.items():
        policy = _consensus([greedy_policy(q) for q in res.q_final])
        agree = np.mean([greedy_policy(q) == policy for q in res.q_final], axis=0)
        title = f"{METHOD_LABELS[m]}: greedy policy after {res.eval_episode[-1]} episodes"
        paths.append(plot_policy(policy, out / f"fig3_9_policy_{m}.png", title, agree))
    m = "drdqn" if "drdqn" in results else next(iter(results))
    expl = summary["methods"][m]["explanations"]
    label = METHOD_LABELS[m]
    for s in STATES:
        key = _state_key(s)
        paths.append(
            plot_state(
                expl["trained"][key],
                s,
                out / f"explain_{m}_{_slug(s)}.png",
                f"{label} after {results[m].eval_episode[-1]} episodes (run 0, seed "
                f"{expl['seed']})",
            )
        )
        under = expl["undertrained"]
        paths.append(
            plot_state(
                under["states"][key],
                s,
                out / f"explain_{m}_undertrained_{_slug(s)}.png",
                f"under-trained {label}: episode {under['episode']} (run 0, seed {expl['seed']})",
            )
        )
    return paths



def plot_training_score(res: MethodResult, window: int, path: Path) -> Path:
    """Figures 3.4 / 3.5: run-averaged total reward per episode and its moving average."""
    from xrlflight.common.plotting import TOTAL_COLOUR, save_figure

    plt = pyplot()
    totals = res.train_return.sum(-1)  # [R, E]
    ep = np.arange(1, totals.shape[1] + 1)
    ma_runs = moving_average(totals, window)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(
        ep,
        totals.mean(0),
        color="#56B4E9",
        lw=0.5,
        alpha=0.8,
        label=f"training score (mean of {len(totals)} runs)",
    )
    ax.fill_between(
        ep,
        ma_runs.min(0),
        ma_runs.max(0),
        color="#999999",
        alpha=0.3,
        lw=0,
        label="moving average, range over runs",
    )
    ax.plot(
        ep,
        ma_runs.mean(0),
        color=TOTAL_COLOUR,
        lw=1.6,
        label=f"moving average over {window} episodes",
    )
    ax.set_xlabel("training episode")
    ax.set_ylabel("total reward per episode [-]")
    ax.set_title(f"{METHOD_LABELS[res.method]}: training score")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return save_figure(fig, path)


def plot_loss(res: MethodResult, path: Path) -> Path:
    """Figures 3.6 / 3.7: run-averaged loss per episode, per Q-network and summed (log)."""
    from xrlflight.common.plotting import REWARD_COLOURS, TOTAL_COLOUR, save_figure

    plt = pyplot()
    loss = res.loss.mean(0)  # [E, C]
    ep = np.arange(1, loss.shape[0] + 1)
    fig, ax = plt.subplots(figsize=(8, 4))
    total = loss.sum(-1)
    ax.plot(
        ep,
        np.where(total > 0, total, np.nan),
        color="#999999",
        lw=0.5,
        label="sum of the 6 networks, per episode",
    )
    ax.plot(
        ep,
        _positive(moving_average(total, LOSS_SMOOTHING)),
        color=TOTAL_COLOUR,
        lw=1.3,
        label=f"sum, mean over {LOSS_SMOOTHING} episodes",
    )
    for c, name in enumerate(TYPES):
        y = _positive(moving_average(loss[:, c], LOSS_SMOOTHING))
        ax.plot(
            ep,
            y,
            color=REWARD_COLOURS[c],
            lw=0.9,
            label=f"{name} network (mean over {LOSS_SMOOTHING})",
        )
    ax.set_yscale("log")
    ax.set_xlabel("training episode")
    ax.set_ylabel("SmoothL1 loss (mean per update) [-]")
    ax.set_title(f"{METHOD_LABELS[res.method]}: loss (mean of {len(res.loss)} runs)")
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7)
    return save_figure(fig, path)


def plot_evaluation(results: dict[str, MethodResult], summary: dict, path: Path) -> Path:
    """Figure 3.8: run-averaged evaluation score, (a) complete and (b) zoomed near the optimum."""
    from xrlflight.common.plotting import save_figure

    plt = pyplot()
    opt = summary["evaluation"]["optimum"]
    n_eval = summary["protocol"]["eval_episodes"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for ax, zoom in zip(axes, (False, True), strict=True):
        for m, res in results.items():
            colour = METHOD_COLOURS[m]
            mean = res.eval_score.mean(0)
            ax.fill_between(
                res.eval_episode,
                res.eval_score.min(0),
                res.eval_score.max(0),
                color=colour,
                alpha=0.12,
                lw=0,
            )
            ax.plot(
                res.eval_episode,
                mean,
                color=colour,
                lw=1.3,
                marker="o",
                ms=2.5,
                label=f"{METHOD_LABELS[m]} (mean of {len(res.eval_score)} runs; band: range)",
            )
            conv = summary["methods"][m]["convergence_episode"]
            if conv is not None:
                ax.axvline(
                    conv,
                    color=colour,
                    ls=":",
                    lw=1.2,
                    label=f"{METHOD_LABELS[m]} converged: episode {conv}",
                )
        ax.axhline(opt, color="#009E73", ls="--", lw=1.1, label=f"optimum {opt:+.2f}")
        if zoom:
            tol = summary["protocol"]["convergence_tol"]
            ax.axhspan(
                opt - tol,
                opt + tol,
                color="#009E73",
                alpha=0.15,
                lw=0,
                label=f"optimum $\\pm$ {tol:g}",
            )
            ax.set_ylim(opt - 2.0, opt + 0.5)
            ax.set_title("(b) zoomed near the optimum")
        else:
            ax.set_title("(a) complete")
        ax.set_xlabel("training episode")
        ax.set_ylabel(f"mean total reward of {n_eval} greedy episodes [-]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7)
    fig.suptitle(
        "Evaluation score (epsilon = 0, fixed start cells), every "
        f"{summary['protocol']['eval_every']} training episodes"
    )
    fig.tight_layout()
    return save_figure(fig, path)


_ARROWS = {UP: (0.0, 0.32), DOWN: (0.0, -0.32), LEFT: (-0.32, 0.0), RIGHT: (0.32, 0.0)}


def plot_policy(policy: np.ndarray, path: Path, title: str, agreement=None) -> Path:
    """Figure 3.9: the greedy policy as arrows on the grid; grey cells labelled.

    agreement: optional [4, 5] share of runs that chose the drawn action (shown when < 1).
    """
    from xrlflight.common.plotting import save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5.6))
    for r in range(cw.NUM_ROWS):
        for c in range(cw.NUM_COLS):
            y = cw.NUM_ROWS - 1 - r
            grey = (r, c) in GREY_LABELS
            ax.add_patch(
                plt.Rectangle((c, y), 1, 1, fc="#BBBBBB" if grey else "white", ec="#333333", lw=1.0)
            )
            if grey:
                ax.text(c + 0.5, y + 0.5, GREY_LABELS[(r, c)], ha="center", va="center", fontsize=9)
                continue
            a = int(policy[r, c])
            dx, dy = _ARROWS[a]
            ax.annotate(
                "",
                xy=(c + 0.5 + dx, y + 0.5 + dy),
                xytext=(c + 0.5 - dx, y + 0.5 - dy),
                arrowprops=dict(arrowstyle="-|>", lw=2.0, color="#0072B2"),
            )
            ax.text(c + 0.05, y + 0.07, ACTIONS[a], fontsize=7, color="#333333")
            if agreement is not None and agreement[r, c] < 1:
                ax.text(
                    c + 0.95,
                    y + 0.9,
                    f"{100 * agreement[r, c]:.0f}% of runs",
                    fontsize=6.5,
                    ha="right",
                    va="top",
                    color=ALARM_COLOUR,
                )
    ax.set_xlim(0, cw.NUM_COLS)
    ax.set_ylim(0, cw.NUM_ROWS)
    ax.set_xticks(np.arange(cw.NUM_COLS) + 0.5)
    ax.set_xticklabels([f"col {c}" for c in range(cw.NUM_COLS)])
    ax.set_yticks(np.arange(cw.NUM_ROWS) + 0.5)
    ax.set_yticklabels([f"row {r}" for r in reversed(range(cw.NUM_ROWS))])
    ax.set_aspect("equal")
    ax.tick_params(length=0)
    ax.set_title(title, fontsize=10)
    return save_figure(fig, path)


def _bar_labels(ax, x, values):
    for xi, v in zip(x, values, strict=True):
        ax.annotate(
            f"{v:+.2f}",
            (xi, v),
            xytext=(0, 2 if v >= 0 else -2),
            textcoords="offset points",
            ha="center",
            va="bottom" if v >= 0 else "top",
            fontsize=6.5,
        )


def plot_state(expl: dict, state, path: Path, title: str) -> Path:
    """Q-value bars, then per comparison: RDX (with the alarm), MSX without and with the
    boundary rule (figures 3.13-3.30 for one state of one agent)."""
    from xrlflight.common.plotting import REWARD_COLOURS, TOTAL_COLOUR, save_figure

    plt = pyplot()
    comps = expl["comparisons"]
    fig = plt.figure(figsize=(10.5, 2.7 * (1 + len(comps))))
    grid = fig.add_gridspec(1 + len(comps), 3)
    ax = fig.add_subplot(grid[0, :])
    q = np.asarray(expl["q"])
    tot = np.asarray(expl["totals"])
    width = 0.8 / len(TYPES)
    x = np.arange(len(ACTIONS))
    for c, name in enumerate(TYPES):
        offset = x - 0.4 + width * (c + 0.5)
        ax.bar(offset, q[:, c], width, color=REWARD_COLOURS[c], label=name, lw=0)
    ax.hlines(tot, x - 0.42, x + 0.42, color=TOTAL_COLOUR, lw=2.0, label="total")
    top = max(1.0, float(np.abs(q).max()))
    for xi, t in zip(x, tot, strict=True):
        ax.text(xi, 1.12 * top, f"total {t:+.3f}", ha="center", va="bottom", fontsize=7)
    ax.set_ylim(-1.15 * top, 1.3 * top)
    ax.axhline(0, color="#333333", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{a} (greedy)" if a == expl["greedy"] else a for a in ACTIONS])
    ax.set_xlabel("action", fontsize=8)
    ax.set_ylabel(r"$Q_c(s, a)$ [-]", fontsize=8)
    ax.set_title(f"State {state}, Q-value bars: {title}", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    xt = np.arange(len(TYPES))
    for row, cmp in enumerate(comps, start=1):
        delta = np.asarray(cmp["rdx"])
        lim = max(1.0, float(np.abs(delta).max())) * 1.3
        pair = f"{cmp['a1']} vs {cmp['a2']}"
        ax = fig.add_subplot(grid[row, 0])
        ax.bar(xt, delta, 0.6, color=REWARD_COLOURS, edgecolor="black", lw=0.5)
        _bar_labels(ax, xt, delta)
        a, b = cmp["totals"]
        if cmp["alarm"]:
            head, colour = f"EQUAL-REWARD ALARM (totals {a:+.3f}, {b:+.3f})", ALARM_COLOUR
        else:
            head, colour = f"no alarm (totals {a:+.3f}, {b:+.3f})", "black"
        ax.set_title(f"RDX {pair}, sum {a - b:+.3f}\n{head}", fontsize=8, color=colour)
        ax.set_ylabel(r"$\Delta_c$ for " + cmp["a1"] + " [-]", fontsize=8)
        _type_axis(ax, xt, lim)
        minus = [TYPES.index(n) for n in cmp["msx_minus"]]
        for col, key, label in (
            (1, "msx_plus", "MSX (paper)"),
            (2, "msx_plus_boundary_rule", "MSX (boundary rule)"),
        ):
            ax = fig.add_subplot(grid[row, col])
            plus = [TYPES.index(n) for n in cmp[key]]
            members = np.isin(xt, plus + minus)
            bars = ax.bar(
                xt[members],
                delta[members],
                0.6,
                edgecolor="black",
                lw=0.5,
                color=[REWARD_COLOURS[i] for i in xt[members]],
            )
            _bar_labels(ax, xt[members], delta[members])
            added = cmp["boundary_added"] if col == 2 else None
            if added:
                bars[list(xt[members]).index(TYPES.index(added))].set_hatch("//")
            sets = f"+{{{', '.join(cmp[key])}}}  -{{{', '.join(cmp['msx_minus'])}}}"
            if not plus:
                sets = f"{cmp['a1']} not preferred: no MSX"
            note = f"d {cmp['disadvantage']:.3f}, v {cmp['just_insufficient']:.3f}"
            if col == 2:
                note += f"; added {added} (hatched)" if added else "; nothing added"
            ax.set_title(f"{label} {pair}\n{sets}\n{note}", fontsize=7.5)
            _type_axis(ax, xt, lim)
    fig.tight_layout()
    return save_figure(fig, path)


def _type_axis(ax, xt, lim):
    ax.axhline(0, color="#333333", lw=0.8)
    ax.set_xticks(xt)
    ax.set_xticklabels(TYPES, fontsize=7.5)
    ax.set_xlabel("reward type", fontsize=8)
    ax.set_ylim(-lim, lim)
    ax.grid(axis="y", alpha=0.3)


# ---- helpers -----------------------------------------------------------------------------


def _positive(y: np.ndarray) -> np.ndarray:
    """NaN where y <= 0 (for log axes)."""
    return np.where(y > 0, y, np.nan)


def _consensus(policies: list[np.ndarray]) -> np.ndarray:
    """Per cell the action chosen by most runs (ties: the lower action index)."""
    stack = np.stack(policies)
    counts = np.stack([(stack == a).sum(0) for a in range(len(ACTIONS))], axis=-1)
    return np.where(stack[0] < 0, -1, np.argmax(counts, axis=-1))


def _state_key(s) -> str:
    return f"({s[0]},{s[1]})"


def _slug(s) -> str:
    return f"{s[0]}_{s[1]}"


def _round(x, digits: int = 6):
    """Floats (or nested arrays of them) rounded for JSON; NaN becomes None."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        v = float(arr)
        return None if math.isnan(v) else round(v, digits)
    return [_round(v, digits) for v in arr]



