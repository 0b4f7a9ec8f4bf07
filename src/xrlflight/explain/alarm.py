"""Equal-reward alarm (thesis 3.2.4, first modification).

A comparison (s, a1, a2) raises the alarm when its two total Q-values are worth about the same:

    |sum_c Delta_c|  <  rel_tol * scale      or      sum_c Delta_c == 0

with ``scale = (sum_c |Q_c(s, a1)| + sum_c |Q_c(s, a2)|) / 2`` (the mean over the two actions of
the size of the decomposed vector) and ``rel_tol = 0.01``. The difference of the totals is
computed as the left-to-right sum of Delta, so the alarm from ``q`` and the alarm from ``delta``
with the same scale are the same number. When only Delta is known the scale falls back to
``sum_c |Delta_c| / 2``, which is never larger than the Q-based scale (triangle inequality), so
a delta-only alarm implies the Q-based alarm.
"""

from __future__ import annotations

import numpy as np

from ._sums import pysum, seqsum
from ._validate import as_actions, as_q, as_tol
from .rdx import rdx, take_actions

ALARM_REL_TOL = 0.01


def comparison_scale(q, a1, a2) -> np.ndarray:
    """Size of a comparison: (sum_c |Q_c(s,a1)| + sum_c |Q_c(s,a2)|) / 2.

    q: [..., A, C]; a1, a2 broadcastable to q.shape[:-2]. Returns [*broadcast lead].
    """
    q = as_q(q)
    size = seqsum(np.abs(q))[..., None]  # [..., A, 1]: reuse take_actions on a 1-"type" array
    s1 = take_actions(size, as_actions(a1, q.shape[-2], "a1"))[..., 0]
    s2 = take_actions(size, as_actions(a2, q.shape[-2], "a2"))[..., 0]
    return 0.5 * (s1 + s2)


def alarm_from_delta(delta: np.ndarray, scale=None, rel_tol: float = ALARM_REL_TOL) -> np.ndarray:
    """Vectorised alarm for checked delta [..., C] and scale [...] (None: sum|Delta| / 2)."""
    diff = seqsum(delta)
    if scale is None:
        scale = 0.5 * seqsum(np.abs(delta))
    else:
        scale = _as_scale(scale)
    return (np.abs(diff) < rel_tol * scale) | (diff == 0)


def alarm_scalar(values, scale: float | None, rel_tol: float = ALARM_REL_TOL) -> bool:
    """The same rule on one comparison, in plain Python floats (used by the scalar ``msx``)."""
    diff = pysum(values)
    if scale is None:
        scale = 0.5 * pysum(abs(v) for v in values)
    return abs(diff) < rel_tol * scale or diff == 0.0


def equal_reward_alarm(q, a1, a2, *, rel_tol: float = ALARM_REL_TOL):
    """Equal-reward alarm of a1 vs a2 from decomposed Q-values (see module docstring).

    q: [..., A, C]; a1, a2: ints or integer arrays broadcastable to q.shape[:-2].
    Returns a Python bool for a single comparison, else a bool array of the broadcast shape.
    The rule is symmetric in a1 and a2; a1 == a2 always raises it (identical totals).
    """
    rel_tol = as_tol(rel_tol, "rel_tol")
    out = alarm_from_delta(rdx(q, a1, a2), comparison_scale(q, a1, a2), rel_tol)
    return bool(out) if out.ndim == 0 else out


def _as_scale(scale) -> np.ndarray:
    arr = np.asarray(scale, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError("scale must be finite and >= 0")
    return arr
