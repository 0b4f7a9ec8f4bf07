"""Dominant Reward eXplanations (DRX, article Algorithm 2) over a task segment.

For every step t of the segment the greedy action a* = argmax_a sum_c Q_c(s_t, a) (ties: the
lowest action index) is compared with every other action a_k; every reward type in
MSX+(s_t, a*, a_k) gets one count. With the equal-reward alarm on, a comparison that raises the
alarm adds no count (no reward type dominates a near-tie) but still counts as a comparison, so
shares are counts / (steps * (actions - 1)) in every case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._sums import seqsum
from ._validate import as_finite
from .alarm import ALARM_REL_TOL
from .confidence import stated_masks
from .msx import BOUNDARY_TOL, MSXOptions, msx_masks, options_of


@dataclass(frozen=True)
class DRXResult:
    """DRX of one segment.

    counts: [C] int, times each type was in MSX+(s_t, a*, a_k) (alarm comparisons excluded
        when the alarm is on).
    shares: [C] float, counts / n_comparisons (all 0 for an empty segment or a single action).
    n_steps, n_comparisons (= n_steps * (actions - 1)).
    n_alarms: comparisons that raised the alarm (0 when it is off).
    n_empty: comparisons that added no count (a* tied with a_k, or skipped for the alarm).
    """

    counts: np.ndarray
    shares: np.ndarray
    n_steps: int
    n_comparisons: int
    n_alarms: int
    n_empty: int

    def to_dict(self) -> dict:
        """Plain Python types for JSON."""
        return {
            "counts": [int(c) for c in self.counts],
            "shares": [float(s) for s in self.shares],
            "n_steps": self.n_steps,
            "n_comparisons": self.n_comparisons,
            "n_alarms": self.n_alarms,
            "n_empty": self.n_empty,
        }


def greedy_actions(q) -> np.ndarray:
    """argmax_a of the total Q-value (lowest index on ties): [..., A, C] -> [...] int."""
    q = as_finite(q, "q", min_ndim=2)
    return np.argmax(seqsum(q), axis=-1)


def drx_detail(
    q_segment,
    *,
    equal_reward_alarm: bool = False,
    boundary_rule: bool = False,
    rel_tol: float = ALARM_REL_TOL,
    boundary_tol: float = BOUNDARY_TOL,
    chosen=None,
    uncertain=None,
    unresolved=None,
    options: MSXOptions | None = None,
) -> DRXResult:
    """DRX of q_segment [steps, A, C] with counts, shares and comparison tallies.

    chosen [steps]: the action compared with the others at each step (default: the greedy
    one; a manoeuvre explanation's plan); uncertain [steps, A] and unresolved [steps, A, C]:
    the agent's uncertainty (explain/confidence.py): an uncertain comparison adds no count,
    as one under the alarm, and an unresolved type is never counted. options: the alarm, the
    boundary rule and their tolerances as one MSXOptions.
    """
    q = as_finite(q_segment, "q_segment", min_ndim=3)
    if q.ndim != 3:
        raise ValueError(f"q_segment must have shape [steps, actions, types], got {q.shape}")
    n_steps, n_actions, n_types = q.shape
    n_cmp = n_steps * (n_actions - 1)
    if n_cmp == 0:
        zeros = np.zeros(n_types, dtype=np.int64)
        return DRXResult(zeros, np.zeros(n_types), n_steps, 0, 0, 0)

    best = np.argmax(seqsum(q), axis=-1) if chosen is None else np.asarray(chosen, int)
    q_best = np.take_along_axis(q, best[:, None, None], axis=1)  # [S, 1, C]
    delta = q_best - q  # [S, A, C]: RDX(s_t, a*, a_k) for every a_k
    size = seqsum(np.abs(q))  # [S, A]
    scale = 0.5 * (np.take_along_axis(size, best[:, None], axis=1) + size)
    opt = options_of(options, equal_reward_alarm, boundary_rule, rel_tol, boundary_tol)
    if uncertain is None and unresolved is None:
        res = msx_masks(delta, scale=scale, options=opt)
        quiet = res.alarm
    else:
        res = stated_masks(delta, scale=scale, uncertain=uncertain, unresolved=unresolved,
                           options=opt)
        quiet = ~res.stated
    alt = np.arange(n_actions)[None, :] != best[:, None]  # [S, A]: a_k != a*
    used = alt & ~quiet
    counts = np.sum(res.plus & used[..., None], axis=(0, 1)).astype(np.int64)
    n_alarms = int(np.sum(res.alarm & alt))
    n_empty = int(np.sum(alt & ~(used & res.preferred)))
    return DRXResult(counts, counts / n_cmp, n_steps, n_cmp, n_alarms, n_empty)


def drx(
    q_segment,
    *,
    equal_reward_alarm: bool = False,
    boundary_rule: bool = False,
    rel_tol: float = ALARM_REL_TOL,
    boundary_tol: float = BOUNDARY_TOL,
    options: MSXOptions | None = None,
) -> np.ndarray:
    """DRX counts per reward type (int array [C]) for q_segment [steps, A, C].

    Defaults are Algorithm 2 as published. See :func:`drx_detail` for shares and tallies.
    """
    opt = options_of(options, equal_reward_alarm, boundary_rule, rel_tol, boundary_tol)
    return drx_detail(q_segment, options=opt).counts
