"""The annealer's energy of a planar candidate motion (MODEL.md §7).

A candidate is a relative velocity matrix ``X`` (n, K) with modes (n, K). Its rollout
(``kernels.planar_rollout``) gives the geometric residuals; force feasibility at every
step is the NNLS residual of ``kernels.force_feasibility``, warm-started from step to
step. The energy sums, over steps,

- hard residuals (weighted by ``hard``): fingertip reach error, joint-limit excess,
  penetration of every collision pair, force infeasibility;
- soft terms: sliding distance (rolling is preferred), smoothness of ``X`` across steps,
  and a clearance margin below which bodies are penalised.

A candidate is admissible when every hard residual is below its tolerance. Weights are
traced values, so a sweep over them does not recompile. One chain; ``vmap`` batches.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels import force_feasibility, planar_contact, planar_rollout, se2


class ForceModel(NamedTuple):
    """What the equilibrium at every step needs beyond the geometry."""

    mass: Array  # () kg
    com_object: Array  # (2,) centre of mass in the object frame, m
    gravity: Array  # (2,) in-plane gravity, m/s^2
    support_friction: Array  # () table friction coefficient mu_O (0: none)
    mean_distance: Array  # () limit-surface mean distance, m
    friction: Array  # (n,) agents' friction coefficients
    weight_floor: Array  # () floor on each generator weight, N (half the minimum normal force)
    lever: Array  # () torque-row scale, m (a typical contact distance from the COM)


class EnergyWeights(NamedTuple):
    """Energy weights (traced: changing them does not recompile)."""

    hard: Array  # weight of every hard residual (per m, rad or N)
    sliding: Array  # per m of sliding
    smoothness: Array  # per m^2 of step-to-step change of X
    clearance: Array  # per m of clearance missing below ``clearance_margin``
    clearance_margin: Array  # m


def default_weights(dtype=jnp.float32) -> EnergyWeights:
    """Weights that rank any hard violation far above any soft cost."""
    return EnergyWeights(*(jnp.asarray(v, dtype) for v in (1e3, 1.0, 1e2, 10.0, 0.005)))


class EnergyTerms(NamedTuple):
    """A candidate's energy and its parts (all summed over steps)."""

    energy: Array  # ()
    reach: Array  # () m
    joint_limits: Array  # () rad
    penetration: Array  # () m, all collision pairs
    force: Array  # () N, NNLS residual
    sliding: Array  # () m
    smoothness: Array  # () m^2
    weights_lambda: Array  # (K+1, 2n) NNLS weights at every step (to warm-start)


def external_wrenches(poses: Array, model: ForceModel) -> Array:
    """(K+1, 3) external wrench at each step: gravity plus the table's friction for the
    motion from that step to the next (the last step keeps the previous motion)."""
    R = jax.vmap(se2.rotation)(poses[:, 2])
    coms = poses[:, :2] + jnp.einsum("kij,j->ki", R, model.com_object)
    twists = jnp.concatenate([coms[1:] - coms[:-1], (poses[1:, 2] - poses[:-1, 2])[:, None]], 1)
    twists = jnp.concatenate([twists, twists[-1:]], axis=0)
    table = jax.vmap(
        lambda t: planar_contact.support_friction_wrench(
            t, model.mass, model.support_friction, model.mean_distance
        )
    )(twists)
    return planar_contact.gravity_wrench(model.mass, model.gravity)[None] + table


def candidate_energy(
    segment: planar_rollout.Segment,
    model: ForceModel,
    weights: EnergyWeights,
    contacts: planar_contact.ContactState,
    q_start: Array,
    X: Array,
    modes: Array,
    lambda_start: Array,
    force_iterations: int = 30,
) -> EnergyTerms:
    """Energy of ``X`` (n, K) and ``modes`` (n, K) from the given start state.

    ``lambda_start`` (2n,) warm-starts the first step's NNLS; each later step starts
    from the previous step's solution.
    """
    out = planar_rollout.rollout(segment, contacts, q_start, X, modes)
    n = X.shape[0]
    # Mode and slip of the motion from each step to the next (the last repeats).
    step_modes = jnp.concatenate([modes, modes[:, -1:]], axis=1).T  # (K+1, n)
    slips = jnp.sign(jnp.concatenate([X, X[:, -1:]], axis=1)).T
    w_ext = external_wrenches(out.poses, model)
    scale = jnp.stack([jnp.ones_like(model.lever), jnp.ones_like(model.lever), 1.0 / model.lever])

    def frame(T, u):
        return jax.vmap(lambda ui: planar_contact.contact_frame(T, segment.shape, ui))(u)

    def step_force(lam, inputs):
        T, u, mode, slip, w = inputs
        points, normals, _ = frame(T, u)
        com = T[:2] + se2.rotation(T[2]) @ model.com_object
        G = planar_contact.grasp_matrix(points - com, normals) * scale[:, None]
        W = force_feasibility.generator_matrix(G, model.friction, mode, slip)
        floor = jnp.full((2 * n,), model.weight_floor)
        lam, residual = force_feasibility.nnls_residual(W, -w * scale, lam, floor, force_iterations)
        return lam, (lam, residual)

    _, (lambdas, force_residual) = jax.lax.scan(
        step_force, lambda_start, (out.poses, out.contacts.u, step_modes, slips, w_ext)
    )
    relu = jax.nn.relu
    penetration = (
        jnp.sum(relu(-out.object_clearance))
        + jnp.sum(relu(-out.obstacle_clearance))
        + 0.5 * jnp.sum(relu(-out.agent_clearance))  # each pair counted twice
        + jnp.sum(relu(-out.object_obstacle_clearance))
    )
    margin_shortfall = (
        jnp.sum(relu(weights.clearance_margin - out.object_clearance))
        + jnp.sum(relu(weights.clearance_margin - out.obstacle_clearance))
        + 0.5 * jnp.sum(relu(weights.clearance_margin - out.agent_clearance))
    )
    reach = jnp.sum(out.reach_error)
    joint_limits = jnp.sum(out.joint_limit_excess)
    force = jnp.sum(force_residual)
    sliding = jnp.sum(jnp.where(modes == planar_contact.SLIDE, jnp.abs(X), 0.0))
    smoothness = jnp.sum(jnp.diff(X, axis=1) ** 2)
    energy = (
        weights.hard * (reach + joint_limits + penetration + force)
        + weights.sliding * sliding
        + weights.smoothness * smoothness
        + weights.clearance * margin_shortfall
    )
    return EnergyTerms(
        energy, reach, joint_limits, penetration, force, sliding, smoothness, lambdas
    )


def annealer_energy(segment, model, weights, contacts, q_start, force_iterations: int = 30):
    """The annealer's energy function ``(X, modes, lambda) -> (energy, lambda)`` of one
    segment: :func:`candidate_energy` closed over everything but the candidate, returning
    the first step's NNLS weights to warm-start the next proposal."""

    def energy(X, modes, lam):
        terms = candidate_energy(
            segment, model, weights, contacts, q_start, X, modes, lam, force_iterations
        )
        return terms.energy, terms.weights_lambda[0]

    return energy
