"""Equal-reward alarm: the CliffWorld worked case, the rule's edges, the delta-only fallback."""

import numpy as np
import pytest
from explain_cliffworld import A, cliffworld_q_values
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from xrlflight.explain import comparison_scale, equal_reward_alarm, msx_masks, rdx
from xrlflight.explain.alarm import alarm_from_delta


def test_cliffworld_1_2_down_vs_right_and_up_raise_the_alarm():
    """State (1,2): Down totals 0 (cliff -10 + gold +10), Right and Up total -0.0596
    (coin 4 * 0.99^2 - 2 - 1.98). The literal "within 1 % of each other" cannot fire next to
    zero; measured against the vectors' size (mean of sum|Q_c| = (20 + 7.9) / 2) it does."""
    q = cliffworld_q_values((1, 2))
    np.testing.assert_allclose(q.sum(1)[[A["Down"], A["Right"]]], [0.0, -0.0596], atol=1e-12)
    assert equal_reward_alarm(q, A["Down"], A["Right"]) is True
    assert equal_reward_alarm(q, A["Down"], A["Up"]) is True
    assert equal_reward_alarm(q, A["Right"], A["Up"]) is True  # identical vectors
    # Left is worth -1.61 after discounting: a real difference.
    assert equal_reward_alarm(q, A["Down"], A["Left"]) is False
    np.testing.assert_allclose(comparison_scale(q, A["Down"], A["Right"]), (20 + 7.9004) / 2)


def test_threshold_is_strict_one_percent_of_mean_size():
    # sizes 10 and 10 -> scale 10, threshold 0.1
    q = np.array([[5.0, 5.0], [5.0, 4.95], [5.0, 4.85]])
    assert equal_reward_alarm(q, 0, 1) is True  # diff 0.05 < 0.1
    assert equal_reward_alarm(q, 0, 2) is False  # diff 0.15
    assert equal_reward_alarm(q, 0, 1, rel_tol=0.001) is False
    q = np.array([[4.0, 4.0], [4.0, 3.875]])  # diff 0.125, scale 7.9375 -> 0.079375: no alarm
    assert equal_reward_alarm(q, 0, 1) is False


def test_alarm_is_symmetric_and_vectorised():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 3, 4))
    q[::5, 1] = q[::5, 0] + 1e-4  # force some near-ties
    a = equal_reward_alarm(q, 0, 1)
    assert a.shape == (50,) and a.dtype == bool
    np.testing.assert_array_equal(a, equal_reward_alarm(q, 1, 0))
    assert a[::5].all()


def test_all_zero_and_identical_actions_raise_the_alarm():
    assert equal_reward_alarm(np.zeros((2, 3)), 0, 1) is True
    q = np.array([[1.0, -2.0], [3.0, 0.0]])
    assert equal_reward_alarm(q, 1, 1) is True


def test_bad_inputs():
    with pytest.raises(ValueError, match="NaN"):
        equal_reward_alarm(np.array([[np.nan, 0.0], [0.0, 0.0]]), 0, 1)
    with pytest.raises(ValueError, match="out of range"):
        equal_reward_alarm(np.zeros((2, 2)), 0, 2)
    with pytest.raises(ValueError, match="rel_tol"):
        equal_reward_alarm(np.zeros((2, 2)), 0, 1, rel_tol=-1)
    with pytest.raises(ValueError, match="scale"):
        msx_masks(np.ones(2), equal_reward_alarm=True, scale=-1.0)


grid = st.integers(-80, 80).map(lambda i: i / 8)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 6).flatmap(lambda c: arrays(np.float64, (2, c), elements=grid)))
def test_delta_only_fallback_never_alarms_more_than_q(q):
    """sum|Delta| / 2 <= (sum|Q1| + sum|Q2|) / 2, so the delta-only alarm implies the Q one."""
    delta = rdx(q, 0, 1)
    if alarm_from_delta(delta):
        assert equal_reward_alarm(q, 0, 1)
    # and with the Q-based scale passed in, delta gives exactly the Q-based alarm
    assert bool(alarm_from_delta(delta, comparison_scale(q, 0, 1))) == equal_reward_alarm(q, 0, 1)
