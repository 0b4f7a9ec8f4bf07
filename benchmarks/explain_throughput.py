"""Explanation throughput for one synthetic flight: vectorised code vs a per-step Python loop.

A seeded random 600-step flight with 3 actions and 3 reward types is explained completely:
Q-value bars, RDX for every ordered action pair, MSX with both thesis modifications (alarm and
boundary rule) for every greedy-vs-alternative pair and for every ordered pair, and DRX over
four equal segments. The vectorised functions and a straightforward loop over the scalar ones
(explain_comparison, i.e. rdx + msx) run in the same process; the script checks that both give
identical results and prints best-of-N times and their ratio. Target: vectorised < 50 ms.

Run: .venv/bin/python benchmarks/explain_throughput.py [--steps 600] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from itertools import pairwise
from pathlib import Path

import numpy as np

try:
    import xrlflight  # noqa: F401
except ImportError:  # not installed: use the source tree
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from xrlflight.explain import (
    comparison_scale,
    drx_detail,
    explain_comparison,
    greedy_actions,
    msx_masks,
    q_bars,
    rdx,
    rdx_all,
    totals,
)

N_ACTIONS, N_TYPES, N_SEGMENTS = 3, 3, 4
TARGET_S = 0.050


def synthetic_flight(steps: int, seed: int) -> np.ndarray:
    """[steps, 3, 3] decomposed Q-values on a 0.05 grid, with planted near-ties and boundaries."""
    rng = np.random.default_rng(seed)
    q = np.round(rng.normal(-4.0, 3.0, size=(steps, N_ACTIONS, N_TYPES)) * 20) / 20
    tie = rng.random(steps) < 0.1  # actions 0 and 2 nearly equal: equal-reward alarms
    q[tie, 2] = q[tie, 0] + rng.normal(0, 0.01, size=(int(tie.sum()), N_TYPES))
    edge = rng.random(steps) < 0.1  # type 0 barely outweighs type 1: boundary-rule cases
    q[edge, 1, 0] = q[edge, 0, 0] - 5.0
    q[edge, 1, 1] = q[edge, 0, 1] + 4.9
    return q


def segments(steps: int) -> list[slice]:
    edges = np.linspace(0, steps, N_SEGMENTS + 1).astype(int)
    return [slice(int(a), int(b)) for a, b in pairwise(edges)]


FLAGS = {"equal_reward_alarm": True, "boundary_rule": True}


def explain_vectorised(q: np.ndarray) -> dict:
    steps = q.shape[0]
    bars = q_bars(q)
    pairs = rdx_all(q)  # [S, A, A, C]
    idx = np.arange(N_ACTIONS)
    scale = comparison_scale(q[:, None, None], idx[:, None], idx[None, :])  # [S, A, A]
    every = msx_masks(pairs, scale=scale, **FLAGS)
    best = greedy_actions(q)
    alts = np.array([[k for k in idx if k != b] for b in range(N_ACTIONS)])[best]  # [S, A-1]
    rows = np.arange(steps)[:, None]
    greedy = msx_masks(pairs[rows, best[:, None], alts], scale=scale[rows, best[:, None], alts],
                       **FLAGS)  # fmt: skip
    drxs = [drx_detail(q[seg], **FLAGS) for seg in segments(steps)]
    return {
        "totals": bars.totals,
        "rdx": pairs,
        "every": every,
        "best": best,
        "alts": alts,
        "greedy": greedy,
        "drx": [d.counts for d in drxs],
    }


def explain_loop(q: np.ndarray) -> dict:
    steps = q.shape[0]
    out_totals, out_rdx, every, best_all, greedy = [], [], {}, [], {}
    for t in range(steps):
        qt = q[t]
        out_totals.append(q_bars(qt).totals)
        row = np.zeros((N_ACTIONS, N_ACTIONS, N_TYPES))
        for a1 in range(N_ACTIONS):
            for a2 in range(N_ACTIONS):
                row[a1, a2] = rdx(qt, a1, a2)
                if a1 == a2:
                    continue
                c = explain_comparison(qt, a1, a2, **FLAGS)
                every[t, a1, a2] = (set(c.plus), set(c.minus), c.alarm)
        out_rdx.append(row)
        best = int(np.argmax(totals(qt)))
        best_all.append(best)
        for k in range(N_ACTIONS):
            if k != best:
                c = explain_comparison(qt, best, k, **FLAGS)
                greedy[t, k] = (set(c.plus), set(c.minus), c.alarm)
    drxs = []
    for seg in segments(steps):
        counts = np.zeros(N_TYPES, dtype=np.int64)
        for qt in q[seg]:
            best = int(np.argmax(totals(qt)))
            for k in range(N_ACTIONS):
                if k == best:
                    continue
                c = explain_comparison(qt, best, k, **FLAGS)
                if c.alarm:  # DRX: alarm comparisons add no count
                    continue
                for i in c.plus:
                    counts[i] += 1
        drxs.append(counts)
    return {
        "totals": np.array(out_totals),
        "rdx": np.array(out_rdx),
        "every": every,
        "best": np.array(best_all),
        "greedy": greedy,
        "drx": drxs,
    }


def _sets(masks, index) -> tuple[set, set, bool]:
    return (
        set(np.flatnonzero(masks.plus[index]).tolist()),
        set(np.flatnonzero(masks.minus[index]).tolist()),
        bool(masks.alarm[index]),
    )


def identical(v: dict, lp: dict) -> bool:
    ok = np.array_equal(v["totals"], lp["totals"]) and np.array_equal(v["rdx"], lp["rdx"])
    ok &= np.array_equal(v["best"], lp["best"])
    ok &= all(_sets(v["every"], key) == val for key, val in lp["every"].items())
    for (t, k), val in lp["greedy"].items():
        j = int(np.flatnonzero(v["alts"][t] == k)[0])
        ok &= _sets(v["greedy"], (t, j)) == val
    ok &= all(np.array_equal(a, b) for a, b in zip(v["drx"], lp["drx"], strict=True))
    return bool(ok)


def best_time(fn, q, repeats: int) -> tuple[float, dict]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(q)
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)

    q = synthetic_flight(args.steps, args.seed)
    t_vec, vec = best_time(explain_vectorised, q, args.repeats)
    t_loop, loop = best_time(explain_loop, q, max(1, args.repeats // 2))
    same = identical(vec, loop)

    n_pairs = args.steps * N_ACTIONS * (N_ACTIONS - 1)
    off_diag = ~np.eye(N_ACTIONS, dtype=bool)
    print(f"flight: {args.steps} steps x {N_ACTIONS} actions x {N_TYPES} types (seed {args.seed})")
    print(f"comparisons: {n_pairs} ordered pairs, {args.steps * (N_ACTIONS - 1)} greedy-vs-alt")
    print(f"alarms (ordered pairs): {int(vec['every'].alarm[:, off_diag].sum())}, "
          f"boundary additions: {int(vec['every'].boundary_added[:, off_diag].sum())}")  # fmt: skip
    for i, counts in enumerate(vec["drx"]):
        print(f"DRX segment {i + 1}: counts {counts.tolist()}")
    print(f"vectorised: {t_vec * 1e3:8.2f} ms (best of {args.repeats})")
    print(f"loop:       {t_loop * 1e3:8.2f} ms (best of {max(1, args.repeats // 2)})")
    print(f"speed-up:   {t_loop / t_vec:8.1f} x")
    print(f"identical results: {same}")
    print(f"target vectorised < {TARGET_S * 1e3:.0f} ms: {'met' if t_vec < TARGET_S else 'MISSED'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
