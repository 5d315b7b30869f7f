"""Small symmetric positive definite solves, unrolled: ``M x = b`` by Cholesky.

``jnp.linalg.solve`` on a batch of small matrices (under ``vmap``) calls LAPACK's LU
once per matrix; for the damped least squares of the inverse kinematics (a 6 x 6 block
per robot, 18 x 18 at most for a hand) that call costs more than the kinematics around
it. Written out for a static size, the factorisation is a few hundred scalar operations
that ``vmap`` turns into elementwise operations over the batch: measured 20x faster than
the LU call for three 6 x 6 blocks (float64, 2 cores, 1024 items).

Pivots are floored at ``eps * M_ii + tiny`` so that a matrix that is singular up to
rounding (a robot at a singular configuration with little damping) gives a large but
finite solution rather than NaN; for a well-conditioned SPD matrix the floor never
applies and the result equals LU's to rounding.

One matrix per call (batch with ``vmap``); dtype-preserving.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def cholesky_solve(M: Array, b: Array) -> Array:
    """``x`` (n,) with ``M x = b`` for a symmetric positive definite ``M`` (n, n) of a
    static size (only its lower triangle is read)."""
    n = M.shape[-1]
    finfo = jnp.finfo(M.dtype)
    L = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = M[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            if i == j:
                L[i][i] = jnp.sqrt(jnp.maximum(s, finfo.eps * M[i, i] + finfo.tiny))
            else:
                L[i][j] = s / L[j][j]
    y = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s / L[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return jnp.stack(x)


def block_diagonal_solve(
    A: Array, damping: Array, e: Array, blocks: tuple[tuple[int, ...], ...]
) -> Array:
    """``y`` (m,) with ``(A A^T + diag(damping^2)) y = e`` where ``A A^T`` is block
    diagonal over ``blocks`` (static row-index tuples that partition ``range(m)``): rows
    of different blocks of ``A`` (m, c) have disjoint supports, so each block is solved
    alone. ``damping`` (m,), ``e`` (m,)."""
    y = jnp.zeros_like(e)
    for rows in blocks:
        index = jnp.asarray(rows)
        A_r = A[index]
        M = A_r @ A_r.T + jnp.diag(damping[index] ** 2)
        y = y.at[index].set(cholesky_solve(M, e[index]))
    return y
