"""Sums in a fixed, documented order so that scalar and vectorised code agree bit for bit."""

from __future__ import annotations

import numpy as np


def seqsum(x: np.ndarray) -> np.ndarray:
    """Sum over the last axis, strictly left to right (``np.sum`` may use pairwise summation).

    Shape [..., n] -> [...]; an empty last axis sums to 0.
    """
    if x.shape[-1] == 0:
        return np.zeros(x.shape[:-1])
    return np.cumsum(x, axis=-1)[..., -1]


def pysum(values) -> float:
    """Left-to-right float sum of an iterable, matching :func:`seqsum` (``sum`` may compensate)."""
    total = 0.0
    for v in values:
        total += float(v)
    return total
