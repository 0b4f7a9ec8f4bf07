"""Q-value bars and Reward Difference eXplanations (RDX)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._sums import seqsum
from ._validate import as_actions, as_q


class QBars(NamedTuple):
    """Data of a Q-value bar plot.

    values: Q_c(s, a), shape [..., actions, types] (float64 copy of the input).
    totals: Q(s, a) = sum_c Q_c(s, a), shape [..., actions].
    """

    values: np.ndarray
    totals: np.ndarray


def totals(q) -> np.ndarray:
    """Total Q-value per action, sum_c Q_c summed left to right: [..., A, C] -> [..., A]."""
    return seqsum(as_q(q))


def q_bars(q) -> QBars:
    """Q-value bars for every action and type: ``QBars(values [..., A, C], totals [..., A])``."""
    values = np.array(as_q(q), dtype=np.float64)
    return QBars(values=values, totals=seqsum(values))


def take_actions(q: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Q(s, a) for checked q [..., A, C] and indices idx -> [*broadcast(q.shape[:-2], idx), C]."""
    lead = np.broadcast_shapes(q.shape[:-2], idx.shape)
    qb = np.broadcast_to(q, lead + q.shape[-2:])
    ib = np.broadcast_to(idx, lead)[..., None, None]
    return np.take_along_axis(qb, ib, axis=-2)[..., 0, :]


def rdx(q, a1, a2) -> np.ndarray:
    """RDX Delta(s, a1, a2) = Q(s, a1) - Q(s, a2), one value per reward type.

    q: [..., A, C]; a1, a2: ints or integer arrays broadcastable to q.shape[:-2].
    Returns [*broadcast(q.shape[:-2], a1, a2), C]. Positive Delta_c is a reason for a1.
    """
    q = as_q(q)
    i1 = as_actions(a1, q.shape[-2], "a1")
    i2 = as_actions(a2, q.shape[-2], "a2")
    return take_actions(q, i1) - take_actions(q, i2)


def rdx_all(q) -> np.ndarray:
    """RDX for every ordered action pair: [..., A, C] -> [..., A (a1), A (a2), C]."""
    q = as_q(q)
    return q[..., :, None, :] - q[..., None, :, :]
