"""host_call: a pure host function of one float32 array in compiled code, one call per batch."""

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs.host_call import host_call

CALLS = []


def _fn(x):
    CALLS.append(x.shape)
    return np.concatenate([x.sum(-1, keepdims=True), 2 * x[..., :1]], axis=-1)


def test_eager_jit_and_vmap_give_the_function_of_each_row():
    x = jnp.arange(12.0, dtype=jnp.float32).reshape(3, 4)
    want = _fn(np.asarray(x))
    np.testing.assert_array_equal(host_call(_fn, x[0], 2), want[0])
    np.testing.assert_array_equal(jax.jit(lambda v: host_call(_fn, v, 2))(x[1]), want[1])
    CALLS.clear()
    got = jax.jit(jax.vmap(lambda v: host_call(_fn, v, 2)))(x)
    np.testing.assert_array_equal(got, want)
    assert CALLS == [(3, 4)]  # the batch in one call
    # batched along another axis, and vmapped twice: rows stay rows
    np.testing.assert_array_equal(
        jax.vmap(lambda v: host_call(_fn, v, 2), in_axes=1)(x.T), want)
    nested = jax.jit(jax.vmap(jax.vmap(lambda v: host_call(_fn, v, 2))))(
        jnp.stack([x, x + 1]))
    np.testing.assert_array_equal(nested[1], _fn(np.asarray(x + 1)))


def test_inside_a_scan_it_runs_once_per_step():
    CALLS.clear()

    def body(c, _):
        y = host_call(_fn, c, 2)
        return c + y[0], y[1]

    _, ys = jax.jit(lambda c: jax.lax.scan(body, c, None, length=5))(jnp.ones(3, jnp.float32))
    assert len(CALLS) == 5
    np.testing.assert_array_equal(ys, [2.0, 8.0, 32.0, 128.0, 512.0])  # c: 1, 4, 16, ...
