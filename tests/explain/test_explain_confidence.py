"""Explanations within the agent's uncertainty against a brute-force definition.

stated_masks must equal: the alarm of the full difference, MSX of the difference with every
unresolved type set to zero (the boundary rule skipped under the alarm), and stated = neither
alarm nor uncertain. explain_comparison and drx_detail with the same inputs must agree with it.
Values on a grid of eighths keep every sum exact (as the MSX property tests do).
"""

from itertools import combinations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.explain import (
    drx_detail,
    equal_reward_alarm,
    explain_comparison,
    msx,
    stated_masks,
)

SETTINGS = settings(max_examples=150, deadline=None)
grid = st.integers(-48, 48).map(lambda i: i / 8)


@st.composite
def cases(draw):
    c = draw(st.integers(1, 5))
    delta = draw(st.lists(grid, min_size=c, max_size=c))
    unresolved = draw(st.lists(st.booleans(), min_size=c, max_size=c))
    uncertain = draw(st.booleans())
    scale = draw(st.integers(0, 400).map(lambda i: i / 8))
    return np.array(delta), np.array(unresolved), uncertain, scale


def smallest(values, target):
    for k in range(len(values) + 1):
        for m in combinations(range(len(values)), k):
            if sum(values[i] for i in m) > target:
                return k
    return None


@SETTINGS
@given(cases(), st.booleans(), st.booleans())
def test_stated_masks_is_msx_of_the_resolved_difference(case, alarm_on, rule_on):
    delta, unresolved, uncertain, scale = case
    m = stated_masks(delta[None], scale=np.array([scale]), uncertain=np.array([uncertain]),
                     unresolved=unresolved[None], equal_reward_alarm=alarm_on,
                     boundary_rule=rule_on)
    full_sum = float(np.sum(delta))
    alarm = alarm_on and (abs(full_sum) < 0.01 * scale or full_sum == 0)
    assert bool(m.alarm[0]) == alarm
    assert bool(m.stated[0]) == (not alarm and not uncertain)
    assert bool(m.preferred[0]) == (full_sum > 0)
    res = np.where(unresolved, 0.0, delta).tolist()
    plus, minus = msx(res, boundary_rule=rule_on and not alarm)
    assert set(np.flatnonzero(m.plus[0])) == set(plus)
    assert set(np.flatnonzero(m.minus[0])) == set(minus)
    # never a reason it cannot tell: an unresolved type is never named
    assert not np.any((m.plus[0] | m.minus[0]) & unresolved)
    # MSX+ of the resolved difference is a smallest set that outweighs its disadvantage
    d = sum(-x for x in res if x < 0)
    k = smallest(res, d)
    if k is not None and not (rule_on and not alarm):
        assert len(plus) == k


@SETTINGS
@given(cases())
def test_explain_comparison_agrees(case):
    delta, unresolved, uncertain, _ = case
    c = delta.size
    q = np.zeros((2, c))
    q[0] = delta - 10.0  # a1's values; a2's are -10 everywhere: RDX = delta
    q[1] = -10.0
    cmp = explain_comparison(q, 0, 1, unresolved=unresolved, uncertain=uncertain,
                             uncertainty=1.0)
    scale = 0.5 * (np.abs(q[0]).sum() + np.abs(q[1]).sum())
    m = stated_masks(delta[None], scale=np.array([scale]), uncertain=np.array([uncertain]),
                     unresolved=unresolved[None])
    assert set(cmp.plus) == set(np.flatnonzero(m.plus[0]))
    assert set(cmp.minus) == set(np.flatnonzero(m.minus[0]))
    assert cmp.alarm == bool(equal_reward_alarm(q, 0, 1)) == bool(m.alarm[0])
    assert cmp.uncertain == uncertain
    assert set(cmp.unresolved) == set(np.flatnonzero(unresolved))


def test_without_confidence_it_is_plain_msx():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(3, 3))
    a = explain_comparison(q, 0, 1)
    b = explain_comparison(q, 0, 1, unresolved=np.zeros(3, bool))
    assert (a.plus, a.minus, a.alarm) == (b.plus, b.minus, b.alarm)


def test_drx_counts_no_uncertain_comparison_and_no_unresolved_type():
    # two steps, three actions, two types; the plan is action 1 at both steps
    q = np.array([[[-5.0, -1.0], [-1.0, -1.0], [-3.0, -4.0]],
                  [[-6.0, -2.0], [-1.0, -1.0], [-1.5, -1.0]]])
    chosen = np.array([1, 1])
    plain = drx_detail(q, chosen=chosen, equal_reward_alarm=True)
    assert plain.counts.tolist() == [3, 1]  # MSX+ {type 0} three times, {type 1} once
    uncertain = np.zeros((2, 3), bool)
    uncertain[1, 0] = True
    unresolved = np.zeros((2, 3, 2), bool)
    unresolved[0, 2, 1] = True  # at step 0 vs action 2, type 1 is within the uncertainty
    r = drx_detail(q, chosen=chosen, equal_reward_alarm=True, uncertain=uncertain,
                   unresolved=unresolved)
    # step 0 vs 0: {0}; step 0 vs 2: type 1 unresolved -> {0}; step 1 vs 0: uncertain;
    # step 1 vs 2: delta (0.5, 0) -> {0}
    assert r.counts.tolist() == [3, 0]
    assert r.n_comparisons == 4
