"""The MSX options as one frozen record: the same sets as the separate flags, checked fields."""

import dataclasses

import numpy as np
import pytest

from xrlflight.explain import (
    PAPER,
    THESIS,
    MSXOptions,
    drx_detail,
    explain_comparison,
    msx,
    msx_masks,
    stated_masks,
)
from xrlflight.reports.explain_report import ExplainOptions

DELTA = np.array([[3.0, -2.9, 0.5], [1.0, -0.99, 0.0], [0.2, 0.1, -0.25]])
Q = np.array([[[1.0, -2.0, 0.3], [0.0, 0.9, -0.2], [0.5, 0.5, 0.5]]] * 4)


@pytest.mark.parametrize("alarm", [False, True])
@pytest.mark.parametrize("rule", [False, True])
def test_the_record_gives_what_the_flags_give(alarm, rule):
    opt = MSXOptions(equal_reward_alarm=alarm, boundary_rule=rule, alarm_rel_tol=0.05,
                     boundary_tol=0.1)
    flags = dict(equal_reward_alarm=alarm, boundary_rule=rule, rel_tol=0.05, boundary_tol=0.1)
    for d in DELTA:
        assert msx(d, options=opt) == msx(d, **flags)
    for a, b in zip(msx_masks(DELTA, options=opt), msx_masks(DELTA, **flags), strict=True):
        np.testing.assert_array_equal(a, b)
    unc = np.array([True, False, False])
    for a, b in zip(stated_masks(DELTA, uncertain=unc, options=opt),
                    stated_masks(DELTA, uncertain=unc, **flags), strict=True):
        np.testing.assert_array_equal(a, b)
    assert explain_comparison(Q[0], 0, 1, options=opt) == explain_comparison(Q[0], 0, 1, **flags)
    np.testing.assert_array_equal(drx_detail(Q, options=opt).counts,
                                  drx_detail(Q, **flags).counts)


def test_the_record_is_frozen_checked_and_names_its_field():
    assert PAPER == MSXOptions() and not PAPER.equal_reward_alarm and not PAPER.boundary_rule
    assert THESIS.equal_reward_alarm and THESIS.boundary_rule
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER.boundary_rule = True
    with pytest.raises(ValueError, match="boundary_tol must be finite and >= 0"):
        MSXOptions(boundary_tol=-0.1)
    with pytest.raises(ValueError, match="alarm_rel_tol must be finite"):
        MSXOptions(alarm_rel_tol=float("nan"))
    with pytest.raises(TypeError, match="options must be MSXOptions"):
        msx(DELTA[0], options={"boundary_rule": True})


def test_the_reports_options_are_the_record_with_the_thesis_defaults():
    opts = ExplainOptions()
    assert isinstance(opts, MSXOptions) and opts.to_dict() == THESIS.to_dict()
    assert opts.to_dict() == {"equal_reward_alarm": True, "boundary_rule": True,
                              "alarm_rel_tol": 0.01, "boundary_tol": 0.03}
    assert opts.compare(Q[0], 0, 2) == explain_comparison(Q[0], 0, 2, options=THESIS)
