"""Every body pair's signed distance at every state of many rollouts at once, with the
states on trailing axes: the chain-minor form of ``kernels.spatial.energy.body_distances``
(its definition and its test: the same searches and formulas, in the same order, so
the two agree to rounding).

:func:`rollout_distances` is what the annealing energy calls: one rollout's distances,
``(K+1, D)``; under ``vmap`` over chains its batching rule moves the chains to the last
axis and evaluates every chain's states together (``jax.custom_batching``).

Shapes: vectors ``(3, *batch)`` (``kernels.spatial.chain.vectors``), a body axis after
the components where there is one; signed distances in m (positive apart).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.custom_batching import custom_vmap

from kernels.lie import se3
from kernels.spatial import surfaces as ss
from kernels.spatial.chain import forward_kinematics as fk
from kernels.spatial.chain import vectors as v
from kernels.spatial.distance import SEGMENT_SEEDS, golden_section_minimum

# --------------------------------------------------------------------- point fields


def box_distance(center: Array, half: Array, R: Array, p: Array) -> Array:
    """``kernels.spatial.distance.box_distance`` of points ``p`` (3, *shape) to one box
    (``center`` (3,), ``half`` (3,), ``R`` (3, 3), shared)."""
    nb = p.ndim - 1
    q = v.rmatvec(v.lift(R, nb), p - v.lift(center, nb))
    excess = jnp.abs(q) - v.lift(half, nb)
    outside = v.norm(jnp.maximum(excess, 0.0))
    inside = jnp.minimum(jnp.max(excess, axis=0), 0.0)
    return outside + inside


def grid_distance(grid, p: Array) -> Array:
    """``kernels.spatial.distance.grid_distance`` of points ``p`` (3, *shape)."""
    nb = p.ndim - 1
    q = v.rmatvec(v.lift(grid.R, nb), p - v.lift(grid.t, nb))
    shape = grid.values.shape
    top = jnp.asarray([s - 1 for s in shape], q.dtype)
    upper = grid.origin + grid.spacing * top
    clamped = jnp.clip(q, v.lift(grid.origin, nb), v.lift(upper, nb))
    cell = (clamped - v.lift(grid.origin, nb)) / grid.spacing
    lower = jnp.stack(
        [jnp.clip(jnp.floor(cell[a]).astype(jnp.int32), 0, shape[a] - 2) for a in range(3)]
    )
    fraction = cell - lower.astype(cell.dtype)
    s = jnp.zeros_like(fraction[0])
    for corner in range(8):
        offset = ((corner >> 2) & 1, (corner >> 1) & 1, corner & 1)
        weight = 1.0
        for a in range(3):
            weight = weight * (fraction[a] if offset[a] else 1.0 - fraction[a])
        value = grid.values[lower[0] + offset[0], lower[1] + offset[1], lower[2] + offset[2]]
        s = s + weight * value
    outside = q - clamped
    e_sq = v.dot(outside, outside) + jnp.maximum(s, 0.0) ** 2
    positive = e_sq > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, e_sq, 1.0)), 0.0) + jnp.minimum(s, 0.0)


def obstacle_distance(obstacles, p: Array) -> Array:
    """``kernels.spatial.energy.obstacle_distance``: the nearest obstacle's signed
    distance of points ``p`` (3, *shape)."""
    nb = p.ndim - 1
    d = None
    for m in range(obstacles.box_center.shape[0]):
        box = box_distance(obstacles.box_center[m], obstacles.box_half[m], obstacles.box_R[m], p)
        d = box if d is None else jnp.minimum(d, box)
    for m in range(obstacles.sphere_center.shape[0]):
        ball = v.norm(p - v.lift(obstacles.sphere_center[m], nb)) - obstacles.sphere_radius[m]
        d = ball if d is None else jnp.minimum(d, ball)
    for grid in obstacles.grids:
        d = jnp.minimum(d, grid_distance(grid, p))
    return d


def object_distance(surface, half_length: Array, p: Array) -> Array:
    """``kernels.spatial.energy.object_distance`` of points ``p`` (3, *shape) in the
    object frame."""
    if isinstance(surface, (ss.Sphere, ss.Ellipsoid)):
        axes = (
            jnp.stack([surface.radius] * 3) if isinstance(surface, ss.Sphere) else surface.semi_axes
        )
        scaled = p / v.lift(axes, p.ndim - 1)
        k0 = v.norm(scaled)
        k1 = v.norm(scaled / v.lift(axes, p.ndim - 1))
        positive = k1 > 0.0
        d = k0 * (k0 - 1.0) / jnp.where(positive, k1, 1.0)
        return jnp.where(positive, d, -jnp.min(axes))
    if isinstance(surface, ss.Cylinder):
        radial = v.norm(p[:2]) - surface.radius
        axial = jnp.abs(p[2]) - half_length
        excess = jnp.stack([radial, axial])
        return v.norm(jnp.maximum(excess, 0.0)) + jnp.minimum(jnp.max(excess, axis=0), 0.0)
    raise TypeError(f"no distance for {type(surface).__name__}")


# ---------------------------------------------------------------------- segments


def segment_parameter(p: Array, a: Array, b: Array) -> Array:
    """``kernels.spatial.distance._segment_parameter`` on ``(3, *shape)`` points."""
    ab = b - a
    length_sq = v.dot(ab, ab)
    nonzero = length_sq > 0.0
    lam = v.dot(p - a, ab) / jnp.where(nonzero, length_sq, 1.0)
    return jnp.where(nonzero, jnp.clip(lam, 0.0, 1.0), 0.0)


def point_segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance (m) from ``p`` to segment ``a``-``b``, each ``(3, *shape)``."""
    return v.norm(p - (a + segment_parameter(p, a, b) * (b - a)))


def segment_segment_distance(a0: Array, a1: Array, b0: Array, b1: Array) -> Array:
    """``kernels.spatial.distance.segment_segment_distance`` on ``(3, *shape)`` ends."""
    da, db, r = a1 - a0, b1 - b0, a0 - b0
    aa, bb, ab = v.dot(da, da), v.dot(db, db), v.dot(da, db)
    ar, br = v.dot(da, r), v.dot(db, r)
    det = aa * bb - ab * ab
    well_posed = det > 1e-12 * jnp.maximum(aa * bb, jnp.finfo(det.dtype).tiny)
    s = jnp.where(well_posed, (ab * br - bb * ar) / jnp.where(well_posed, det, 1.0), 0.0)
    s = jnp.clip(s, 0.0, 1.0)
    t = segment_parameter(a0 + s * da, b0, b1)
    s = segment_parameter(b0 + t * db, a0, a1)
    interior = v.norm(a0 + s * da - (b0 + t * db))
    ends = jnp.minimum(
        jnp.minimum(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
        jnp.minimum(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)),
    )
    return jnp.minimum(ends, interior)


def segment_minimum(field, a: Array, b: Array) -> Array:
    """``kernels.spatial.energy.segment_minimum`` for segments ``a``-``b`` (3, *shape):
    the same seeds and golden-section steps, every segment at once; ``field`` maps points
    ``(3, *s)`` to values ``(*s)``."""
    nb = a.ndim - 1
    t = jnp.linspace(0.0, 1.0, SEGMENT_SEEDS, dtype=a.dtype)
    seeds = a[:, None] + v.lift(t, nb)[None] * (b - a)[:, None]  # (3, S, *shape)
    values = field(seeds)  # (S, *shape)
    i = jnp.argmin(values, axis=0)
    gap = 1.0 / (SEGMENT_SEEDS - 1)
    best_t = i.astype(a.dtype) * gap
    lo = jnp.clip(best_t - gap, 0.0, 1.0)
    hi = jnp.clip(best_t + gap, 0.0, 1.0)

    def at(x):
        return field(a + x[None] * (b - a))

    return jnp.minimum(jnp.min(values, axis=0), golden_section_minimum(at, lo, hi))


# ------------------------------------------------------------------------- bodies


def body_distances(segment, T: Array, q: Array) -> Array:
    """``(D, *batch)``: :func:`kernels.spatial.energy.body_distances` (the same entries in
    the same order) at object poses ``T`` (7, *batch) (broadcast against the states: a
    pose shared by every chain may have length-1 chain axes) and joint values ``q``
    (J, *batch)."""
    robots = segment.robots
    layout = robots.layout
    batch = jnp.broadcast_shapes(T.shape[1:], q.shape[1:])
    nb = len(batch)
    frames = fk.link_frames(layout.structure, robots.arrays, q)
    R, p = fk.stacked_frames(frames, layout.body_links, batch)  # (3, 3, B, *b), (3, B, *b)

    def ends(b_local: Array) -> Array:  # (B, 3) link-frame points -> (3, B, *batch)
        return v.matvec(R, v.lift(b_local.T, nb)) + p

    a_world, b_world = ends(robots.body_a), ends(robots.body_b)
    radius = v.lift(robots.body_radius, nb)  # (B, 1...)
    R_O = se3.quat_to_matrix(T[3:])  # (3, 3, *batch_T)
    p_O = T[:3]

    def to_obstacles(points):
        return obstacle_distance(segment.obstacles, points)

    def to_object(points):  # (3, ..., *batch) world points
        extra = points.ndim - p_O.ndim  # the axes between the components and the batch
        R = R_O.reshape(R_O.shape[:2] + (1,) * extra + R_O.shape[2:])
        local = v.rmatvec(R, points - p_O.reshape(p_O.shape[:1] + (1,) * extra + p_O.shape[1:]))
        return object_distance(segment.surface, segment.half_length, local)

    tips = sorted(set(layout.tip_bodies))
    links = [i for i in range(len(layout.body_links)) if i not in tips]
    parts, order = [], []
    if links:
        index = jnp.asarray(links)
        parts.append(segment_minimum(to_obstacles, a_world[:, index], b_world[:, index]))
        order += links
    if tips:
        parts.append(to_obstacles(a_world[:, jnp.asarray(tips)]))
        order += tips
    to_obstacle = jnp.concatenate(parts, axis=0)[np.argsort(order)]  # body order (static)
    bodies_obstacles = to_obstacle - radius

    on_object = jnp.asarray(layout.object_bodies)
    a_obj = a_world[:, on_object]
    b_obj = ends(robots.body_object_b)[:, on_object]
    if isinstance(segment.surface, ss.Sphere):
        centre = jnp.broadcast_to(p_O[:, None], a_obj.shape)
        to_ball = point_segment_distance(centre, a_obj, b_obj)
        bodies_object = to_ball - segment.surface.radius - radius[on_object]
        object_obstacles = (to_obstacles(p_O) - segment.surface.radius)[None]
    else:
        bodies_object = segment_minimum(to_object, a_obj, b_obj) - radius[on_object]
        nbT = T.ndim - 1
        points = v.matvec(R_O[:, :, None], v.lift(segment.object_points.T, nbT)) + p_O[:, None]
        object_obstacles = to_obstacles(points)  # (P, *batch_T)
    object_obstacles = jnp.broadcast_to(object_obstacles, object_obstacles.shape[:1] + batch)
    out = [bodies_obstacles, bodies_object, object_obstacles]
    if layout.body_pairs:
        i, j = (jnp.asarray(x) for x in zip(*layout.body_pairs, strict=True))
        pair = segment_segment_distance(a_world[:, i], b_world[:, i], a_world[:, j], b_world[:, j])
        out.append(pair - radius[i] - radius[j])
    return jnp.concatenate(out, axis=0)


# --------------------------------------------------------------- the energy's entry


@custom_vmap
def rollout_distances(segment, poses: Array, q: Array) -> Array:
    """``(K+1, D)``: :func:`body_distances` at each state of one rollout (object poses
    ``poses`` (K+1, 7), joints ``q`` (K+1, J)), as
    ``vmap(kernels.spatial.energy.body_distances)`` gives them."""
    return body_distances(segment, poses.T, q.T).T


@rollout_distances.def_vmap
def _chains_last(axis_size, in_batched, segment, poses, q):
    """Under ``vmap`` over chains (``q`` (C, K+1, J)): every chain's states together,
    the chains last. Anything else batched (a segment per item) is vmapped plainly."""
    segment_batched, poses_batched, q_batched = in_batched
    if any(jax.tree_util.tree_leaves(segment_batched)) or poses_batched or not q_batched:
        axes = (jax.tree_util.tree_map(lambda b: 0 if b else None, segment_batched),
                0 if poses_batched else None, 0 if q_batched else None)  # fmt: skip
        return jax.vmap(lambda s, T, qs: body_distances(s, T.T, qs.T).T, in_axes=axes)(
            segment, poses, q
        ), True
    distances = body_distances(segment, poses.T[..., None], jnp.transpose(q, (2, 1, 0)))
    return jnp.transpose(distances, (2, 1, 0)), True
