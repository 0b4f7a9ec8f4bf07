"""MSX against a brute-force definition over all subsets, and vectorised == scalar.

Values are drawn on a grid of multiples of 1/8 (|x| <= 6), so every sum of up to six of them is
exact in float64 and the strict inequalities of the definition are never blurred by rounding.
The vectorised-vs-scalar checks also run on arbitrary floats: both sum in the same order, so
they must agree bit for bit there too.
"""

from itertools import combinations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from xrlflight.explain import msx, msx_detail, msx_masks

SETTINGS = settings(max_examples=200, deadline=None)

grid_value = st.one_of(st.integers(-48, 48), st.sampled_from([0, 0, 8, -8, 16, -16])).map(
    lambda i: i / 8
)
grid_delta = st.lists(grid_value, min_size=1, max_size=6)


def smallest_set_size(values, target):
    """min |M| over all subsets M of the types with sum_{c in M} values_c > target, or None."""
    n = len(values)
    for k in range(n + 1):
        for m in combinations(range(n), k):
            if sum(values[i] for i in m) > target:
                return k
    return None


@SETTINGS
@given(grid_delta)
def test_msx_plus_is_a_smallest_sufficient_set(delta):
    plus, minus = msx(delta)
    d = sum(-x for x in delta if x < 0)
    k = smallest_set_size(delta, d)
    if k is None:  # nothing outweighs the disadvantage: a1 not preferred
        assert sum(delta) <= 0
        assert plus == () and minus == ()
        return
    assert sum(delta) > 0
    assert len(plus) == k
    assert sum(delta[i] for i in plus) > d
    assert all(delta[i] > 0 for i in plus)
    # greedy order: descending, ties by lower index; nothing left out is larger
    keys = [(-delta[i], i) for i in plus]
    assert keys == sorted(keys)
    rest = [i for i in range(len(delta)) if i not in plus and delta[i] > 0]
    assert all((-delta[j], j) > keys[-1] for j in rest)


@SETTINGS
@given(grid_delta)
def test_msx_minus_is_a_smallest_set_beating_v(delta):
    plus, minus = msx(delta)
    if not plus:
        return
    v = sum(delta[i] for i in plus) - min(delta[i] for i in plus)
    neg_delta = [-x for x in delta]
    k = smallest_set_size(neg_delta, v)
    negatives = sorted((i for i, x in enumerate(delta) if x < 0), key=lambda i: (delta[i], i))
    if k is None:  # only when v equals the disadvantage exactly
        assert sum(-x for x in delta if x < 0) == v
        assert minus == tuple(negatives)
        return
    assert len(minus) == k
    assert sum(-delta[i] for i in minus) > v
    assert minus == tuple(negatives[:k])


@SETTINGS
@given(grid_delta)
def test_boundary_rule_adds_at_most_the_next_reason(delta):
    plus, minus = msx(delta)
    plus_b, minus_b = msx(delta, boundary_rule=True)
    assert minus_b == minus
    assert plus_b[: len(plus)] == plus
    positives = sorted((i for i, x in enumerate(delta) if x > 0), key=lambda i: (-delta[i], i))
    plus_sum = sum(delta[i] for i in plus)
    minus_sum = sum(-delta[i] for i in minus)
    should_add = (
        bool(plus) and len(positives) > len(plus) and (plus_sum - minus_sum < 0.03 * plus_sum)
    )
    assert plus_b == ((*plus, positives[len(plus)]) if should_add else plus)


@SETTINGS
@given(grid_delta, st.floats(0, 20, allow_subnormal=False))
def test_alarm_only_suppresses_the_boundary_rule(delta, scale):
    r = msx_detail(delta, equal_reward_alarm=True, boundary_rule=True, scale=scale)
    paper = msx(delta)
    with_rule = msx(delta, boundary_rule=True)
    assert r.alarm == (abs(sum(delta)) < 0.01 * scale or sum(delta) == 0)
    assert (r.plus, r.minus) == (paper if r.alarm else with_rule)


def _check_batch(batch, flags, scale):
    masks = msx_masks(batch, scale=scale, **flags)
    for row in range(batch.shape[0]):
        s = None if scale is None else float(scale[row])
        r = msx_detail(batch[row], scale=s, **flags)
        assert set(np.flatnonzero(masks.plus[row])) == set(r.plus)
        assert set(np.flatnonzero(masks.minus[row])) == set(r.minus)
        assert bool(masks.alarm[row]) == r.alarm
        assert bool(masks.preferred[row]) == r.preferred
        added = np.flatnonzero(masks.boundary_added[row])
        assert list(added) == ([] if r.boundary_added is None else [r.boundary_added])


flags_st = st.fixed_dictionaries(
    {"equal_reward_alarm": st.booleans(), "boundary_rule": st.booleans()}
)


def _batches(elements):
    return st.tuples(st.integers(1, 8), st.integers(1, 6)).flatmap(
        lambda shape: arrays(np.float64, shape, elements=elements)
    )


@SETTINGS
@given(_batches(grid_value), flags_st, st.booleans(), st.data())
def test_vectorised_equals_scalar_on_grid(batch, flags, with_scale, data):
    scale = None
    if with_scale:
        scale = data.draw(arrays(np.float64, batch.shape[0], elements=st.floats(0, 30)))
    _check_batch(batch, flags, scale)


@SETTINGS
@given(
    _batches(st.floats(-100, 100, allow_nan=False, allow_subnormal=False)),
    flags_st,
)
def test_vectorised_equals_scalar_on_floats(batch, flags):
    _check_batch(batch, flags, None)


@SETTINGS
@given(_batches(grid_value))
def test_masks_broadcast_over_leading_axes(batch):
    stacked = np.stack([batch, -batch])  # [2, n, C]
    m = msx_masks(stacked, boundary_rule=True)
    for i in range(2):
        mi = msx_masks(stacked[i], boundary_rule=True)
        np.testing.assert_array_equal(m.plus[i], mi.plus)
        np.testing.assert_array_equal(m.minus[i], mi.minus)
