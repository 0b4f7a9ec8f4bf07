"""Q-value bars and RDX: values, broadcasting, input checks."""

import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.explain import q_bars, rdx, rdx_all, totals

Q = np.array([[1.0, -2.0, 0.5], [0.0, 3.0, -1.0], [2.0, 2.0, 2.0]])  # [3 actions, 3 types]


def test_q_bars_values_and_totals():
    bars = q_bars(Q)
    np.testing.assert_array_equal(bars.values, Q)
    np.testing.assert_array_equal(bars.totals, [-0.5, 2.0, 6.0])
    assert bars.values is not Q  # a copy, never a view of the caller's array


def test_rdx_one_state():
    np.testing.assert_array_equal(rdx(Q, 1, 0), [-1.0, 5.0, -1.5])
    np.testing.assert_array_equal(rdx(Q, 0, 0), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(rdx(Q, 0, 1), -rdx(Q, 1, 0))


def test_rdx_batched_and_broadcast():
    q = np.stack([Q, 2 * Q])  # [2, 3, 3]
    np.testing.assert_array_equal(rdx(q, 1, 0), [[-1.0, 5.0, -1.5], [-2.0, 10.0, -3.0]])
    out = rdx(q, np.array([0, 2]), np.array([1, 1]))  # per-state indices
    np.testing.assert_array_equal(out[0], Q[0] - Q[1])
    np.testing.assert_array_equal(out[1], 2 * (Q[2] - Q[1]))
    # every ordered pair through broadcasting index arrays
    pairs = rdx(q[:, None, None], np.arange(3)[:, None], np.arange(3)[None, :])
    assert pairs.shape == (2, 3, 3, 3)
    np.testing.assert_array_equal(pairs, rdx_all(q))


def test_rdx_all_is_antisymmetric():
    allp = rdx_all(Q)
    np.testing.assert_array_equal(allp, -np.swapaxes(allp, 0, 1))
    np.testing.assert_array_equal(allp[2, 0], Q[2] - Q[0])


def test_accepts_jax_and_lists():
    np.testing.assert_array_equal(rdx(jnp.asarray(Q), 1, 0), rdx(Q, 1, 0))
    np.testing.assert_array_equal(rdx(Q.tolist(), np.int64(1), 0), rdx(Q, 1, 0))
    np.testing.assert_allclose(totals(jnp.asarray(Q)), [-0.5, 2.0, 6.0])


@pytest.mark.parametrize(("a1", "a2"), [(3, 0), (0, -1), (0, np.array([0, 5]))])
def test_bad_action_index_is_value_error(a1, a2):
    with pytest.raises(ValueError, match="out of range"):
        rdx(Q, a1, a2)


@pytest.mark.parametrize("bad", [1.0, True, np.array([0.5])])
def test_non_integer_action_is_type_error(bad):
    with pytest.raises(TypeError, match="integer"):
        rdx(Q, bad, 0)


@pytest.mark.parametrize(("value", "word"), [(np.nan, "NaN"), (np.inf, "inf"), (-np.inf, "inf")])
def test_non_finite_q_is_value_error(value, word):
    q = Q.copy()
    q[1, 2] = value
    for fn in (lambda: rdx(q, 0, 1), lambda: q_bars(q), lambda: totals(q)):
        with pytest.raises(ValueError, match=word):
            fn()


@pytest.mark.parametrize("shape", [(3,), (3, 0), (0, 3)])
def test_bad_shapes(shape):
    with pytest.raises(ValueError):
        rdx(np.zeros(shape), 0, 0)


def test_single_type():
    q = np.array([[2.0], [-1.0]])
    np.testing.assert_array_equal(rdx(q, 0, 1), [3.0])
    np.testing.assert_array_equal(q_bars(q).totals, [2.0, -1.0])
