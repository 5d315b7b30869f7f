"""Batched spatial force feasibility: the grasp matrix and inscribed friction pyramids.

MODEL.md §4 for spatial point contacts with friction. Contact ``i`` sits at ``p_i``
(m, from the object's COM, WORLD axes) with contact frame ``C_i`` (3x3, columns x, y, z
in world axes, z the object's outward normal). Its force on the object ``f_i =
(f_x, f_y, f_z)`` (N, contact frame, ``f_z <= 0`` pushes inward) contributes the world
wrench about the COM ``G_i f_i`` with ``G_i = [[C_i], [hat(p_i) C_i]]`` (6x3: force in
N, then moment in N m).

The annealer's feasibility check replaces the round cone by the inscribed 4-face
pyramid ``|f_x|, |f_y| <= -mu f_z / sqrt(2)``: a rolling or fixed contact's force is
``sum_j lam_j e_j`` over the pyramid's 4 edges ``e_j = (+-mu/sqrt2, +-mu/sqrt2, -1)``,
``lam >= 0``; a sliding contact's is on the cone along the agent's slip direction
``s_hat`` relative to the object (unit, contact-frame x, y), ``f_t = -mu f_z s_hat``,
i.e. ``lam (mu s_x, mu s_y, -1)`` (its 4 generators are equal copies, so every contact
has 4 weights and the layout does not depend on the modes). Each weight is the normal
force it carries (N). Equilibrium ``G f + w_ext = 0`` then reads ``W lam = -w_ext``
with ``W = G E`` (:func:`generator_matrix`), solved by
:func:`kernels.nnls.nnls_residual`. Divide the moment rows of ``W`` and of
``-w_ext`` by a lever arm (m, e.g. the largest contact distance from the COM;
:func:`moments_in_newtons`) first so the residual is in newtons.

One contact set per call (batch with ``vmap``); dtype-preserving. Modes are
``FIXED, ROLL, SLIDE`` of :mod:`kernels.modes`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from kernels.lie.se3 import hat
from kernels.modes import SLIDE

GENERATORS_PER_CONTACT = 4


def grasp_matrix(points: Array, frames: Array) -> Array:
    """(6, 3n) grasp matrix ``[G_1 ... G_n]``, ``G_i = [[C_i], [hat(p_i) C_i]]``.

    ``points`` (n, 3): contact points relative to the COM, m, world axes; ``frames``
    (n, 3, 3): contact frames (columns x, y, z in world axes).
    """
    moments = jax.vmap(lambda p, C: hat(p) @ C)(points, frames)  # (n, 3, 3)
    blocks = jnp.concatenate([frames, moments], axis=1)  # (n, 6, 3)
    return jnp.transpose(blocks, (1, 0, 2)).reshape(6, -1)


def pyramid_generators(mu: Array, mode: Array, slip: Array, holding_mu=None) -> Array:
    """(3, 4) columns spanning one contact's admissible forces (contact frame, per N of
    normal force).

    Rolling or fixed: the edges ``(+-mu/sqrt2, +-mu/sqrt2, -1)`` of the inscribed pyramid
    ``|f_x|, |f_y| <= -mu f_z / sqrt2`` (they lie on the exact cone). Sliding: four
    copies of ``(mu s_x, mu s_y, -1)``, ``slip = (s_x, s_y)`` the agent's unit slip
    direction relative to the object (MODEL.md §2.4). A sliding contact with a zero
    ``slip`` does not slip: it holds like a fixed one. ``holding_mu`` (default ``mu``)
    is the holding contacts' cone: ``(1 - target_margin) mu`` makes the force term ask
    for that friction margin (MODEL.md §4).
    """
    holding_mu = mu if holding_mu is None else holding_mu
    edge = holding_mu / jnp.sqrt(jnp.asarray(2.0, mu.dtype))
    signs_x = jnp.array([1.0, -1.0, -1.0, 1.0], mu.dtype)
    signs_y = jnp.array([1.0, 1.0, -1.0, -1.0], mu.dtype)
    sliding = (mode == SLIDE) & ((slip[0] != 0) | (slip[1] != 0))
    f_x = jnp.where(sliding, mu * slip[0], edge * signs_x)
    f_y = jnp.where(sliding, mu * slip[1], edge * signs_y)
    f_z = -jnp.ones_like(f_x)
    return jnp.stack([f_x, f_y, f_z])


def _all_generators(mu: Array, modes: Array, slips: Array, holding_mu=None) -> Array:
    """(n, 3, 4) generators of every contact."""
    holding_mu = mu if holding_mu is None else holding_mu
    return jax.vmap(pyramid_generators)(mu, modes, slips, holding_mu)


def generator_matrix(G: Array, mu: Array, modes: Array, slips: Array, holding_mu=None) -> Array:
    """(6, 4n) ``W = G E``: column ``4i + j`` is the wrench (N, N m) of contact i's
    generator j per unit weight. ``G`` (6, 3n), ``mu`` (n,), ``modes`` (n,), ``slips``
    (n, 2), ``holding_mu`` (n,) the holding contacts' cone (default ``mu``)."""
    E = _all_generators(mu, modes, slips, holding_mu)  # (n, 3, 4)
    blocks = G.reshape(6, -1, 3)  # (6, n, 3)
    return jnp.einsum("rik,ikj->rij", blocks, E).reshape(6, -1)


def forces_from_weights(
    mu: Array, modes: Array, slips: Array, lam: Array, holding_mu=None
) -> Array:
    """(n, 3) contact forces ``(f_x, f_y, f_z)`` (N, contact frames) from the generator
    weights ``lam`` (4n,), N (``holding_mu`` as in :func:`generator_matrix`)."""
    E = _all_generators(mu, modes, slips, holding_mu)
    return jnp.einsum("ikj,ij->ik", E, lam.reshape(-1, GENERATORS_PER_CONTACT))


def moments_in_newtons(rows: Array, lever: Array) -> Array:
    """``rows`` (6, ...) (a wrench, or ``W``) with its moment rows 3:6 divided by
    ``lever`` (m), so every row reads in newtons."""
    scale = jnp.concatenate([jnp.ones(3, rows.dtype), jnp.full(3, 1.0, rows.dtype) / lever])
    return rows * scale.reshape((6,) + (1,) * (rows.ndim - 1))
