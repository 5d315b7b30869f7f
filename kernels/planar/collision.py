"""Planar collision distances: segments, capsules, object shapes, convex polygons.

Every function is written for ONE pair (batch with ``jax.vmap``), uses fixed iteration
counts and no Python control flow on traced values, keeps the dtype of its inputs and
never calls ``jax.jit`` (MODEL.md §2.5: no collision between agents, object, obstacles).

Signed distance convention: positive is the separation distance (m), zero is touching,
negative is penetration. Where a value can be negative, its docstring says whether its
magnitude is the exact penetration depth (minimum translation distance, MTD) or a
continuous, sign-correct proxy of it. All signed values are continuous functions of the
configuration (the annealer uses them as energies); the one place where a small step can
appear at contact is documented in :func:`shape_polygon_distance`.

Frames: ``T_world_object`` is the object's planar pose ``(x, y, theta)``; polygons are
``(V, 2)`` arrays of world vertices in counter-clockwise order, convex.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from jax import Array

from kernels.lie.se2 import cross, inverse_transform_point, perp, rotation
from kernels.planar.shapes import (
    Disc,
    Ellipse,
    RoundedPolygon,
    Shape,
    polygon_signed_distance,
    signed_distance,
    support,
)

# 1 / golden ratio: each golden-section step keeps this fraction of the bracket.
_INV_PHI = 0.6180339887498949


def _norm(v: Array) -> Array:
    """Euclidean norm with a zero (not NaN) gradient at the origin."""
    sq = jnp.sum(v * v, axis=-1)
    positive = sq > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


# ------------------------------------------------------------------------ segments


def point_segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance from point ``p`` to segment ``a``-``b`` (m); ``a == b`` is a point."""
    ab = b - a
    denom = jnp.sum(ab * ab)
    safe = jnp.where(denom > 0.0, denom, 1.0)
    lam = jnp.where(denom > 0.0, jnp.clip(jnp.sum((p - a) * ab) / safe, 0.0, 1.0), 0.0)
    return _norm(p - (a + lam * ab))


def segment_segment_distance(a0: Array, a1: Array, b0: Array, b1: Array) -> Array:
    """Exact distance between segments ``a0``-``a1`` and ``b0``-``b1`` (m), 0 when they cross.

    Disjoint segments are closest at an endpoint of one of them, so the distance is the least
    of the four endpoint-to-segment distances unless the segments properly cross (each one's
    endpoints strictly on both sides of the other's line). Touching and collinear overlaps
    already give a zero endpoint distance.
    """
    da = a1 - a0
    db = b1 - b0
    s_a0 = jnp.sign(cross(db, a0 - b0))
    s_a1 = jnp.sign(cross(db, a1 - b0))
    s_b0 = jnp.sign(cross(da, b0 - a0))
    s_b1 = jnp.sign(cross(da, b1 - a0))
    crossing = (s_a0 * s_a1 < 0.0) & (s_b0 * s_b1 < 0.0)
    endpoint = jnp.min(
        jnp.stack(
            [
                point_segment_distance(a0, b0, b1),
                point_segment_distance(a1, b0, b1),
                point_segment_distance(b0, a0, a1),
                point_segment_distance(b1, a0, a1),
            ]
        )
    )
    return jnp.where(crossing, jnp.zeros_like(endpoint), endpoint)


def capsule_capsule_distance(
    a0: Array, a1: Array, ra: Array, b0: Array, b1: Array, rb: Array
) -> Array:
    """Signed distance between capsules (``a0``-``a1``, radius ``ra``), (``b0``-``b1``, ``rb``).

    ``segment distance - ra - rb`` (m). A disc is a capsule with ``a0 == a1``. Negative
    values: the exact penetration depth while the axes do not cross (always for two discs);
    once they cross the value stays at ``-(ra + rb)``, a lower bound on the depth.
    """
    return segment_segment_distance(a0, a1, b0, b1) - ra - rb


# ------------------------------------------------------------------- line searches


def _golden_min(g: Callable[[Array], Array], lo: Array, hi: Array, iterations: int) -> Array:
    """Least value of ``g`` met by a golden-section search over ``[lo, hi]`` (both ends too).

    Exact up to the bracket ``(hi - lo) * 0.618**iterations`` for unimodal ``g``; for any
    ``g`` the result is a value ``g`` actually takes, so it never undershoots the minimum.
    """
    c = hi - _INV_PHI * (hi - lo)
    d = lo + _INV_PHI * (hi - lo)
    # One batched evaluation (one copy of g in the traced graph, so compiles stay short).
    f_lo, f_hi, fc, fd = jax.vmap(g)(jnp.stack([lo, hi, c, d]))
    best = jnp.minimum(jnp.minimum(f_lo, f_hi), jnp.minimum(fc, fd))

    def step(_, state):
        lo, hi, c, d, fc, fd, best = state
        left = fc < fd  # minimum bracketed by [lo, d]
        lo, hi = jnp.where(left, lo, c), jnp.where(left, d, hi)
        x = jnp.where(left, hi - _INV_PHI * (hi - lo), lo + _INV_PHI * (hi - lo))
        fx = g(x)
        c, d = jnp.where(left, x, d), jnp.where(left, c, x)
        fc, fd = jnp.where(left, fx, fd), jnp.where(left, fc, fx)
        return lo, hi, c, d, fc, fd, jnp.minimum(best, fx)

    state = (lo, hi, c, d, fc, fd, best)
    return jax.lax.fori_loop(0, iterations, step, state)[-1]


def segment_min_along(
    f: Callable[[Array], Array], a: Array, b: Array, iterations: int = 40
) -> Array:
    """``min_{lambda in [0, 1]} f(a + lambda (b - a))`` for a convex scalar ``f`` of a point.

    Golden-section search with a fixed ``iterations`` (the bracket shrinks to
    ``0.618**iterations``, ``4e-9`` for 40) that also evaluates both endpoints; returns the
    least value met. A signed distance of a convex set is convex along any line, so this is
    its exact minimum over the segment up to that tolerance.
    """
    zero = jnp.zeros((), dtype=jnp.result_type(a, b))
    return _golden_min(lambda lam: f(a + lam * (b - a)), zero, zero + 1.0, iterations)


# --------------------------------------------------------------- capsule vs convex


def capsule_shape_distance(
    shape: Shape, T_world_object: Array, a: Array, b: Array, radius: Array, iterations: int = 40
) -> Array:
    """Signed distance between a capsule (world axis ``a``-``b``, ``radius``) and an object.

    The axis is taken into the object frame and ``signed_distance(shape, .)`` minimised along
    it (:func:`segment_min_along`), minus ``radius`` (m). Separated: exact. Negative values:
    ``-(depth of the axis's deepest point + radius)``, continuous and sign-correct, a lower
    bound on the penetration depth; exact for a disc (``a == b``).
    """
    a_object = inverse_transform_point(T_world_object, a)
    b_object = inverse_transform_point(T_world_object, b)
    d = segment_min_along(lambda p: signed_distance(shape, p), a_object, b_object, iterations)
    return d - radius


def capsule_polygon_distance(
    vertices_world: Array, a: Array, b: Array, radius: Array, iterations: int = 40
) -> Array:
    """Signed distance between a capsule (axis ``a``-``b``, ``radius``) and a convex CCW polygon.

    Same method and meaning of negative values as :func:`capsule_shape_distance`, with
    ``polygon_signed_distance`` (m).
    """
    d = segment_min_along(lambda p: polygon_signed_distance(vertices_world, p), a, b, iterations)
    return d - radius


# ------------------------------------------------------------- shape vs polygon


def _outward_normals(vertices: Array) -> Array:
    """(V, 2) outward unit normals of a CCW polygon's edges ``v_i -> v_{i+1}``."""
    edges = jnp.roll(vertices, -1, axis=0) - vertices
    return -perp(edges) / _norm(edges)[:, None]


def _interior_point(shape: Shape) -> Array:
    """A point strictly inside the shape, object frame (the centroid for disc and ellipse).

    For a rounded polygon the mean of the fillet centres: inside the centres' convex hull, so
    inside the shape, and far cheaper than the quadrature centroid. Any interior point serves
    the containment test of :func:`shape_polygon_distance`.
    """
    if isinstance(shape, Disc):
        return jnp.zeros(2, dtype=jnp.result_type(shape.radius))
    if isinstance(shape, Ellipse):
        return jnp.zeros(2, dtype=jnp.result_type(shape.a, shape.b))
    if isinstance(shape, RoundedPolygon):
        return jnp.mean(shape.centres, axis=0)
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def shape_polygon_distance(
    shape: Shape,
    T_world_object: Array,
    vertices_world: Array,
    directions: int = 64,
    iterations: int = 40,
    refine_iterations: int = 24,
) -> Array:
    """Signed distance between an object shape at ``T_world_object`` and a convex CCW polygon (m).

    Separated (exact): the least of the object's signed distance along the polygon's edges
    (edges taken into the object frame, :func:`segment_min_along`). It is used when it is
    positive and the polygon does not contain an interior point of the object.

    Otherwise (overlap), separating axes: for unit directions ``n``,
    ``gap(n) = -(h_obj(n) + h_poly(-n))`` with the world support functions
    ``h_obj(n) = support(shape, R^T n) + n . p_object``, ``h_poly(m) = max_v m . v``; the
    value is ``min(max_n gap(n), 0)``. Candidates: the polygon's inward edge normals, the
    object's own edge normals when it is a rounded polygon (a flat side against a polygon
    vertex), and ``directions`` uniformly spaced ones; then ``refine_iterations`` golden-section
    steps maximise ``gap`` over the angle within one spacing either side of the best
    candidate (0 turns the refinement off). Every ``gap(n)`` is at most ``-MTD``, so the value
    is a penetration-depth proxy whose magnitude is never below the true minimum translation
    distance; it is exact when the MTD direction is a candidate (an edge normal: a disc or
    flat side against an edge) or found by the refinement (gap unimodal near it, as at shallow
    contacts; random overlaps in the tests match a 20000-direction search to 1e-6). It is
    continuous inside the overlap; at contact it meets the exact separated branch up to the
    angular error ``delta`` left in the best direction, about ``rho * delta**2 / 2`` for a
    boundary of curvature radius ``rho`` against a vertex: ``delta <= 2e-6`` rad with the
    defaults (no visible step), ``spacing / 2`` without refinement.
    """
    dtype = jnp.result_type(vertices_world, T_world_object)
    p_object = T_world_object[:2]
    R = rotation(T_world_object[2])

    # Separated branch: the closest polygon point lies on its boundary.
    vertices_object = jax.vmap(lambda v: inverse_transform_point(T_world_object, v))(vertices_world)
    nxt = jnp.roll(vertices_object, -1, axis=0)
    edge_min = jax.vmap(
        lambda v0, v1: segment_min_along(lambda p: signed_distance(shape, p), v0, v1, iterations)
    )(vertices_object, nxt)
    separated_distance = jnp.min(edge_min)
    inside_world = p_object + R @ _interior_point(shape)
    contains = polygon_signed_distance(vertices_world, inside_world) <= 0.0
    separated = (separated_distance > 0.0) & ~contains

    # Overlap branch: separating axes.
    def gap(n):
        h_obj = support(shape, R.T @ n) + n @ p_object
        h_poly = jnp.max(vertices_world @ (-n))
        return -(h_obj + h_poly)

    spacing = 2.0 * jnp.pi / directions
    angles = jnp.arange(directions, dtype=dtype) * spacing
    candidates = [jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=1)]
    candidates.append(-_outward_normals(vertices_world))
    if isinstance(shape, RoundedPolygon):
        candidates.append(_outward_normals(shape.centres) @ R.T)
    candidates = jnp.concatenate(candidates, axis=0).astype(dtype)
    gaps = jax.vmap(gap)(candidates)
    best_gap = jnp.max(gaps)
    if refine_iterations > 0:
        best = candidates[jnp.argmax(gaps)]
        theta = jnp.arctan2(best[1], best[0])

        def negative_gap(angle):
            return -gap(jnp.stack([jnp.cos(angle), jnp.sin(angle)]))

        refined = -_golden_min(negative_gap, theta - spacing, theta + spacing, refine_iterations)
        best_gap = jnp.maximum(best_gap, refined)
    overlap = jnp.minimum(best_gap, 0.0)
    return jnp.where(separated, separated_distance, overlap)


# ------------------------------------------------------------ polygon vs polygon


def _vertices_to_edges(points: Array, vertices: Array) -> Array:
    """(P,) distance from each point to a polygon's boundary (its nearest edge)."""
    nxt = jnp.roll(vertices, -1, axis=0)
    per_edge = jax.vmap(
        lambda p: jax.vmap(lambda a, b: point_segment_distance(p, a, b))(vertices, nxt)
    )(points)
    return jnp.min(per_edge, axis=1)


def polygon_polygon_distance(va: Array, vb: Array) -> Array:
    """Exact signed distance between convex CCW polygons ``va`` (A, 2) and ``vb`` (B, 2), m.

    Separating axes over both polygons' edge normals: the largest gap is positive exactly
    when they are disjoint, and then the distance is the least vertex-to-edge distance both
    ways (disjoint convex polygons are closest at a vertex of one). Overlapping, the value is
    minus the exact penetration depth (MTD), the least overlap over those normals (the edge
    normals of the Minkowski difference). Both sides give 0 at contact.
    """
    na = _outward_normals(va)
    nb = _outward_normals(vb)
    # Gap along A's outward normal n: B's lowest projection minus A's highest.
    gap_a = jnp.min(vb @ na.T, axis=0) - jnp.max(va @ na.T, axis=0)
    gap_b = jnp.min(va @ nb.T, axis=0) - jnp.max(vb @ nb.T, axis=0)
    sat = jnp.maximum(jnp.max(gap_a), jnp.max(gap_b))
    vertex_edge = jnp.minimum(
        jnp.min(_vertices_to_edges(va, vb)), jnp.min(_vertices_to_edges(vb, va))
    )
    return jnp.where(sat > 0.0, vertex_edge, sat)
