"""Planar object shapes: disc, ellipse, rounded convex polygon.

Everything is in the object frame. Each boundary is traversed counter-clockwise by its
*boundary parameter* ``u`` (FORMATS.md): the angle ``t`` of ``(a cos t, b sin t)`` for a
disc or an ellipse, the arc length from where vertex 0's fillet meets the edge arriving
at vertex 0 for a rounded polygon. ``s`` is arc length along the boundary (same origin
as ``u``). The outward normal is ``n``, the tangent ``t = J n`` (``J`` = +90 degrees), and
the curvature ``kappa`` satisfies ``dt/ds = -kappa n`` (positive on convex parts).

A rounded polygon is the polygon of its fillet centres dilated by the corner radius, so
its signed distance and support function are exact and cheap.

Shapes are ``NamedTuple`` pytrees of arrays; functions dispatch on the (static) type.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels.lie.se2 import TWO_PI, cross, perp


class Disc(NamedTuple):
    """A disc centred at the object origin."""

    radius: Array  # () m


class Ellipse(NamedTuple):
    """An ellipse centred at the object origin, semi axes along object x and y."""

    a: Array  # () semi axis along x, m
    b: Array  # () semi axis along y, m


class RoundedPolygon(NamedTuple):
    """A convex polygon (CCW) whose corners are circular fillets of one radius.

    Boundary segments alternate ``[arc_0, edge_0, arc_1, edge_1, ...]``: arc ``i`` turns
    around vertex ``i``'s fillet centre, edge ``i`` runs from vertex ``i`` to ``i + 1``.
    Build it with :func:`rounded_polygon`.
    """

    centres: Array  # (V, 2) fillet centres, CCW, object frame, m
    radius: Array  # () fillet radius, m
    arc_start_angle: Array  # (V,) angle of the outward normal where arc i begins, rad
    turn: Array  # (V,) turning (exterior) angle at vertex i, rad
    segment_start: Array  # (2V,) arc length where each segment begins, m
    perimeter: Array  # () m


Shape = Disc | Ellipse | RoundedPolygon


class BoundaryPoint(NamedTuple):
    """Local geometry of a boundary at one parameter value, object frame."""

    point: Array  # (2,) m
    normal: Array  # (2,) outward unit normal
    tangent: Array  # (2,) unit tangent, J @ normal (counter-clockwise)
    curvature: Array  # () 1/m, positive on convex parts


def rounded_polygon(vertices, corner_radius) -> RoundedPolygon:
    """Build a :class:`RoundedPolygon` from a convex CCW vertex list ``(V, 2)`` and radius.

    The fillet at vertex ``i`` is tangent to both edges at distance
    ``corner_radius * tan(turn_i / 2)`` from the vertex; the caller has checked that every
    edge is long enough for its two fillets.
    """
    v = jnp.asarray(vertices)
    r = jnp.asarray(corner_radius, dtype=v.dtype)
    d_in = v - jnp.roll(v, 1, axis=0)
    d_in = d_in / jnp.linalg.norm(d_in, axis=1, keepdims=True)
    d_out = jnp.roll(d_in, -1, axis=0)
    turn = jnp.arctan2(cross(d_in, d_out), jnp.sum(d_in * d_out, axis=1))
    take = r * jnp.tan(0.5 * turn)
    centres = v - d_in * take[:, None] + r * perp(d_in)
    outward_in = -perp(d_in)
    arc_start_angle = jnp.arctan2(outward_in[:, 1], outward_in[:, 0])
    edge_straight = jnp.linalg.norm(jnp.roll(centres, -1, axis=0) - centres, axis=1)
    lengths = jnp.stack([r * turn, edge_straight], axis=1).reshape(-1)
    segment_start = jnp.concatenate([jnp.zeros(1, v.dtype), jnp.cumsum(lengths)[:-1]])
    return RoundedPolygon(centres, r, arc_start_angle, turn, segment_start, jnp.sum(lengths))


# ----------------------------------------------------------------------------- boundary


def _ellipse_speed(a, b, u):
    return jnp.sqrt((a * jnp.sin(u)) ** 2 + (b * jnp.cos(u)) ** 2)


def _ellipse_boundary(a, b, u) -> BoundaryPoint:
    c, s = jnp.cos(u), jnp.sin(u)
    speed = _ellipse_speed(a, b, u)
    tangent = jnp.stack([-a * s, b * c]) / speed
    normal = jnp.stack([b * c, a * s]) / speed
    return BoundaryPoint(jnp.stack([a * c, b * s]), normal, tangent, a * b / speed**3)


def _rounded_boundary(shape: RoundedPolygon, s) -> BoundaryPoint:
    s = s % shape.perimeter
    index = jnp.clip(jnp.sum(s >= shape.segment_start) - 1, 0, shape.segment_start.shape[0] - 1)
    local = s - shape.segment_start[index]
    vertex = index // 2
    on_arc = index % 2 == 0
    centre = shape.centres[vertex]
    r = shape.radius
    angle = shape.arc_start_angle[vertex] + jnp.where(on_arc, local / r, shape.turn[vertex])
    normal = jnp.stack([jnp.cos(angle), jnp.sin(angle)])
    tangent = perp(normal)
    point = centre + r * normal + jnp.where(on_arc, 0.0, local) * tangent
    curvature = jnp.where(on_arc, 1.0 / r, jnp.zeros_like(r))
    return BoundaryPoint(point, normal, tangent, curvature)


def boundary(shape: Shape, u: Array) -> BoundaryPoint:
    """Point, outward normal, tangent and curvature at boundary parameter ``u``."""
    if isinstance(shape, Disc):
        return _ellipse_boundary(shape.radius, shape.radius, u)
    if isinstance(shape, Ellipse):
        return _ellipse_boundary(shape.a, shape.b, u)
    if isinstance(shape, RoundedPolygon):
        return _rounded_boundary(shape, u)
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def parameter_speed(shape: Shape, u: Array) -> Array:
    """``ds/du``: arc length per unit of boundary parameter at ``u`` (m per unit)."""
    if isinstance(shape, Disc):
        return shape.radius * jnp.ones_like(u)
    if isinstance(shape, Ellipse):
        return _ellipse_speed(shape.a, shape.b, u)
    if isinstance(shape, RoundedPolygon):
        return jnp.ones_like(u)
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def parameter_period(shape: Shape) -> Array:
    """The boundary parameter's period: ``2 pi`` for a disc or ellipse, the perimeter else."""
    if isinstance(shape, RoundedPolygon):
        return shape.perimeter
    return jnp.asarray(TWO_PI)


def turning_angle(shape: Shape, u: Array) -> Array:
    """Angle of the outward normal at ``u``, unwrapped: continuous and non-decreasing in
    ``u``, gaining ``2 pi`` per turn. Its change along the boundary is the integral of the
    curvature over arc length, exact even across a rounded polygon's curvature jumps."""
    if isinstance(shape, Disc):
        return u
    if isinstance(shape, Ellipse):
        # normal angle beta with tan(beta) = (a / b) tan(u); beta - u stays in (-pi/2, pi/2).
        a, b = shape.a, shape.b
        c, s = jnp.cos(u), jnp.sin(u)
        return u + jnp.arctan2((a - b) * s * c, b * c * c + a * s * s)
    if isinstance(shape, RoundedPolygon):
        turns = jnp.floor(u / shape.perimeter)
        s = u - turns * shape.perimeter
        index = jnp.clip(jnp.sum(s >= shape.segment_start) - 1, 0, shape.segment_start.shape[0] - 1)
        vertex = index // 2
        before = jnp.sum(jnp.where(jnp.arange(shape.turn.shape[0]) < vertex, shape.turn, 0.0))
        local = s - shape.segment_start[index]
        within = jnp.where(index % 2 == 0, local / shape.radius, shape.turn[vertex])
        return shape.arc_start_angle[0] + TWO_PI * turns + before + within
    raise TypeError(f"unknown shape type {type(shape).__name__}")


# Gauss-Legendre rule for arc-length integrals over half an ellipse, in 8 panels.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
_PANELS = 8


def _ellipse_partial_arc(a, b, w):
    """Arc length from ``u = 0`` to ``u = w``, ``0 <= w <= pi`` (composite Gauss-Legendre)."""
    edges = w * jnp.arange(_PANELS + 1) / _PANELS
    left, right = edges[:-1, None], edges[1:, None]
    half = 0.5 * (right - left)
    nodes = 0.5 * (left + right) + half * jnp.asarray(_GL_NODES, dtype=half.dtype)
    return jnp.sum(half * jnp.asarray(_GL_WEIGHTS, half.dtype) * _ellipse_speed(a, b, nodes))


def _ellipse_perimeter(a, b):
    # Trapezoid rule on a smooth periodic integrand converges geometrically.
    u = jnp.arange(512) * (TWO_PI / 512)
    return jnp.sum(_ellipse_speed(a, b, u)) * (TWO_PI / 512)


def perimeter(shape: Shape) -> Array:
    """Boundary length, m."""
    if isinstance(shape, Disc):
        return TWO_PI * shape.radius
    if isinstance(shape, Ellipse):
        return _ellipse_perimeter(shape.a, shape.b)
    if isinstance(shape, RoundedPolygon):
        return shape.perimeter
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def arc_length(shape: Shape, u: Array) -> Array:
    """Arc length ``s(u)`` from parameter 0 to ``u`` (monotone, continues past one turn)."""
    if isinstance(shape, Disc):
        return shape.radius * u
    if isinstance(shape, Ellipse):
        half_turns = jnp.floor(u / jnp.pi)
        rest = u - half_turns * jnp.pi
        return half_turns * 0.5 * _ellipse_perimeter(shape.a, shape.b) + _ellipse_partial_arc(
            shape.a, shape.b, rest
        )
    if isinstance(shape, RoundedPolygon):
        return u
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def parameter_at_arc_length(shape: Shape, s: Array, newton_steps: int = 8) -> Array:
    """Inverse of :func:`arc_length`: the boundary parameter at arc length ``s``."""
    if isinstance(shape, Disc):
        return s / shape.radius
    if isinstance(shape, Ellipse):
        half_perimeter = 0.5 * _ellipse_perimeter(shape.a, shape.b)
        half_turns = jnp.floor(s / half_perimeter)
        rest = s - half_turns * half_perimeter
        w = jnp.pi * rest / half_perimeter
        for _ in range(newton_steps):
            residual = _ellipse_partial_arc(shape.a, shape.b, w) - rest
            w = jnp.clip(w - residual / _ellipse_speed(shape.a, shape.b, w), 0.0, jnp.pi)
        return half_turns * jnp.pi + w
    if isinstance(shape, RoundedPolygon):
        return s
    raise TypeError(f"unknown shape type {type(shape).__name__}")


# ------------------------------------------------------------------- distance, support


def _tiny(x: Array) -> Array:
    """Smallest positive normal number of ``x``'s dtype (a division guard)."""
    return jnp.finfo(jnp.result_type(x)).tiny


def polygon_signed_distance(vertices: Array, p: Array) -> Array:
    """Signed distance from ``p`` to a convex CCW polygon ``(V, 2)``; negative inside, m."""
    nxt = jnp.roll(vertices, -1, axis=0)
    edge_distance = _vmap_segments(vertices, nxt, p)
    inside = jnp.all(cross(nxt - vertices, p - vertices) >= 0.0)
    d = jnp.min(edge_distance)
    return jnp.where(inside, -d, d)


def _vmap_segments(a: Array, b: Array, p: Array) -> Array:
    ab = b - a
    lam = jnp.clip(
        jnp.sum((p - a) * ab, axis=1) / jnp.maximum(jnp.sum(ab * ab, axis=1), _tiny(ab)), 0.0, 1.0
    )
    return jnp.linalg.norm(p - (a + lam[:, None] * ab), axis=1)


def _ellipse_closest_point(a, b, p, iterations: int = 6):
    """Closest boundary point of an ellipse to ``p`` (fixed-iteration evolute method).

    Works in the first quadrant on ``|p|`` and mirrors back; converges to near machine
    precision in a handful of iterations for points inside and outside.
    """
    dtype = jnp.result_type(p, a, float)
    px, py = jnp.abs(p[0]).astype(dtype), jnp.abs(p[1]).astype(dtype)
    tx = jnp.full_like(px, 0.7071067811865476)
    ty = tx
    for _ in range(iterations):
        x, y = a * tx, b * ty
        ex = (a * a - b * b) * tx**3 / a
        ey = (b * b - a * a) * ty**3 / b
        rx, ry = x - ex, y - ey
        qx, qy = px - ex, py - ey
        q = jnp.hypot(qx, qy)
        # q = 0 only at a circle's centre (or exactly on the evolute), where every
        # candidate is as close: keep the current estimate instead of dividing by ~0.
        # The threshold is relative: compiled code rounds a*a - b*b to ~1e-19, not 0.
        degenerate = q <= jnp.finfo(jnp.result_type(q)).eps * (a + b)
        ratio = jnp.hypot(rx, ry) / jnp.where(degenerate, 1.0, q)
        new_tx = jnp.clip((qx * ratio + ex) / a, 0.0, 1.0)
        new_ty = jnp.clip((qy * ratio + ey) / b, 0.0, 1.0)
        norm = jnp.maximum(jnp.hypot(new_tx, new_ty), _tiny(q))
        tx = jnp.where(degenerate, tx, new_tx / norm)
        ty = jnp.where(degenerate, ty, new_ty / norm)
    return jnp.stack([jnp.copysign(a * tx, p[0]), jnp.copysign(b * ty, p[1])])


def signed_distance(shape: Shape, p: Array) -> Array:
    """Signed distance from object-frame point ``p`` to the boundary; negative inside, m."""
    if isinstance(shape, Disc):
        return jnp.linalg.norm(p) - shape.radius
    if isinstance(shape, Ellipse):
        closest = _ellipse_closest_point(shape.a, shape.b, p)
        inside = (p[0] / shape.a) ** 2 + (p[1] / shape.b) ** 2 < 1.0
        d = jnp.linalg.norm(p - closest)
        return jnp.where(inside, -d, d)
    if isinstance(shape, RoundedPolygon):
        return polygon_signed_distance(shape.centres, p) - shape.radius
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def support(shape: Shape, direction: Array) -> Array:
    """Support function ``max_{x in shape} direction . x`` for a unit ``direction``, m."""
    if isinstance(shape, Disc):
        return shape.radius * jnp.ones_like(direction[0])
    if isinstance(shape, Ellipse):
        return jnp.hypot(shape.a * direction[0], shape.b * direction[1])
    if isinstance(shape, RoundedPolygon):
        return jnp.max(shape.centres @ direction) + shape.radius
    raise TypeError(f"unknown shape type {type(shape).__name__}")


# ------------------------------------------------------------------ mass properties


def _boundary_quadrature(shape: Shape):
    """Points, tangents and arc-length weights of a boundary quadrature rule (object frame).

    Disc and ellipse: trapezoid in ``u`` (geometric convergence for periodic integrands);
    rounded polygon: Gauss-Legendre on every arc and edge (each segment is smooth).
    """
    if isinstance(shape, Disc | Ellipse):
        n = 1024
        u = jnp.arange(n) * (TWO_PI / n)
        geometry = _vmap_boundary(shape, u)
        weights = parameter_speed(shape, u) * (TWO_PI / n)
        return geometry.point, geometry.tangent, weights
    if isinstance(shape, RoundedPolygon):
        lengths = jnp.diff(jnp.concatenate([shape.segment_start, shape.perimeter[None]]))
        x, w = (jnp.asarray(v, dtype=lengths.dtype) for v in np.polynomial.legendre.leggauss(16))
        s = shape.segment_start[:, None] + 0.5 * lengths[:, None] * (x + 1.0)
        # Gauss nodes lie strictly inside their segment, so the piecewise lookup is exact.
        geometry = _vmap_boundary(shape, s.reshape(-1))
        weights = (0.5 * lengths[:, None] * w).reshape(-1)
        return geometry.point, geometry.tangent, weights
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def _vmap_boundary(shape: Shape, u: Array) -> BoundaryPoint:
    return jax.vmap(lambda ui: boundary(shape, ui))(u)


def area(shape: Shape) -> Array:
    """Enclosed area, m^2 (Green's theorem on the boundary)."""
    p, t, w = _boundary_quadrature(shape)
    return 0.5 * jnp.sum(cross(p, t) * w)


def centroid(shape: Shape) -> Array:
    """Centroid of the enclosed region (uniform density), object frame, m."""
    p, t, w = _boundary_quadrature(shape)
    moment = jnp.sum((cross(p, t) * w)[:, None] * p, axis=0) / 3.0
    return moment / area(shape)


def mean_distance_from_centroid(shape: Shape) -> Array:
    """Mean distance of the region's points from its centroid, m (MODEL.md §5's ``c``).

    For a region star-shaped about the centroid ``g``, the fan of triangles from ``g`` gives
    ``integral |x - g| dA = 1/3 * boundary integral |p - g| ((p - g) x t) ds``.
    """
    p, t, w = _boundary_quadrature(shape)
    g = centroid(shape)
    rel = p - g
    return jnp.sum(jnp.linalg.norm(rel, axis=1) * cross(rel, t) * w) / (3.0 * area(shape))
