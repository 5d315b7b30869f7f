"""The unrolled small solves against NumPy's LU (an independent solver)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.spatial.contact import solve2
from kernels.spd_solve import block_diagonal_solve, cholesky_solve


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7, 18])
def test_cholesky_solve_matches_numpy_on_random_spd_matrices(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        A = rng.normal(size=(n, n + 2))
        M = A @ A.T + 1e-3 * np.eye(n)
        b = rng.normal(size=n)
        x = np.asarray(cholesky_solve(jnp.asarray(M), jnp.asarray(b)))
        expected = np.linalg.solve(M, b)
        assert np.allclose(x, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_cholesky_solve_stays_finite_on_a_singular_matrix():
    v = np.array([1.0, 2.0, -1.0])
    M = np.outer(v, v)  # rank one: the floored pivots keep the solution finite
    x = np.asarray(cholesky_solve(jnp.asarray(M), jnp.asarray(v)))
    assert np.all(np.isfinite(x))
    assert np.allclose(M @ x, v, atol=1e-6)  # v is in the range: still a solution


def test_cholesky_solve_under_vmap_and_in_float32():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(64, 6, 8))
    M = A @ np.swapaxes(A, 1, 2) + 1e-2 * np.eye(6)
    b = rng.normal(size=(64, 6))
    x = jax.vmap(cholesky_solve)(jnp.asarray(M, jnp.float32), jnp.asarray(b, jnp.float32))
    assert x.dtype == jnp.float32
    expected = np.linalg.solve(M, b[..., None])[..., 0]
    assert np.allclose(np.asarray(x), expected, rtol=2e-3, atol=2e-3)


def test_block_diagonal_solve_matches_the_dense_damped_system():
    """Rows of three 'robots' touching disjoint columns, as the IK's stacked Jacobian."""
    rng = np.random.default_rng(3)
    blocks = ((0, 1, 2, 3, 4, 5), (6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17), (18, 19))
    columns = (range(0, 6), range(6, 16), range(16, 19))
    A = np.zeros((20, 19))
    for rows, cols in zip(blocks, columns, strict=True):
        A[np.ix_(rows, list(cols))] = rng.normal(size=(len(rows), len(cols)))
    damping = rng.uniform(1e-3, 1e-1, 20)
    e = rng.normal(size=20)
    y = np.asarray(
        block_diagonal_solve(jnp.asarray(A), jnp.asarray(damping), jnp.asarray(e), blocks)
    )
    expected = np.linalg.solve(A @ A.T + np.diag(damping**2), e)
    assert np.allclose(y, expected, rtol=1e-8, atol=1e-10)


def test_solve2_matches_numpy():
    rng = np.random.default_rng(5)
    for _ in range(20):
        A = rng.normal(size=(2, 2)) + 2 * np.eye(2)
        b = rng.normal(size=2)
        x = np.asarray(solve2(jnp.asarray(A), jnp.asarray(b)))
        assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
