"""A pure host function of one float32 array inside compiled code, at less cost than
`jax.pure_callback`.

`host_call(fn, x, width)` applies `fn` (numpy float32 [..., n] -> float32 [..., width], the
same function of every row, free of side effects that matter) to x [n]; under `vmap` the
batch goes to `fn` in one call ([..., n], as pure_callback's `vmap_method="broadcast_all"`).
pure_callback puts every operand on a device before it calls (about 80 us a call on one core,
as much as JSBSim's own share of one aircraft step) and the callee reads it back; here XLA's
host buffer reaches `fn` as it is. Where this JAX lacks the lowering used (checked once), it
is pure_callback.
"""

from __future__ import annotations

import inspect

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Primitive
from jax.interpreters import batching, mlir

_PRIMITIVE = Primitive("xrlflight_host_call")
FAST = "returns_token" in inspect.signature(mlir.emit_python_callback).parameters


def host_call(fn, x: jax.Array, width: int) -> jax.Array:
    """fn(x) computed on the host: float32 [..., width] (fn must be hashable: a function)."""
    x = jnp.asarray(x, jnp.float32)
    if not FAST:
        return jax.pure_callback(fn, jax.ShapeDtypeStruct((*x.shape[:-1], width), jnp.float32),
                                 x, vmap_method="broadcast_all")
    return _PRIMITIVE.bind(x, fn=fn, width=int(width))


def _impl(x, *, fn, width):
    return jnp.asarray(np.asarray(fn(np.asarray(x)), np.float32))


def _abstract(x, *, fn, width):
    return jax.core.ShapedArray((*x.shape[:-1], width), jnp.float32)


def _batch(args, dims, *, fn, width):
    (x,), (d,) = args, dims
    return _PRIMITIVE.bind(jnp.moveaxis(x, d, 0), fn=fn, width=width), 0


def _lower(ctx, x, *, fn, width):
    def call(a):
        return (np.asarray(fn(a), np.float32),)

    out, _, _ = mlir.emit_python_callback(ctx, call, None, [x], ctx.avals_in, ctx.avals_out,
                                          has_side_effect=False, returns_token=False)
    return out


_PRIMITIVE.def_impl(_impl)
_PRIMITIVE.def_abstract_eval(_abstract)
batching.primitive_batchers[_PRIMITIVE] = _batch
mlir.register_lowering(_PRIMITIVE, _lower, cacheable=False)
