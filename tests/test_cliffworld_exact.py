"""Exact decomposed CliffWorld values against SPEC section 6 and the Bellman equations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.envs import cliffworld as cw
from xrlflight.envs import cliffworld_exact as ex

UP, DOWN, LEFT, RIGHT = range(4)
CLIFF, COIN, GOLD, MONSTER, TIME, TREASURE = range(6)
# Figure 3.9 as SPEC section 6 gives it, white cells only.
FIGURE_3_9 = {
    (0, 0): DOWN, (0, 1): RIGHT, (0, 2): RIGHT, (0, 3): RIGHT,
    (1, 0): DOWN, (1, 1): LEFT, (1, 2): DOWN, (1, 3): UP,
    (2, 0): DOWN,
    (3, 0): RIGHT, (3, 1): RIGHT, (3, 2): RIGHT, (3, 3): RIGHT, (3, 4): UP,
}


@pytest.fixture(scope="module")
def q1():
    return ex.exact_q(gamma=1.0)


@pytest.fixture(scope="module")
def q99():
    return ex.exact_q(gamma=0.99)


def components(**types) -> np.ndarray:
    out = np.zeros(6)
    for name, value in types.items():
        out[cw.REWARD_NAMES.index(name)] = value
    return out


@pytest.mark.parametrize("gamma", [0.99, 1.0])
def test_policy_is_figure_3_9(gamma):
    policy = ex.exact_policy(gamma)
    assert policy.shape == (4, 5)
    assert {cell: int(policy[cell]) for cell in cw.WHITE_CELLS} == FIGURE_3_9
    for r, c in set(np.ndindex(4, 5)) - set(cw.WHITE_CELLS):
        assert policy[r, c] == -1


def test_shape_and_nan_on_grey(q99):
    assert q99.shape == (4, 5, 4, 6)
    grey = np.array(cw.layout_arrays()[1])
    assert np.isnan(q99[grey]).all() and not np.isnan(q99[~grey]).any()


def test_undiscounted_worked_values_00(q1):
    np.testing.assert_allclose(q1[0, 0, DOWN], components(treasure=15, time=-14), atol=1e-9)
    np.testing.assert_allclose(q1[0, 0, RIGHT], components(coin=4, time=-6), atol=1e-9)
    # SPEC's "-2" for Up/Left is the immediate reward; the action value adds V(0,0) = +1.
    for action in (UP, LEFT):
        np.testing.assert_allclose(q1[0, 0, action], components(treasure=15, time=-16), atol=1e-9)
        assert q1[0, 0, action].sum() == pytest.approx(-1.0)


def test_undiscounted_worked_values_11(q1):
    np.testing.assert_allclose(q1[1, 1, LEFT], components(treasure=15, time=-14), atol=1e-9)
    np.testing.assert_allclose(
        q1[1, 1, RIGHT], components(cliff=-10, gold=10, time=-2), atol=1e-9
    )


def test_undiscounted_worked_values_12(q1):
    totals = q1[1, 2].sum(axis=-1)
    np.testing.assert_allclose(totals, [0.0, 0.0, -1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(q1[1, 2, UP], components(coin=4, time=-4), atol=1e-9)
    np.testing.assert_allclose(q1[1, 2, DOWN], components(cliff=-10, gold=10), atol=1e-9)
    np.testing.assert_allclose(q1[1, 2, LEFT], components(treasure=15, time=-16), atol=1e-9)
    np.testing.assert_allclose(q1[1, 2, RIGHT], components(coin=4, time=-4), atol=1e-9)


def test_discounted_12_down_is_strictly_best(q99):
    totals = q99[1, 2].sum(axis=-1)
    assert totals[DOWN] == pytest.approx(0.0, abs=1e-12)
    # Up and Right: -2 - 0.99 * 2 + 0.99^2 * 4 = -0.0596.
    assert totals[UP] == pytest.approx(-0.0596) and totals[RIGHT] == pytest.approx(-0.0596)
    assert totals[DOWN] - max(totals[UP], totals[RIGHT], totals[LEFT]) > 0.05


def test_discounted_values_00(q99):
    g = 0.99
    np.testing.assert_allclose(
        q99[0, 0, DOWN], components(treasure=15 * g**7, time=-2 * sum(g**k for k in range(7)))
    )
    np.testing.assert_allclose(
        q99[0, 0, RIGHT], components(coin=4 * g**3, time=-2 * (1 + g + g**2))
    )


def test_no_ties_when_discounted(q99):
    for cell in cw.WHITE_CELLS:
        totals = np.sort(q99[cell].sum(axis=-1))
        assert totals[-1] - totals[-2] > 0.05, cell


@settings(max_examples=15, deadline=None)
@given(st.floats(0.5, 1.0))
def test_bellman_equations_hold(gamma):
    """Sum over types is Q*; each type satisfies its policy-evaluation equation."""
    q = ex.exact_q(gamma).reshape(20, 4, 6)
    policy = ex.exact_policy(gamma).reshape(-1)
    next_index, reward, terminal = ex.transition_model()
    white = [cw.cell_to_index(*c) for c in cw.WHITE_CELLS]
    cont = np.where(terminal, 0.0, gamma)[..., None]
    q_next = np.nan_to_num(q[next_index, policy[next_index].clip(0)])  # terminal: masked
    np.testing.assert_allclose((reward + cont * q_next)[white], q[white], atol=1e-8)
    total = q.sum(axis=-1)
    best_next = np.where(terminal, 0.0, np.nan_to_num(total)[next_index].max(axis=-1))
    np.testing.assert_allclose((reward.sum(-1) + gamma * best_next)[white], total[white],
                               atol=1e-8)
    assert np.all(total[white, policy[white]] >= total[white].max(axis=-1) - 1e-9)


def test_transition_model_is_the_core():
    next_index, reward, terminal = ex.transition_model()
    s = cw.cell_to_index(1, 3)
    assert next_index[s, UP] == cw.cell_to_index(0, 3) and not terminal[s, UP]
    assert next_index[s, RIGHT] == cw.cell_to_index(1, 4) and terminal[s, RIGHT]
    np.testing.assert_array_equal(reward[s, RIGHT], components(monster=-20))
    np.testing.assert_array_equal(reward[s, UP], components(time=-2))
    corner = cw.cell_to_index(3, 0)
    assert next_index[corner, LEFT] == corner and next_index[corner, DOWN] == corner


def test_bad_gamma():
    with pytest.raises(ValueError):
        ex.exact_q(gamma=0.0)
    with pytest.raises(ValueError):
        ex.exact_policy(gamma=1.5)


def test_format_policy():
    text = ex.format_policy(ex.exact_policy())
    assert text.splitlines()[3] == "row 3: Right Right Right Right Up"
