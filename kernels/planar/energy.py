"""The annealer's energy of a planar candidate motion (MODEL.md §7).

A candidate is a relative velocity matrix ``X`` (n, K) with modes (n, K). Its rollout
(``kernels.planar.rollout``) gives the geometric residuals; force feasibility at every
step is the NNLS residual of ``kernels.planar.force_feasibility``, warm-started from step to
step. The energy sums, over steps,

- hard residuals (weighted by ``hard``): fingertip reach error, joint-limit excess,
  joint continuity (a joint turning more than ``joint_step`` per step, a fingertip turn
  the joints realise only modulo 2 pi, a roll of more than half a fingertip turn per
  step), penetration of every collision pair, force infeasibility;
- soft terms: sliding distance (rolling is preferred), smoothness of ``X`` across steps,
  a clearance margin below which bodies are penalised, a joint-limit margin below which
  joints are penalised, and at the segment's end a grasp-quality term: the NNLS residuals
  of resisting six disturbance wrenches (plus and minus ``disturbance`` newtons along
  x, y and the lever-scaled torque) on top of the external wrench, so the next segment
  starts from a grasp that can take a push. (The friction margin is the NNLS floor.)

The planar boundary is a closed curve, so a contact cannot leave the valid surface; that
hard term exists only in space.

A candidate is admissible when every hard residual is below its tolerance. Weights are
traced values, so a sweep over them does not recompile. One chain; ``vmap`` batches.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.energy_weights import EnergyParts, EnergyWeights, weighted_energy
from kernels.lie import se2
from kernels.modes import SLIDE
from kernels.nnls import nnls_residual
from kernels.planar import contact as planar_contact
from kernels.planar import force_feasibility
from kernels.planar import rollout as planar_rollout


class ForceModel(NamedTuple):
    """What the equilibrium at every step needs beyond the geometry."""

    mass: Array  # () kg
    com_object: Array  # (2,) centre of mass in the object frame, m
    gravity: Array  # (2,) in-plane gravity, m/s^2
    support_friction: Array  # () table friction coefficient mu_O (0: none)
    mean_distance: Array  # () limit-surface mean distance, m
    mu: Array  # (n,) agents' friction coefficients
    holding_mu: Array  # (n,) (1 - forces.target_margin) mu: the margin term's cones
    weight_floor: Array  # () floor on each generator weight, N (half the minimum normal force)
    lever: Array  # () torque-row scale, m (a typical contact distance from the COM)


def disturbance_targets(b: Array, disturbance: Array) -> Array:
    """(6, 3) NNLS targets: ``b`` plus and minus ``disturbance`` along each of its three
    (lever-scaled) axes."""
    eye = jnp.eye(3, dtype=b.dtype)
    return b[None] + disturbance * jnp.concatenate([eye, -eye])


class EnergyTerms(NamedTuple):
    """A candidate's energy and its parts (all summed over steps)."""

    energy: Array  # ()
    reach: Array  # () m
    joint_limits: Array  # () rad: limits, joint steps, lost fingertip turns, rolls > pi r_f
    penetration: Array  # () m, all collision pairs
    force: Array  # () N, NNLS residual in the full friction cones
    sliding: Array  # () m
    smoothness: Array  # () m^2
    clearance_shortfall: Array  # () m below the clearance margin
    joint_margin_shortfall: Array  # () rad below the joint-limit margin threshold
    quality: Array  # () N, end-of-segment disturbance residuals
    friction_margin: Array  # () N, NNLS residual in the holding contacts' shrunken cones
    weights_lambda: Array  # (K+1, 2n) NNLS weights at every step (to warm-start)


def external_wrenches(poses: Array, model: ForceModel, last_at_rest: bool = False) -> Array:
    """(K+1, 3) external wrench at each step: gravity plus the table's friction for the
    motion from that step to the next. The last step keeps the previous motion (inside a
    segment), or with ``last_at_rest`` is at rest, gravity only (a plan's goal)."""
    R = jax.vmap(se2.rotation)(poses[:, 2])
    coms = poses[:, :2] + jnp.einsum("kij,j->ki", R, model.com_object)
    twists = jnp.concatenate([coms[1:] - coms[:-1], (poses[1:, 2] - poses[:-1, 2])[:, None]], 1)
    last = jnp.zeros((1, 3), poses.dtype) if last_at_rest else twists[-1:]
    twists = jnp.concatenate([twists, last], axis=0)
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

    ``lambda_start`` warm-starts the NNLS: (K+1, 2n) gives every step its own start (a
    chain's weights for its current candidate); (2n,) starts the first step, and each
    later step starts from the previous step's solution.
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

    per_step_start = lambda_start.ndim == 2

    def step_force(lam, inputs):
        T, u, mode, slip, w, lam_given = inputs
        if per_step_start:
            lam = lam_given
        points, normals, _ = frame(T, u)
        com = T[:2] + se2.rotation(T[2]) @ model.com_object
        G = planar_contact.grasp_matrix(points - com, normals) * scale[:, None]
        floor = jnp.full((2 * n,), model.weight_floor)
        # Hard: equilibrium within the full cones. Soft: within the holding contacts'
        # shrunken cones (the margin the refinement aims at), from the hard weights.
        W = force_feasibility.generator_matrix(G, model.mu, mode, slip)
        lam, residual = nnls_residual(W, -w * scale, lam, floor, force_iterations)
        W_hold = force_feasibility.generator_matrix(G, model.mu, mode, slip, model.holding_mu)
        _, margin = nnls_residual(W_hold, -w * scale, lam, floor, force_iterations)
        return lam, (lam, residual, margin)

    starts = lambda_start if per_step_start else jnp.zeros((X.shape[1] + 1, 2 * n), X.dtype)
    _, (lambdas, force_residual, margin_residual) = jax.lax.scan(
        step_force,
        lambda_start[0] if per_step_start else lambda_start,
        (out.poses, out.contacts.u, step_modes, slips, w_ext, starts),
    )
    # End-of-segment grasp quality: resist six disturbances from the last step's weights.
    T_end = out.poses[-1]
    points, normals, _ = frame(T_end, out.contacts.u[-1])
    com_end = T_end[:2] + se2.rotation(T_end[2]) @ model.com_object
    G_end = planar_contact.grasp_matrix(points - com_end, normals) * scale[:, None]
    W_end = force_feasibility.generator_matrix(
        G_end, model.mu, step_modes[-1], slips[-1], model.holding_mu
    )
    floor = jnp.full((2 * n,), model.weight_floor)
    targets = disturbance_targets(-w_ext[-1] * scale, weights.disturbance)
    _, disturbed = jax.vmap(
        lambda b: nnls_residual(W_end, b, lambdas[-1], floor, force_iterations)
    )(targets)
    quality = jnp.sum(disturbed)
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
    # Joint limits, and continuity: a joint turning more than ``joint_step`` in one step
    # (each agent's worst joint per step, like the limits) would be a jump, not a motion.
    # The joint step alone misses a fingertip turn beyond pi that the IK realises modulo
    # 2 pi (short way round, small dq): the lost whole turns and any roll beyond half a
    # fingertip turn per step count here too (``planar_rollout.fingertip_turn_residuals``).
    step_excess = jnp.max(relu(jnp.abs(jnp.diff(out.q, axis=0)) - weights.joint_step), axis=2)
    lost_turns, roll_excess = planar_rollout.fingertip_turn_residuals(
        out.tip_poses, out.q, X, modes, segment.arms.tip_radius
    )
    joint_limits = (
        jnp.sum(out.joint_limit_excess)
        + jnp.sum(step_excess)
        + jnp.sum(lost_turns)
        + jnp.sum(roll_excess)
    )
    limits = segment.arms.joint_limits  # (n, L, 2)
    margins = jnp.minimum(out.q - limits[None, :, :, 0], limits[None, :, :, 1] - out.q)
    joint_margin = jnp.sum(relu(weights.joint_margin_threshold - jnp.min(margins, axis=2)))
    parts = EnergyParts(
        reach=jnp.sum(out.reach_error),
        joint_limits=joint_limits,
        penetration=penetration,
        force=jnp.sum(force_residual),
        sliding=jnp.sum(jnp.where(modes == SLIDE, jnp.abs(X), 0.0)),
        smoothness=jnp.sum(jnp.diff(X, axis=1) ** 2),
        clearance_shortfall=margin_shortfall,
        joint_margin_shortfall=joint_margin,
        quality=quality,
        friction_margin=jnp.sum(margin_residual),
    )
    return EnergyTerms(weighted_energy(weights, parts), *parts, lambdas)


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
