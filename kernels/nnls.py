"""Non-negative least squares with a floor, by FISTA with a fixed iteration count.

The force check of every world (MODEL.md §4): a contact's admissible forces are
non-negative combinations of its friction generators, so equilibrium reads
``W lam = b`` with ``lam >= floor``; the residual ``|W lam - b|`` at the last iterate is
the annealer's force-infeasibility term. Written for one system; ``vmap`` batches.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array


def nnls_residual(
    W: Array, b: Array, lam_start: Array, floor: Array, iterations: int
) -> tuple[Array, Array]:
    """``min |W lam - b|`` subject to ``lam >= floor`` by FISTA with a fixed iteration count.

    In the plane, a floor ``c`` on both weights of a rolling contact admits exactly the
    forces with ``|f_t| <= mu (-f_n - 2c)``: the cone shifted inward, so ``-f_n >= 2c``
    with a margin from the cone's edges; a sliding contact's two (equal) rays give
    ``-f_n >= 2c``.

    Returns ``(lam, residual)``: the last iterate (to warm-start the next call) and the
    residual norm at it. The step is ``1 / L`` with ``L = |W|_F^2``, an upper bound of the
    gradient's Lipschitz constant that needs no eigenvalue solve.
    """
    lipschitz = jnp.maximum(jnp.sum(W * W), jnp.finfo(W.dtype).tiny)
    step = 1.0 / lipschitz
    lam = jnp.maximum(lam_start, floor)

    def body(_, carry):
        lam, momentum_point, t = carry
        gradient = W.T @ (W @ momentum_point - b)
        lam_next = jnp.maximum(momentum_point - step * gradient, floor)
        t_next = 0.5 * (1.0 + jnp.sqrt(1.0 + 4.0 * t * t))
        momentum_point = lam_next + ((t - 1.0) / t_next) * (lam_next - lam)
        return lam_next, momentum_point, t_next

    one = jnp.ones((), W.dtype)
    lam, _, _ = jax.lax.fori_loop(0, iterations, body, (lam, lam, one))
    return lam, jnp.linalg.norm(W @ lam - b)
