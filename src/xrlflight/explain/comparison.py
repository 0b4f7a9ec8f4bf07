"""One complete comparison of two actions in one state (for the CLI and the HTML viewer)."""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

import numpy as np

from ._validate import as_actions, as_q
from .alarm import ALARM_REL_TOL, comparison_scale
from .msx import BOUNDARY_TOL, MSXOptions, msx_detail, options_of
from .rdx import rdx, totals


@dataclass(frozen=True)
class Comparison:
    """Explanation of a1 over a2 in one state. Type indices refer to the last axis of q."""

    a1: int
    a2: int
    delta: tuple[float, ...]  # RDX, one value per type
    plus: tuple[int, ...]  # MSX+, in the order chosen
    minus: tuple[int, ...]  # MSX-, in the order chosen
    alarm: bool  # equal-reward alarm (False when switched off)
    totals: tuple[float, float]  # (Q(s, a1), Q(s, a2))
    preferred: bool  # sum Delta > 0, i.e. MSX+ exists
    disadvantage: float  # d
    just_insufficient: float  # v
    boundary_added: int | None  # type appended by the boundary rule
    scale: float  # (sum|Q(s,a1)| + sum|Q(s,a2)|) / 2, the alarm's yardstick
    # the agent's own uncertainty (explain/confidence.py): the total difference lies within
    # it (then no reason is stated), and the types whose difference does (never named)
    uncertain: bool = False
    unresolved: tuple[int, ...] = ()
    uncertainty: float | None = None  # the bound on the total difference, where known

    def to_dict(self) -> dict:
        """JSON-ready dict of plain Python types (tuples become lists)."""
        out = asdict(self)
        for key in ("delta", "plus", "minus", "totals", "unresolved"):
            out[key] = list(out[key])
        return out


def explain_comparison(
    q,
    a1: int,
    a2: int,
    *,
    equal_reward_alarm: bool = True,
    boundary_rule: bool = True,
    rel_tol: float = ALARM_REL_TOL,
    boundary_tol: float = BOUNDARY_TOL,
    unresolved=None,
    uncertain: bool = False,
    uncertainty: float | None = None,
    options: MSXOptions | None = None,
) -> Comparison:
    """RDX, MSX and the alarm of a1 over a2 for q [A, C] of one state (both modifications on).

    The alarm uses the Q-based scale; when it fires, plus/minus are still the paper's sets
    (boundary rule skipped) and the sentence should say the actions are worth about the same.
    unresolved [C] bool: types whose difference lies within the agent's uncertainty; MSX is
    then computed with them set to zero (the alarm still on the full difference);
    uncertain / uncertainty: the total difference lies within the bound `uncertainty`.
    options: the alarm, the boundary rule and their tolerances as one MSXOptions.
    """
    q = as_q(q)
    if q.ndim != 2:
        raise ValueError(f"explain_comparison takes one state, q of shape [A, C]; got {q.shape}")
    i1 = int(as_actions(a1, q.shape[0], "a1"))
    i2 = int(as_actions(a2, q.shape[0], "a2"))
    delta = rdx(q, i1, i2)
    scale = float(comparison_scale(q, i1, i2))
    skip = () if unresolved is None else tuple(int(c) for c in np.flatnonzero(unresolved))
    opt = options_of(options, equal_reward_alarm, boundary_rule, rel_tol, boundary_tol)
    r = msx_detail(delta, scale=scale, options=opt)
    if skip:  # MSX of the resolved types; the alarm and preference of the full difference
        alarm = r.alarm
        r = msx_detail(
            np.where(np.asarray(unresolved, bool), 0.0, delta),
            options=opt.replace(equal_reward_alarm=False,
                                boundary_rule=opt.boundary_rule and not alarm),
        )
        r = dataclasses.replace(r, alarm=alarm)
    tot = totals(q)
    return Comparison(
        a1=i1,
        a2=i2,
        delta=tuple(float(x) for x in delta),
        plus=r.plus,
        minus=r.minus,
        alarm=r.alarm,
        totals=(float(tot[i1]), float(tot[i2])),
        preferred=r.preferred,
        disadvantage=r.disadvantage,
        just_insufficient=r.just_insufficient,
        boundary_added=r.boundary_added,
        scale=scale,
        uncertain=bool(uncertain),
        unresolved=skip,
        uncertainty=None if uncertainty is None else float(uncertainty),
    )
