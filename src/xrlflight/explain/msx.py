"""Minimal Sufficient eXplanations (MSX), one comparison at a time and vectorised.

For Delta = RDX(s, a1, a2) over C reward types (docs/explanations.md has the full reference):

- order: positive Delta_c by descending value, negative Delta_c by descending magnitude; equal
  values keep the lower type index first; zero components are in neither list.
- d = sum of the magnitudes of the negative components (summed in that order).
- MSX+ = the shortest prefix of the positive list whose running sum is strictly > d. If none
  exists (sum Delta <= 0: a1 is not preferred over a2), MSX+ = MSX- = () and there is nothing
  to explain.
- v = sum(MSX+) without its smallest (last) member; 0 when MSX+ has one member.
- MSX- = the shortest prefix of the negative list whose running magnitude is strictly > v. If
  none exists (only when v == d exactly) MSX- is the whole negative list.
- equal-reward alarm (flag): see :mod:`xrlflight.explain.alarm`. It does not change the sets
  the paper defines; it only suppresses the boundary rule.
- boundary rule (flag): if the alarm is not raised and sum(MSX+) - sum|MSX-| < 0.03 sum(MSX+),
  append the next positive type of the list to MSX+ (if any is left). MSX- is not recomputed.

The flags and their tolerances are one record, `MSXOptions` (`PAPER`: the definition above,
`THESIS`: both modifications on); every function here, in `comparison`, `confidence` and
`drx` takes it as `options=` (the separate keywords remain as shorthand; `options`, when
given, replaces them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._validate import as_delta, as_delta_vector, as_tol
from .alarm import ALARM_REL_TOL, alarm_from_delta, alarm_scalar

BOUNDARY_TOL = 0.03


@dataclass(frozen=True)
class MSXOptions:
    """How MSX+ and MSX- are chosen (module doc); the defaults are the paper's definition.

    equal_reward_alarm: the alarm (`explain.alarm`) at `alarm_rel_tol` of the comparison's
    size; when raised it suppresses the boundary rule. boundary_rule: the rule at
    `boundary_tol` of sum MSX+. Tolerances are finite and >= 0 (ValueError naming the field).
    """

    equal_reward_alarm: bool = False
    boundary_rule: bool = False
    alarm_rel_tol: float = ALARM_REL_TOL
    boundary_tol: float = BOUNDARY_TOL

    def __post_init__(self):
        object.__setattr__(self, "equal_reward_alarm", bool(self.equal_reward_alarm))
        object.__setattr__(self, "boundary_rule", bool(self.boundary_rule))
        object.__setattr__(self, "alarm_rel_tol", as_tol(self.alarm_rel_tol, "alarm_rel_tol"))
        object.__setattr__(self, "boundary_tol", as_tol(self.boundary_tol, "boundary_tol"))

    def replace(self, **changes) -> MSXOptions:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {
            "equal_reward_alarm": self.equal_reward_alarm,
            "boundary_rule": self.boundary_rule,
            "alarm_rel_tol": self.alarm_rel_tol,
            "boundary_tol": self.boundary_tol,
        }


PAPER = MSXOptions()
THESIS = MSXOptions(equal_reward_alarm=True, boundary_rule=True)


def options_of(options: MSXOptions | None, equal_reward_alarm: bool, boundary_rule: bool,
               rel_tol: float, boundary_tol: float) -> MSXOptions:
    """`options` if given, else the record of the separate keywords."""
    if options is not None:
        if not isinstance(options, MSXOptions):
            raise TypeError(f"options must be MSXOptions, got {type(options).__name__}")
        return options
    return MSXOptions(equal_reward_alarm, boundary_rule, rel_tol, boundary_tol)


@dataclass(frozen=True)
class MSXDetail:
    """Everything one MSX computation produced (indices are reward-type indices)."""

    plus: tuple[int, ...]
    minus: tuple[int, ...]
    preferred: bool  # some set of reasons for a1 outweighs d (sum Delta > 0)
    disadvantage: float  # d
    just_insufficient: float  # v (0.0 when not preferred)
    alarm: bool  # False unless the alarm flag is on and it fired
    boundary_added: int | None  # the type the boundary rule appended, if any


def msx_detail(
    delta,
    *,
    equal_reward_alarm: bool = False,
    boundary_rule: bool = False,
    scale: float | None = None,
    rel_tol: float = ALARM_REL_TOL,
    boundary_tol: float = BOUNDARY_TOL,
    options: MSXOptions | None = None,
) -> MSXDetail:
    """MSX of one comparison with the intermediate quantities. delta: [C]; scale: see msx."""
    values = [float(x) for x in as_delta_vector(delta)]
    opt = options_of(options, equal_reward_alarm, boundary_rule, rel_tol, boundary_tol)
    equal_reward_alarm, boundary_rule = opt.equal_reward_alarm, opt.boundary_rule
    rel_tol, boundary_tol = opt.alarm_rel_tol, opt.boundary_tol
    if scale is not None:
        scale = as_tol(scale, "scale")
    pos = sorted((i for i, x in enumerate(values) if x > 0), key=lambda i: (-values[i], i))
    neg = sorted((i for i, x in enumerate(values) if x < 0), key=lambda i: (values[i], i))
    alarm = bool(equal_reward_alarm) and alarm_scalar(values, scale, rel_tol)

    d = 0.0
    for i in neg:
        d += -values[i]

    plus: list[int] = []
    plus_sum = 0.0
    v = 0.0
    for i in pos:
        v = plus_sum
        plus.append(i)
        plus_sum += values[i]
        if plus_sum > d:
            break
    else:  # no prefix (and hence no set at all) outweighs d
        return MSXDetail((), (), False, d, 0.0, alarm, None)

    minus: list[int] = []
    minus_sum = 0.0
    for i in neg:
        minus.append(i)
        minus_sum += -values[i]
        if minus_sum > v:
            break

    added = None
    if (
        boundary_rule
        and not alarm
        and len(plus) < len(pos)
        and plus_sum - minus_sum < boundary_tol * plus_sum
    ):
        added = pos[len(plus)]
        plus.append(added)
    return MSXDetail(tuple(plus), tuple(minus), True, d, v, alarm, added)


def msx(
    delta,
    *,
    equal_reward_alarm: bool = False,
    boundary_rule: bool = False,
    scale: float | None = None,
    rel_tol: float = ALARM_REL_TOL,
    boundary_tol: float = BOUNDARY_TOL,
    options: MSXOptions | None = None,
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(MSX+, MSX-) of one comparison as tuples of type indices, in the order they were chosen.

    delta: [C] = RDX(s, a1, a2). Defaults are the paper's definition. ``equal_reward_alarm``
    turns the alarm on; it is computed against ``scale`` (use
    :func:`~xrlflight.explain.alarm.comparison_scale` of the Q-values; None falls back to
    sum|Delta| / 2) and, when raised, only suppresses the boundary rule: the sets are still the
    paper's (use :func:`explain_comparison` to get the alarm itself). ``boundary_rule`` turns
    on the 3 % rule (`options`: all of them as one MSXOptions). Raises ValueError for NaN/inf,
    an empty or multi-dimensional delta.
    """
    r = msx_detail(
        delta,
        scale=scale,
        options=options_of(options, equal_reward_alarm, boundary_rule, rel_tol, boundary_tol),
    )
    return r.plus, r.minus


class MSXMasks(NamedTuple):
    """Vectorised MSX: boolean masks over the reward types.

    plus, minus: [..., C] membership of MSX+ / MSX-.
    alarm: [...] equal-reward alarm (all False when the flag is off).
    preferred: [...] whether MSX+ exists (sum Delta > 0).
    boundary_added: [..., C] the type the boundary rule appended (at most one True per row).
    """

    plus: np.ndarray
    minus: np.ndarray
    alarm: np.ndarray
    preferred: np.ndarray
    boundary_added: np.ndarray


def msx_masks(
    delta,
    *,
    equal_reward_alarm: bool = False,
    boundary_rule: bool = False,
    scale=None,
    rel_tol: float = ALARM_REL_TOL,
    boundary_tol: float = BOUNDARY_TOL,
    options: MSXOptions | None = None,
) -> MSXMasks:
    """MSX of many comparisons at once; same definitions and float results as :func:`msx`.

    delta: [..., C]; scale: None or broadcastable to delta.shape[:-1].
    """
    delta = as_delta(delta)
    opt = options_of(options, equal_reward_alarm, boundary_rule, rel_tol, boundary_tol)
    equal_reward_alarm, boundary_rule = opt.equal_reward_alarm, opt.boundary_rule
    rel_tol, boundary_tol = opt.alarm_rel_tol, opt.boundary_tol
    n_types = delta.shape[-1]
    lead = delta.shape[:-1]
    ranks = np.arange(n_types)

    if equal_reward_alarm:
        alarm = np.broadcast_to(alarm_from_delta(delta, scale, rel_tol), lead)
    else:
        alarm = np.zeros(lead, dtype=bool)

    # Positive list: argsort of -Delta (stable) puts positives first, largest first.
    order_p = np.argsort(-delta, axis=-1, kind="stable")
    sp = np.take_along_axis(delta, order_p, axis=-1)
    n_pos = np.sum(sp > 0, axis=-1)
    cum_p = np.cumsum(np.where(sp > 0, sp, 0.0), axis=-1)
    # Negative list: argsort of Delta (stable) puts negatives first, largest magnitude first.
    order_n = np.argsort(delta, axis=-1, kind="stable")
    sn = np.take_along_axis(delta, order_n, axis=-1)
    n_neg = np.sum(sn < 0, axis=-1)
    cum_n = np.cumsum(np.where(sn < 0, -sn, 0.0), axis=-1)
    d = cum_n[..., -1]

    over_p = cum_p > d[..., None]
    preferred = over_p[..., -1]
    k = np.where(preferred, np.argmax(over_p, axis=-1) + 1, 0)  # |MSX+|
    plus_sum = _at(cum_p, k - 1)
    v = _at(cum_p, k - 2)

    over_n = cum_n > v[..., None]
    m = np.where(over_n[..., -1], np.argmax(over_n, axis=-1) + 1, n_neg)
    m = np.where(preferred, m, 0)  # |MSX-|
    minus_sum = _at(cum_n, m - 1)

    add = np.zeros(lead, dtype=bool)
    if boundary_rule:
        add = preferred & ~alarm & (k < n_pos) & (plus_sum - minus_sum < boundary_tol * plus_sum)
    k_final = k + add

    plus = _unsort(ranks < k_final[..., None], order_p)
    minus = _unsort(ranks < m[..., None], order_n)
    added = _unsort((ranks == k[..., None]) & add[..., None], order_p)
    return MSXMasks(plus, minus, np.array(alarm), preferred, added)


def _at(cum: np.ndarray, j: np.ndarray) -> np.ndarray:
    """cum[..., j] per row, 0.0 where j < 0."""
    jj = np.maximum(j, 0)[..., None]
    return np.where(j >= 0, np.take_along_axis(cum, jj, axis=-1)[..., 0], 0.0)


def _unsort(sorted_mask: np.ndarray, order: np.ndarray) -> np.ndarray:
    out = np.empty_like(sorted_mask)
    np.put_along_axis(out, order, sorted_mask, axis=-1)
    return out
