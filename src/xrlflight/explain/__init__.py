"""Reward-decomposition explanations: Q-value bars, RDX, MSX, DRX and sentences.

All functions are pure and take decomposed Q-values of shape [..., actions, types] (numpy, jax
or lists; converted with ``np.asarray``). docs/explanations.md is the reference for every
definition, the two thesis modifications and the edge cases.
"""

from .alarm import ALARM_REL_TOL, comparison_scale, equal_reward_alarm
from .comparison import Comparison, explain_comparison
from .confidence import StatedMasks, resolved, stated_masks
from .drx import DRXResult, drx, drx_detail, greedy_actions
from .msx import (
    BOUNDARY_TOL,
    PAPER,
    THESIS,
    MSXDetail,
    MSXMasks,
    MSXOptions,
    msx,
    msx_detail,
    msx_masks,
)
from .rdx import QBars, q_bars, rdx, rdx_all, totals
from .sentences import comparison_sentence, format_signed, sentence

__all__ = [
    "ALARM_REL_TOL",
    "BOUNDARY_TOL",
    "PAPER",
    "THESIS",
    "Comparison",
    "DRXResult",
    "MSXDetail",
    "MSXMasks",
    "MSXOptions",
    "QBars",
    "StatedMasks",
    "comparison_scale",
    "comparison_sentence",
    "drx",
    "drx_detail",
    "equal_reward_alarm",
    "explain_comparison",
    "format_signed",
    "greedy_actions",
    "msx",
    "msx_detail",
    "msx_masks",
    "q_bars",
    "rdx",
    "rdx_all",
    "resolved",
    "sentence",
    "stated_masks",
    "totals",
]
