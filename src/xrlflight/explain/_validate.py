"""Input checks shared by the explanation functions (one job: turn input into clean arrays)."""

from __future__ import annotations

import numbers

import numpy as np


def as_finite(x, name: str, min_ndim: int) -> np.ndarray:
    """``np.asarray(x, float64)`` (numpy, jax or nested lists), checked for shape and finiteness.

    Raises ValueError naming the problem for NaN, +-inf, too few dimensions or an empty type axis.
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a real numeric array: {err}") from err
    if arr.ndim < min_ndim:
        raise ValueError(
            f"{name} must have at least {min_ndim} dimension(s), got shape {arr.shape}"
        )
    if min_ndim >= 1 and arr.shape[-1] == 0:
        raise ValueError(f"{name} needs at least one reward type (last axis is empty)")
    if min_ndim >= 2 and arr.shape[-2] == 0:
        raise ValueError(f"{name} needs at least one action (axis -2 is empty)")
    if not np.all(np.isfinite(arr)):
        if np.any(np.isnan(arr)):
            raise ValueError(f"{name} contains NaN ({int(np.isnan(arr).sum())} value(s))")
        raise ValueError(f"{name} contains inf ({int(np.isinf(arr).sum())} value(s))")
    return arr


def as_q(q, name: str = "q") -> np.ndarray:
    """Decomposed Q-values as float64, shape [..., actions, types]."""
    return as_finite(q, name, min_ndim=2)


def as_delta(delta, name: str = "delta") -> np.ndarray:
    """Reward differences as float64, shape [..., types]."""
    return as_finite(delta, name, min_ndim=1)


def as_delta_vector(delta, name: str = "delta") -> np.ndarray:
    """One comparison's reward differences, shape [types] exactly."""
    arr = as_delta(delta, name)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one comparison of shape [types], got shape {arr.shape}")
    return arr


def as_actions(a, n_actions: int, name: str) -> np.ndarray:
    """Action index (int or integer array) checked against ``0 <= a < n_actions``.

    Raises TypeError for non-integer indices (bools and floats included) and ValueError for
    indices out of range (negative indices are refused rather than counted from the end).
    """
    if isinstance(a, bool | np.bool_):
        raise TypeError(f"action index {name} must be an integer, got bool {a!r}")
    if isinstance(a, numbers.Integral):
        arr = np.asarray(int(a))
    else:
        arr = np.asarray(a)
        if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.integer):
            raise TypeError(
                f"action index {name} must be an integer or integer array, got dtype {arr.dtype}"
            )
    if arr.size and (arr.min() < 0 or arr.max() >= n_actions):
        bad = arr[(arr < 0) | (arr >= n_actions)].ravel()[0]
        raise ValueError(
            f"action index {name}={int(bad)} is out of range for {n_actions} action(s) "
            f"(valid: 0..{n_actions - 1})"
        )
    return arr.astype(np.intp)


def as_tol(x, name: str) -> float:
    """A finite non-negative tolerance."""
    val = float(x)
    if not np.isfinite(val) or val < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {x!r}")
    return val
