"""Energy of a spatial candidate motion (MODEL.md §7), from its rollout.

Hard residuals, summed over steps and agents (each in m, rad or N, times ``weights.hard``): the
inverse kinematics' fingertip miss (position, plus the orientation error times the tip radius: an
arc in m), joint steps beyond ``max_joint_step`` (``max_prismatic_step`` on prismatic joints: the
robots' ``max_step``), penetration below ``clearance`` of every body pair (links and fingertips
against obstacles and the object, bodies of different robots and one robot's non-adjacent links
against each other, the object against obstacles), a contact leaving the valid part of the surface
(the cylinder's lateral band), and force infeasibility: the NNLS residual of equilibrium over the
inscribed 4-face pyramids (``kernels.spatial.force_feasibility``), with torque rows divided by a
lever arm so it reads in N. Soft terms: sliding distance (rolling is preferred), the RVM's
step-to-step change, and joint-limit margin.

One candidate per call; ``vmap`` batches chains. dtype-preserving.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.energy_weights import violated_parts
from kernels.modes import SLIDE
from kernels.nnls import nnls_residual
from kernels.spatial import distance as sd
from kernels.spatial import force_feasibility as sff
from kernels.spatial import robots as kr
from kernels.spatial import rollout as spatial_rollout
from kernels.spatial import surfaces as ss
from kernels.spatial.distance import SEGMENT_SEEDS


def segment_minimum(field, a: Array, b: Array) -> Array:
    """The least value of ``field`` (a signed distance of a world point) on the segment
    ``a``-``b``: the best of :data:`SEGMENT_SEEDS` evenly spaced points, then
    :data:`GOLDEN_STEPS` golden-section steps in the bracket around it, each evaluating
    one new point (the other interior point is the previous step's); the least value
    seen. Exact (to the bracket's width) for a field that is unimodal along the segment
    (a convex obstacle or object); sampled points alone miss the closest approach of a
    link passing an edge by millimetres. ``SEGMENT_SEEDS + GOLDEN_STEPS + 2`` field
    evaluations."""
    t = jnp.linspace(0.0, 1.0, SEGMENT_SEEDS, dtype=a.dtype)
    values = jax.vmap(lambda ti: field(a + ti * (b - a)))(t)
    i = jnp.argmin(values)
    gap = 1.0 / (SEGMENT_SEEDS - 1)
    lo = jnp.clip(t[i] - gap, 0.0, 1.0)
    hi = jnp.clip(t[i] + gap, 0.0, 1.0)

    def at(x):
        return field(a + x * (b - a))

    return jnp.minimum(jnp.min(values), sd.golden_section_minimum(at, lo, hi))


class SpatialWeights(NamedTuple):
    """Energy weights and limits (traced: changing them does not recompile)."""

    hard: Array  # per m, rad or N of any hard residual
    sliding: Array  # per m slid
    smoothness: Array  # per (rad or m)^2 of step-to-step change of X
    joint_margin: Array  # per rad of joint-limit margin below ``joint_margin_threshold``
    joint_margin_threshold: Array  # rad
    weight_floor: Array  # N: floor on each pyramid weight (min normal force / 4)
    lever: Array  # m: torque rows of the force check are divided by it
    friction_margin: Array  # per N of NNLS residual in the holding contacts' shrunken cones
    violation: Array  # per hard part above its tolerance (kernels.energy_weights), energy units


def default_weights(min_normal_force=0.1, lever=0.05, dtype=jnp.float64):
    """The weights; the largest joint step per plan step is the robots' ``max_step``; no
    violation step (``annealer.violation_weight`` sets it)."""
    values = (1e3, 1.0, 10.0, 1.0, 0.1, min_normal_force / 4, lever, 0.1, 0.0)
    return SpatialWeights(*(jnp.asarray(v, dtype) for v in values))


class SpatialTerms(NamedTuple):
    """A candidate's energy and its parts (summed over steps and agents)."""

    energy: Array
    reach: Array  # m
    joint_step: Array  # rad beyond the limit
    penetration: Array  # m
    contact_band: Array  # m outside the valid surface band
    force: Array  # N, NNLS residual in the full friction pyramids (hard)
    sliding: Array  # m
    smoothness: Array
    joint_margin: Array  # rad
    friction_margin: Array  # N, NNLS residual in the holding contacts' shrunken pyramids
    lam: Array  # (K+1, 4n) pyramid weights at every step (to warm-start)


# ------------------------------------------------------------------------ distances


def obstacle_distance(obstacles: spatial_rollout.Obstacles, p: Array) -> Array:
    """Signed distance (m) of world point ``p`` to the nearest obstacle."""
    boxes = jax.vmap(sd.box_distance, in_axes=(0, 0, 0, None))(
        obstacles.box_center, obstacles.box_half, obstacles.box_R, p
    )
    spheres = jax.vmap(sd.sphere_distance, in_axes=(0, 0, None))(
        obstacles.sphere_center, obstacles.sphere_radius, p
    )
    d = jnp.minimum(jnp.min(boxes), jnp.min(spheres))
    for grid in obstacles.grids:
        d = jnp.minimum(d, sd.grid_distance(grid, p))
    return d


def object_distance(surface, half_length: Array, p_object: Array) -> Array:
    """Signed distance (m) of a point in the object frame to the solid object."""
    if isinstance(surface, ss.Sphere):
        return sd.object_sphere_distance(surface.radius, p_object)
    if isinstance(surface, ss.Ellipsoid):
        return sd.ellipsoid_distance(surface.semi_axes, p_object)
    if isinstance(surface, ss.Cylinder):
        return sd.cylinder_distance(surface.radius, half_length, p_object)
    raise TypeError(f"no distance for {type(surface).__name__}")


def object_clearance(obstacles: spatial_rollout.Obstacles, points: Array, T: Array) -> Array:
    """Signed distance (m) from the object at pose ``T`` (its surface ``points`` (P, 3),
    object frame) to the nearest obstacle: the least over the points."""
    R_O, p_O = spatial_rollout.object_frame(T)
    world = p_O + points @ R_O.T
    return jnp.min(jax.vmap(lambda p: obstacle_distance(obstacles, p))(world))


def object_obstacle_count(segment: spatial_rollout.SpatialSegment) -> int:
    """How many entries of :func:`body_distances` measure the object against the
    obstacles: one for a sphere (its centre's distance, less the radius), else one per
    surface point of ``segment.object_points``."""
    if isinstance(segment.surface, ss.Sphere):
        return 1
    return int(segment.object_points.shape[0])


def body_distances(segment: spatial_rollout.SpatialSegment, T: Array, q: Array):
    """Every body pair's signed distance at one step (object pose ``T``, joint vector
    ``q`` (J,)), as a flat vector (m), in the order: bodies to obstacles, bodies (not the
    fingertips) to the object, the object to obstacles (:func:`object_obstacle_count`
    entries), body pairs
    (``kernels.spatial.robots``: different robots, or one robot's non-adjacent links)."""
    robots = segment.robots
    layout = robots.layout
    R_O, p_O = spatial_rollout.object_frame(T)
    poses = kr.link_poses(robots, q)
    capsules = kr.bodies(robots, poses)  # (B, 2, 3)
    radius = robots.body_radius

    def to_obstacles(p):
        return obstacle_distance(segment.obstacles, p)

    def to_object(p):
        return object_distance(segment.surface, segment.half_length, R_O.T @ (p - p_O))

    def along(field, ends):
        return jax.vmap(lambda c: segment_minimum(field, c[0], c[1]))(ends)

    # The fingertip spheres are points (a == b): one query each, not a search.
    tips = set(layout.tip_bodies)
    links = [i for i in range(len(layout.body_links)) if i not in tips]
    to_obstacle = jnp.zeros_like(radius)
    if links:
        to_obstacle = to_obstacle.at[jnp.asarray(links)].set(
            along(to_obstacles, capsules[jnp.asarray(links)])
        )
    if tips:
        tip_index = jnp.asarray(sorted(tips))
        to_obstacle = to_obstacle.at[tip_index].set(jax.vmap(to_obstacles)(capsules[tip_index, 0]))
    bodies_obstacles = to_obstacle - radius
    on_object = jnp.asarray(layout.object_bodies)
    shortened = kr.bodies(robots, poses, against_object=True)[on_object]
    if isinstance(segment.surface, ss.Sphere):  # exact: the axis' distance to the centre
        to_ball = jax.vmap(lambda c: sd.point_segment_distance(p_O, c[0], c[1]))(shortened)
        bodies_object = to_ball - segment.surface.radius - radius[on_object]
        # A ball's distance to an obstacle is its centre's less the radius: exact for
        # boxes and spheres, the grid's own approximation for meshes.
        object_obstacles = (to_obstacles(p_O) - segment.surface.radius)[None]
    else:
        bodies_object = along(to_object, shortened) - radius[on_object]
        object_points = p_O + segment.object_points @ R_O.T
        object_obstacles = jax.vmap(to_obstacles)(object_points)
    parts = [bodies_obstacles, bodies_object, object_obstacles]
    if layout.body_pairs:
        i, j = (jnp.asarray(x) for x in zip(*layout.body_pairs, strict=True))
        pair = jax.vmap(sd.segment_segment_distance)(
            capsules[i, 0], capsules[i, 1], capsules[j, 0], capsules[j, 1]
        )
        parts.append(pair - radius[i] - radius[j])
    return jnp.concatenate(parts)


def contact_band_excess(segment, contacts) -> Array:
    """(n,) m by which contacts lie outside the cylinder's lateral band (0 otherwise)."""
    if not isinstance(segment.surface, ss.Cylinder):
        return jnp.zeros(contacts.u_o.shape[0], contacts.u_o.dtype)
    limit = segment.half_length - segment.robots.tip_radius
    return jax.nn.relu(jnp.abs(contacts.u_o[:, 1]) - limit)


# ------------------------------------------------------------------------ forces


def step_grasp(segment, contacts, T: Array) -> tuple[Array, Array]:
    """``(G (6, 3n), frames (n, 3, 3))`` at one step: contact points relative to the COM
    (the object frame's origin) and object contact frames, world axes."""
    points, frames = jax.vmap(lambda c: spatial_rollout.contact_in_world(segment.surface, c, T))(
        contacts
    )
    return sff.grasp_matrix(points - T[:3], frames), frames


def step_slips(contacts, X_step: Array, modes_step: Array) -> Array:
    """(n, 2) unit slip directions in ``C_o`` (zeros for non-sliding contacts)."""
    slip = jax.vmap(spatial_rollout.slip_in_object_frame)(contacts.psi, X_step)
    norm = jnp.linalg.norm(slip, axis=1, keepdims=True)
    unit = slip / jnp.maximum(norm, jnp.finfo(slip.dtype).tiny)
    return jnp.where((modes_step == SLIDE)[:, None], unit, 0.0)


def force_residuals(segment, rollout, X, modes, lam, weights, iterations: int):
    """``(residual (K+1,), margin residual (K+1,), lam (K+1, 4n))`` of the pyramid NNLS
    at every step: in the full pyramids (hard), then, from those weights, in the holding
    contacts' shrunken ones (``segment.holding_mu``: the margin the refinement aims at;
    soft). Step ``k`` uses the mode of the motion from ``k`` to ``k + 1``; the last step
    keeps the previous one's modes (inside a segment the motion goes on)."""
    modes_at = jnp.concatenate([modes, modes[:, -1:]], axis=1).T  # (K+1, n)
    X_at = jnp.swapaxes(jnp.concatenate([X, X[:, -1:]], axis=1), 0, 1)  # (K+1, n, 2)

    def one(contacts, T, X_step, modes_step, w, lam_step):
        G, _ = step_grasp(segment, contacts, T)
        slips = step_slips(contacts, X_step, modes_step)
        W = sff.moments_in_newtons(
            sff.generator_matrix(G, segment.mu, modes_step, slips), weights.lever
        )
        W_hold = sff.moments_in_newtons(
            sff.generator_matrix(G, segment.mu, modes_step, slips, segment.holding_mu),
            weights.lever,
        )
        b = sff.moments_in_newtons(-w, weights.lever)
        lam_step, residual = nnls_residual(W, b, lam_step, weights.weight_floor, iterations)
        _, margin = nnls_residual(W_hold, b, lam_step, weights.weight_floor, iterations)
        return lam_step, residual, margin

    lam_new, residual, margin = jax.vmap(one)(
        rollout.contacts, segment.poses, X_at, modes_at, segment.w_ext, lam
    )
    return residual, margin, lam_new


# ------------------------------------------------------------------------ energy


def candidate_energy(
    segment: spatial_rollout.SpatialSegment,
    contacts,
    q_start: Array,
    X: Array,
    modes: Array,
    lam: Array,
    weights: SpatialWeights,
    force_iterations: int = 30,
    ik_iterations: int = 6,
    distances=None,
) -> tuple[SpatialTerms, spatial_rollout.SpatialRollout]:
    """The energy of ``X`` (n, K, 2), ``modes`` (n, K) from ``contacts`` and ``q_start``
    (J,); ``lam`` (K+1, 4n) warm-starts the force checks. ``distances(segment, poses,
    q) -> (K+1, D)`` gives the rollout's body distances: by default
    :func:`body_distances` at every state; the planner passes the chain-minor
    ``kernels.spatial.chain.distances.rollout_distances``, equal to it to rounding and
    faster under ``vmap``."""
    r = spatial_rollout.rollout(segment, contacts, q_start, X, modes, ik_iterations)
    tip_r = segment.robots.tip_radius[None]
    reach = jnp.sum(r.position_error + tip_r * r.orientation_error)
    dq = jnp.abs(r.q[1:] - r.q[:-1])
    joint_step = jnp.sum(jax.nn.relu(dq - segment.robots.max_step))
    if distances is None:
        d = jax.vmap(lambda T, q: body_distances(segment, T, q))(segment.poses, r.q)
    else:
        d = distances(segment, segment.poses, r.q)
    penetration = jnp.sum(jax.nn.relu(segment.clearance - d))
    band = jnp.sum(jax.vmap(lambda c: contact_band_excess(segment, c))(r.contacts))
    residual, margin_residual, lam_new = force_residuals(
        segment, r, X, modes, lam, weights, force_iterations
    )
    force = jnp.sum(residual)
    friction_margin = jnp.sum(margin_residual)
    sliding = jnp.sum(jnp.where(modes == SLIDE, jnp.linalg.norm(X, axis=2), 0.0))
    smoothness = jnp.sum((X[:, 1:] - X[:, :-1]) ** 2)
    margin = jax.vmap(lambda qk: kr.joint_limit_margin(segment.robots, qk))(r.q)
    joint_margin = jnp.sum(jax.nn.relu(weights.joint_margin_threshold - margin))
    energy = (
        weights.hard * (reach + joint_step + penetration + band + force)
        + weights.sliding * sliding
        + weights.smoothness * smoothness
        + weights.joint_margin * joint_margin
        + weights.friction_margin * friction_margin
        + weights.violation
        * violated_parts(
            reach=reach,
            joint_limits=joint_step,
            penetration=penetration,
            contact_band=band,
            force=force,
        )
    )
    terms = SpatialTerms(
        energy,
        reach,
        joint_step,
        penetration,
        band,
        force,
        sliding,
        smoothness,
        joint_margin,
        friction_margin,
        lam_new,
    )
    return terms, r
