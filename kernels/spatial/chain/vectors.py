"""3-vectors and 3 x 3 matrices with their components on the LEADING axes and any batch
(states, chains) on the trailing ones: a vector is ``(3, *batch)``, a matrix
``(3, 3, *batch)`` (row, column), and a product is written out in components, so XLA
fuses it into elementwise loops that vectorise over the minor (chain) axis. Under
``vmap`` the readable per-item code of ``kernels.spatial`` puts the batch first instead,
and a batched ``dot`` or ``cross`` of 3-vectors then runs along an axis of length 3.

Arrays without a batch (a shape's constants, shared by every chain) broadcast once
lifted to the batch's rank (:func:`lift`).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def lift(x: Array, batch_ndim: int) -> Array:
    """``x`` with ``batch_ndim`` trailing axes of length 1 (to broadcast over a batch)."""
    x = jnp.asarray(x)
    return x.reshape(x.shape + (1,) * batch_ndim)


def dot(a: Array, b: Array) -> Array:
    """``a . b`` over the leading axis of two ``(3, ...)`` vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Array, b: Array) -> Array:
    """``a x b`` of two ``(3, ...)`` vectors."""
    return jnp.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def norm(a: Array) -> Array:
    """``|a|`` of a ``(3, ...)`` vector (or any leading length), with a zero rather than
    NaN derivative at the origin, as ``kernels.spatial.distance``'s."""
    sq = jnp.sum(a * a, axis=0)
    positive = sq > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def matvec(R: Array, v: Array) -> Array:
    """``R v`` for ``R`` (3, 3, ...) and ``v`` (3, ...)."""
    return jnp.stack([dot(R[i], v) for i in range(3)])


def rmatvec(R: Array, v: Array) -> Array:
    """``R^T v`` for ``R`` (3, 3, ...) and ``v`` (3, ...)."""
    return jnp.stack([R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2] for i in range(3)])


def matmul(A: Array, B: Array) -> Array:
    """``A B`` for ``A``, ``B`` (3, 3, ...)."""
    return jnp.stack(
        [
            jnp.stack([A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j] for j in range(3)])
            for i in range(3)
        ]
    )
