"""DRX (Algorithm 2): hand-worked counts, alarm handling, edges, and a per-step reference loop."""

import numpy as np
import pytest
from explain_cliffworld import cliffworld_q_values
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from xrlflight.explain import (
    comparison_scale,
    drx,
    drx_detail,
    equal_reward_alarm,
    greedy_actions,
    msx,
    rdx,
    totals,
)


def drx_loop(q, *, equal_reward_alarm_on=False, boundary_rule=False):
    """Algorithm 2 written out step by step with the scalar functions."""
    counts = np.zeros(q.shape[-1], dtype=np.int64)
    for t in range(q.shape[0]):
        best = int(np.argmax(totals(q[t])))
        for k in range(q.shape[1]):
            if k == best:
                continue
            if equal_reward_alarm_on and equal_reward_alarm(q[t], best, k):
                continue
            plus, _ = msx(rdx(q[t], best, k), boundary_rule=boundary_rule,
                          equal_reward_alarm=equal_reward_alarm_on,
                          scale=comparison_scale(q[t], best, k))  # fmt: skip
            for c in plus:
                counts[c] += 1
    return counts


def test_hand_worked_segment():
    q = np.array(
        [
            # step 0: a* = 0 (total 3). vs 1: Delta (2, -1) -> {0}; vs 2: Delta (1, 1) -> {0}
            [[2.0, 1.0], [0.0, 2.0], [1.0, 0.0]],
            # step 1: a* = 2 (total 4). vs 0: Delta (-1, 4) -> {1}; vs 1: Delta (3, 0) -> {0}
            [[4.0, -1.0], [0.0, 3.0], [3.0, 1.0]],
        ]
    )
    np.testing.assert_array_equal(greedy_actions(q), [0, 2])
    r = drx_detail(q)
    np.testing.assert_array_equal(r.counts, [3, 1])
    np.testing.assert_array_equal(drx(q), [3, 1])
    assert r.counts.dtype == np.int64
    assert (r.n_steps, r.n_comparisons, r.n_alarms, r.n_empty) == (2, 4, 0, 0)
    np.testing.assert_allclose(r.shares, [0.75, 0.25])


def test_alarm_comparisons_add_nothing_but_count_as_comparisons():
    q = np.array([[[5.0, 5.0], [9.0, 0.95]], [[5.0, 5.0], [0.0, 0.0]]])
    # step 0: totals 10 and 9.95, a* = 0, Delta (-4, 4.05) -> {1}, but a near-tie (alarm);
    # step 1: Delta (5, 5), d = 0 -> {0}
    off = drx_detail(q)
    np.testing.assert_array_equal(off.counts, [1, 1])
    on = drx_detail(q, equal_reward_alarm=True)
    np.testing.assert_array_equal(on.counts, [1, 0])
    assert (on.n_comparisons, on.n_alarms, on.n_empty) == (2, 1, 1)
    np.testing.assert_allclose(on.shares, [0.5, 0.0])


def test_greedy_ties_pick_the_lowest_action_and_explain_nothing():
    q = np.array([[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]])  # actions 0 and 1 tie
    assert greedy_actions(q)[0] == 0
    r = drx_detail(q)
    np.testing.assert_array_equal(r.counts, [1, 0])  # vs 2: {0}; vs 1: not preferred
    assert r.n_empty == 1


def test_cliffworld_alarm_in_state_1_2():
    q = np.stack([cliffworld_q_values(c) for c in [(0, 2), (1, 2)]])
    r = drx_detail(q, equal_reward_alarm=True, boundary_rule=True)
    assert r.n_alarms == 2  # (1,2): Down vs Up and Down vs Right
    assert r.n_comparisons == 6


@pytest.mark.parametrize("shape", [(0, 3, 2), (4, 1, 2)])
def test_no_comparisons(shape):
    r = drx_detail(np.zeros(shape))
    np.testing.assert_array_equal(r.counts, [0, 0])
    np.testing.assert_array_equal(r.shares, [0.0, 0.0])
    assert r.n_comparisons == 0
    assert r.to_dict()["counts"] == [0, 0]


def test_bad_input():
    with pytest.raises(ValueError, match=r"\[steps, actions, types\]"):
        drx(np.zeros((2, 2, 2, 2)))
    with pytest.raises(ValueError, match="at least 3"):
        drx(np.zeros((2, 2)))
    bad = np.zeros((2, 2, 2))
    bad[1, 1, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        drx(bad)


def test_to_dict_is_plain():
    d = drx_detail(np.ones((3, 2, 2))).to_dict()
    assert isinstance(d["counts"][0], int) and isinstance(d["shares"][0], float)


grid = st.integers(-24, 24).map(lambda i: i / 8)
segments = st.tuples(st.integers(0, 6), st.integers(1, 4), st.integers(1, 4)).flatmap(
    lambda s: arrays(np.float64, s, elements=grid)
)


@settings(max_examples=200, deadline=None)
@given(segments, st.booleans(), st.booleans())
def test_vectorised_drx_equals_reference_loop(q, alarm, boundary):
    r = drx_detail(q, equal_reward_alarm=alarm, boundary_rule=boundary)
    ref = drx_loop(q, equal_reward_alarm_on=alarm, boundary_rule=boundary)
    np.testing.assert_array_equal(r.counts, ref)
    assert r.n_comparisons == q.shape[0] * (q.shape[1] - 1)
