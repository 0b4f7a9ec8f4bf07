"""What an explanation may state, given the agent's own uncertainty (pure, vectorised).

A comparison's difference Delta [..., C] is *uncertain* when its total lies within the
agent's uncertainty, and a type is *unresolved* when its own difference does (the caller
measures both: an error bound against simulation, an ensemble's spread). The equal-reward
alarm is computed on the full difference, as always; MSX+ and MSX- are computed on the
difference with every unresolved type set to zero, so a type whose sign the agent cannot
tell is never named as a reason. A comparison is *stated* when it raises neither the alarm
nor the uncertainty flag.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._validate import as_delta
from .alarm import ALARM_REL_TOL, alarm_from_delta
from .msx import BOUNDARY_TOL, MSXOptions, msx_masks, options_of


class StatedMasks(NamedTuple):
    plus: np.ndarray  # [..., C] MSX+ of the resolved difference
    minus: np.ndarray  # [..., C] MSX- of the resolved difference
    alarm: np.ndarray  # [...] the equal-reward alarm on the full difference
    uncertain: np.ndarray  # [...] as given (False where not)
    stated: np.ndarray  # [...] neither alarm nor uncertain
    preferred: np.ndarray  # [...] sum of the full difference > 0


def resolved(delta, unresolved=None) -> np.ndarray:
    """delta with the unresolved types set to zero."""
    delta = as_delta(delta)
    return delta if unresolved is None else np.where(unresolved, 0.0, delta)


def stated_masks(
    delta,
    *,
    scale=None,
    uncertain=None,
    unresolved=None,
    equal_reward_alarm: bool = True,
    boundary_rule: bool = True,
    rel_tol: float = ALARM_REL_TOL,
    boundary_tol: float = BOUNDARY_TOL,
    options: MSXOptions | None = None,
) -> StatedMasks:
    """MSX, alarm and the stated flag of many comparisons (module doc). Without uncertain and
    unresolved this is `msx_masks` with the alarm and boundary rule as given (`options`: all
    of them as one MSXOptions)."""
    delta = as_delta(delta)
    lead = delta.shape[:-1]
    opt = options_of(options, equal_reward_alarm, boundary_rule, rel_tol, boundary_tol)
    if opt.equal_reward_alarm:
        alarm = np.broadcast_to(alarm_from_delta(delta, scale, opt.alarm_rel_tol), lead)
    else:
        alarm = np.zeros(lead, bool)
    res = resolved(delta, unresolved)
    masks = opt.replace(equal_reward_alarm=False)
    with_rule = msx_masks(res, options=masks)
    without = msx_masks(res, options=masks.replace(boundary_rule=False))
    pick = alarm[..., None]  # the alarm suppresses the boundary rule, as in msx_masks
    unc = np.zeros(lead, bool) if uncertain is None else np.broadcast_to(uncertain, lead)
    return StatedMasks(
        plus=np.where(pick, without.plus, with_rule.plus),
        minus=np.where(pick, without.minus, with_rule.minus),
        alarm=np.array(alarm),
        uncertain=np.array(unc, bool),
        stated=~alarm & ~unc,
        preferred=np.sum(delta, axis=-1) > 0,
    )
