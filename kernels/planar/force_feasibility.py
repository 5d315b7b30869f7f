"""Batched force feasibility: non-negative least squares over friction generators.

MODEL.md §4: each contact's admissible forces are non-negative combinations of its
friction generators (planar: the two cone edges, exact; sliding: the one boundary ray
along the slip). Equilibrium then reads ``W lambda = -w_ext`` with ``lambda >= floor``,
where ``W = G E`` stacks the grasp matrix times the generators and the floor keeps
normal forces away from zero. The residual ``|W lambda - b|`` of a fixed number of
accelerated projected-gradient steps (FISTA, ``kernels.nnls.nnls_residual``),
warm-started from the chain's previous ``lambda``, is the annealer's force-infeasibility
term.

Written for one contact set; ``vmap`` batches chains and steps. The torque row should be
divided by a lever arm (m) so both rows of the residual are in newtons.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from kernels.planar import contact as planar_contact


def generator_matrix(
    G: Array, mu: Array, modes: Array, slip_signs: Array, holding_mu=None
) -> Array:
    """(3, 2n) ``W = G E``: column ``2i + j`` is the wrench of contact i's generator j
    (per unit weight). ``G`` is the (3, 2n) planar grasp matrix; ``holding_mu`` (n,)
    the holding contacts' cone (default ``mu``; :func:`planar_contact.friction_generators`)."""
    holding_mu = mu if holding_mu is None else holding_mu
    E = jax.vmap(planar_contact.friction_generators)(mu, modes, slip_signs, holding_mu)
    blocks = G.reshape(3, -1, 2)  # (3, n, 2): columns t, n per contact
    return jnp.einsum("rik,ikj->rij", blocks, E).reshape(3, -1)


def forces_from_weights(
    mu: Array, modes: Array, slip_signs: Array, lam: Array, holding_mu=None
) -> Array:
    """(n, 2) contact forces ``(f_t, f_n)`` from generator weights ``lam`` (2n,)
    (``holding_mu`` as in :func:`generator_matrix`)."""
    holding_mu = mu if holding_mu is None else holding_mu
    E = jax.vmap(planar_contact.friction_generators)(mu, modes, slip_signs, holding_mu)
    return jnp.einsum("ikj,ij->ik", E, lam.reshape(-1, 2))
