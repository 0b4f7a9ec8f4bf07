"""MSX: the thesis's worked CliffWorld cases and every edge case of the definition."""

import numpy as np
import pytest
from explain_cliffworld import A, T, cliffworld_q_values

from xrlflight.explain import comparison_scale, msx, msx_detail, msx_masks, rdx


def _masks_as_sets(delta, **kw):
    m = msx_masks(np.asarray(delta, dtype=float)[None], **kw)
    return set(np.flatnonzero(m.plus[0])), set(np.flatnonzero(m.minus[0]))


# --- worked cases -------------------------------------------------------------------------


def test_cliffworld_0_2_right_vs_down_boundary_rule():
    """State (0,2), Right vs Down. Exact discounted values: Right = coin 4 * 0.99, time -2;
    Down = cliff -9.9, gold +9.9, time -2 (time Delta is 0, as in the thesis's figure 3.15).
    The trained agent overestimates the cliff slightly (thesis 3.2.4): Down's cliff estimate is
    -9.95 and its gold estimate +9.86. Then the cliff alone outweighs the disadvantage (gold),
    the paper's MSX+ is {cliff}, and the boundary rule (9.95 - 9.86 < 3 % of 9.95) adds coin."""
    q = cliffworld_q_values((0, 2))
    q[A["Down"], T["cliff"]] = -9.95
    q[A["Down"], T["gold"]] = 9.86
    delta = rdx(q, A["Right"], A["Down"])
    assert delta[T["time"]] == 0.0
    assert msx(delta) == ((T["cliff"],), (T["gold"],))
    scale = comparison_scale(q, A["Right"], A["Down"])
    plus, minus = msx(delta, equal_reward_alarm=True, boundary_rule=True, scale=scale)
    assert plus == (T["cliff"], T["coin"])
    assert minus == (T["gold"],)
    assert msx_detail(delta, boundary_rule=True).boundary_added == T["coin"]


def test_cliffworld_0_2_exact_values_need_coin_anyway():
    """With the exact values cliff (+9.9) only ties gold (-9.9), so the strict inequality
    already needs the coin: the boundary rule has nothing left to add."""
    delta = rdx(cliffworld_q_values((0, 2)), A["Right"], A["Down"])
    assert msx(delta) == ((T["cliff"], T["coin"]), (T["gold"],))
    assert msx(delta, boundary_rule=True) == ((T["cliff"], T["coin"]), (T["gold"],))


def test_cliffworld_0_0_down_vs_right():
    """State (0,0): the treasure alone justifies Down; time is the critical disadvantage."""
    delta = rdx(cliffworld_q_values((0, 0)), A["Down"], A["Right"])
    assert msx(delta, boundary_rule=True) == ((T["treasure"],), (T["time"],))


def test_alarm_keeps_the_papers_sets():
    """State (1,2), Down vs Right raises the alarm: the sets are still the paper's."""
    q = cliffworld_q_values((1, 2))
    delta = rdx(q, A["Down"], A["Right"])
    scale = comparison_scale(q, A["Down"], A["Right"])
    paper = msx(delta)
    assert paper == ((T["gold"], T["time"]), (T["cliff"], T["coin"]))
    assert msx(delta, equal_reward_alarm=True, boundary_rule=True, scale=scale) == paper
    r = msx_detail(delta, equal_reward_alarm=True, scale=scale)
    assert r.alarm and r.preferred


def test_alarm_blocks_the_boundary_rule():
    delta = [10.0, 0.05, -9.96]  # sum 0.09 < 1 % of 10.005; 10 - 9.96 < 3 % of 10
    assert msx(delta, boundary_rule=True) == ((0, 1), (2,))
    assert msx(delta, equal_reward_alarm=True, boundary_rule=True) == ((0,), (2,))
    m = msx_masks(np.array([delta]), equal_reward_alarm=True, boundary_rule=True)
    assert m.alarm[0] and not m.boundary_added.any()


# --- edge cases ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("delta", "plus", "minus"),
    [
        ([2.0, 2.0, -1.0], (0,), (2,)),  # tie among reasons for: lower index first
        ([1.0, 1.0, -1.5], (0, 1), (2,)),  # both tied reasons needed
        ([1.0, -2.0, -2.0, 5.0], (3,), (1,)),  # tie among reasons against: lower index first
        ([0.0, 3.0, 0.0, -1.0], (1,), (3,)),  # zeros are neither for nor against
        ([1.0, 3.0, 2.0], (1,), ()),  # no negative component: d = 0, MSX- empty
        ([3.0, 2.0, -3.0], (0, 1), (2,)),  # v == d: no set exceeds v, MSX- = all negatives
        ([1.0, -1.0], (), ()),  # sum Delta = 0: not preferred
        ([1.0, -2.0, 0.5], (), ()),  # sum Delta < 0: not preferred
        ([-1.0, -2.0], (), ()),
        ([2.0], (0,), ()),  # single type
        ([-2.0], (), ()),
        ([0.0], (), ()),
        ([0.0, 0.0, 0.0], (), ()),  # all zeros
        ([5.0, 4.0, -6.0, -1.0], (0, 1), (2,)),  # d 7, v 5 -> -6 alone
        ([5.0, 4.0, 3.0, -4.0, -2.0, -1.0], (0, 1), (3, 4)),  # d 7, v 5 -> 4 + 2
    ],
)
def test_edge_cases(delta, plus, minus):
    assert msx(delta) == (plus, minus)
    assert _masks_as_sets(delta) == (set(plus), set(minus))


def test_not_preferred_details():
    r = msx_detail([1.0, -2.0, 0.5])
    assert not r.preferred and r.plus == () and r.minus == ()
    assert r.disadvantage == 2.0 and r.just_insufficient == 0.0
    m = msx_masks(np.array([[1.0, -2.0, 0.5]]), boundary_rule=True)
    assert not m.preferred[0] and not m.plus.any() and not m.minus.any()


def test_all_zero_raises_the_alarm_from_delta_alone():
    assert msx_detail([0.0, 0.0], equal_reward_alarm=True).alarm
    assert not msx_detail([0.0, 0.0]).alarm  # flag off: never raised


def test_boundary_rule_edges():
    # 3 - 2.95 < 0.09 but no positive type left (zeros do not count)
    assert msx([3.0, 0.0, -2.95], boundary_rule=True) == ((0,), (2,))
    # strict: 3 % exactly is not "less than 3 %" (values chosen exact in binary)
    assert msx([4.0, 1.0, -3.875], boundary_rule=True, boundary_tol=0.03125) == ((0,), (2,))
    assert msx([4.0, 1.0, -3.9], boundary_rule=True, boundary_tol=0.03125) == ((0, 1), (2,))
    # it adds one type only, the next largest, and leaves MSX- as it was
    assert msx([10.0, 0.1, 0.2, -9.9], boundary_rule=True) == ((0, 2), (3,))
    # no MSX-: sum|MSX-| = 0, never within 3 %
    assert msx([1.0, 0.5], boundary_rule=True) == ((0,), ())


def test_alarm_scale_fallback():
    delta = [1.0, -0.995]  # |sum| 0.005 < 0.01 * (1.995 / 2)
    assert msx_detail(delta, equal_reward_alarm=True).alarm
    assert not msx_detail(delta, equal_reward_alarm=True, scale=0.1).alarm
    assert msx(delta, equal_reward_alarm=True, boundary_rule=True) == ((0,), (1,))
    assert msx(delta, boundary_rule=True) == ((0,), (1,))  # nothing left to add either way


@pytest.mark.parametrize(("value", "word"), [(np.nan, "NaN"), (np.inf, "inf")])
def test_non_finite_delta(value, word):
    with pytest.raises(ValueError, match=word):
        msx([1.0, value])
    with pytest.raises(ValueError, match=word):
        msx_masks(np.array([[1.0, value]]))


def test_bad_delta_shapes_and_options():
    with pytest.raises(ValueError, match="at least one reward type"):
        msx([])
    with pytest.raises(ValueError, match=r"shape \[types\]"):
        msx([[1.0, 2.0]])
    with pytest.raises(ValueError, match="at least 1 dimension"):
        msx(1.0)
    with pytest.raises(ValueError, match="boundary_tol"):
        msx([1.0], boundary_tol=float("nan"))


def test_masks_shapes_and_boundary_added():
    delta = np.zeros((4, 5, 3))
    delta[..., 0] = 3.0
    delta[..., 1] = 1.0
    delta[..., 2] = -2.95
    m = msx_masks(delta, boundary_rule=True)
    assert m.plus.shape == m.minus.shape == m.boundary_added.shape == (4, 5, 3)
    assert m.alarm.shape == m.preferred.shape == (4, 5)
    assert m.plus[..., :2].all() and m.boundary_added[..., 1].all()
    assert m.boundary_added.sum() == 20
