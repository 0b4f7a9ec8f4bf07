"""What the study's runs show: greedy policies against Figure 3.9, learned against exact Q-values,
convergence, the explanations at the four states, the thesis's claims, and the summary
(summary.json, the --json report, curves.csv and the text).

Convergence episode: the training episode of the first evaluation such that it and every later
evaluation have a run-averaged score within ``convergence_tol`` (0.1) of the optimum (the mean
optimal return over the 50 evaluation starts); None if the last evaluation is outside. Per
run, the same with the run's own score equal to the optimum (to 1e-6); "every run optimal
from" is the largest of those. The claims are those the thesis makes of drDQN, checked
against the exact values of :mod:`xrlflight.envs.cliffworld_exact`.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math

import numpy as np

from xrlflight.cliffworld_study.protocol import (
    ACTIONS,
    COMPARISONS,
    DOWN,
    FIGURE_3_9,
    FIGURE_3_9_ALTERNATIVES,
    METHOD_LABELS,
    RIGHT,
    SCHEMA,
    STATES,
    TYPES,
    UNDERTRAINED_EXTRA,
    UP,
    StudyConfig,
    state_key,
)
from xrlflight.cliffworld_study.training import MethodResult
from xrlflight.envs import cliffworld as cw
from xrlflight.envs.cliffworld_exact import exact_policy, exact_q
from xrlflight.explain import comparison_sentence, explain_comparison
from xrlflight.runs.config import preset

_TERMINAL = cw.layout_arrays()[1]  # [4, 5] bool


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
                "rdx": rounded(on.delta),
                "totals": rounded(on.totals),
                "alarm": on.alarm,
                "scale": rounded(on.scale),
                "msx_plus": [TYPES[i] for i in off.plus],
                "msx_minus": [TYPES[i] for i in off.minus],
                "msx_plus_boundary_rule": [TYPES[i] for i in on.plus],
                "boundary_added": None if on.boundary_added is None else TYPES[on.boundary_added],
                "disadvantage": rounded(on.disadvantage),
                "just_insufficient": rounded(on.just_insufficient),
                "sentence": comparison_sentence(on, None, ACTIONS, TYPES, agent="the agent"),
            }
        )
    return out


def explanations(q: np.ndarray, undertrained: bool = False) -> dict:
    """Q-value bars and the thesis's comparisons at the four states of one agent."""
    out = {}
    for s in STATES:
        pairs = COMPARISONS[s] + (UNDERTRAINED_EXTRA.get(s, ()) if undertrained else ())
        out[state_key(s)] = {
            "q": rounded(q[s]),
            "totals": rounded(q[s].sum(-1)),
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


# ---- the summary -------------------------------------------------------------------------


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
                "consensus": policy_names(consensus_policy(policies)),
                "runs": [policy_names(p) for p in policies],
                "matches_figure_3_9": [matches_figure_3_9(p) for p in policies],
                "differences_from_figure_3_9": [policy_differences(p) for p in policies],
            },
            "q_four_states": {
                state_key(s): {
                    "mean": rounded(res.q_final[:, s[0], s[1]].mean(0)),
                    "runs": [rounded(q[s]) for q in res.q_final],
                }
                for s in STATES
            },
            "q_error_greedy": {
                "runs": [rounded(q_error_greedy(q, exact)) for q in res.q_final],
                "max": rounded(max(q_error_greedy(q, exact) for q in res.q_final)),
            },
            "q_error_four_states": {
                "runs": [rounded(q_error_states(q, exact)) for q in res.q_final],
                "max": rounded(max(q_error_states(q, exact) for q in res.q_final)),
            },
            "evaluation": {
                "episodes": [int(e) for e in res.eval_episode],
                "mean_score": rounded(mean_score),
                "scores": [rounded(s) for s in res.eval_score],
            },
            "convergence_episode": convergence_episode(
                res.eval_episode, mean_score, optimum, cfg.convergence_tol
            ),
            "convergence_episode_runs": per_run_conv,
            "every_run_optimal_from": (
                None if any(c is None for c in per_run_conv) else max(per_run_conv)
            ),
            "final_evaluation_gap": rounded(optimum - mean_score[-1]),
            "final_moving_average": rounded(moving_average(totals.mean(0), cfg.moving_average)[-1]),
            "final_loss": rounded(res.loss[:, -cfg.moving_average :].sum(-1).mean()),
            "checks": [claim_checks(q, exact, cfg.q_tol) for q in res.q_final],
            "explanations": {
                "run": 0,
                "seed": res.seeds[0],
                "trained": explanations(res.q_final[0]),
                "undertrained": {
                    "episode": cfg.undertrained_episode,
                    "policy": policy_names(greedy_policy(res.q_under[0])),
                    "q_error_four_states": rounded(q_error_states(res.q_under[0], exact)),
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
            "q_four_states": {state_key(s): rounded(exact[s]) for s in STATES},
        },
        "evaluation": {
            "start_cells": starts.tolist(),
            "optimum": rounded(optimum),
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


# ---- helpers -----------------------------------------------------------------------------


def consensus_policy(policies: list[np.ndarray]) -> np.ndarray:
    """Per cell the action chosen by most runs (ties: the lower action index)."""
    stack = np.stack(policies)
    counts = np.stack([(stack == a).sum(0) for a in range(len(ACTIONS))], axis=-1)
    return np.where(stack[0] < 0, -1, np.argmax(counts, axis=-1))


def rounded(x, digits: int = 6):
    """Floats (or nested arrays of them) rounded for JSON; NaN becomes None."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        v = float(arr)
        return None if math.isnan(v) else round(v, digits)
    return [rounded(v, digits) for v in arr]
