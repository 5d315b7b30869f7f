"""Planar geometry written for many chains at once, chains on the minor axis.

The annealing kernel (``kernels.planar.chain.energy``) evaluates every chain's candidate in
lock-step. Its arrays have the chains as their LAST axis (shape ``(..., C)``), and every
function here is written in scalars: a 2-vector is a pair ``(x, y)`` of arrays, small
mat-vecs are unrolled, and nothing gathers, so XLA fuses each step into a few loops that
vectorise over the chains. The per-item functions of ``planar_shapes``, ``planar_arm``
and ``planar_collision`` (one point, one pair, batched by ``vmap``) are the readable
definitions these follow and are tested against.

Leading axes broadcast: an arm's parameters come as ``(n, 1)`` against ``(n, C)`` states.
Frames: the object frame unless a name says world.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jax import Array

from kernels.planar.shapes import Disc, Ellipse, RoundedPolygon, Shape
from kernels.rk4 import rk4

_INV_PHI = 0.6180339887498949  # 1 / golden ratio
TWO_PI = 2.0 * math.pi


def wrap(angle: Array) -> Array:
    """Angle wrapped to ``[-pi, pi)`` (cheap form for differences of nearby angles)."""
    return angle - TWO_PI * jnp.floor((angle + math.pi) / TWO_PI)


def atan2(y: Array, x: Array) -> Array:
    """``arctan2(y, x)`` in (-pi, pi]. Float32: Cephes' ``atanf`` polynomial (about 1e-7
    rad) after reduction to ``[0, tan(pi/8)]``, all elementwise so it vectorises; XLA's
    own float32 atan2 is a scalar library call, 5x the cost of a sine here. Float64:
    ``jnp.arctan2``."""
    if jnp.result_type(y, x) == jnp.float64:
        return jnp.arctan2(y, x)
    ax, ay = jnp.abs(x), jnp.abs(y)
    big, small = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    a = small / jnp.where(big > 0.0, big, 1.0)  # [0, 1]
    reduce = a > 0.41421356237309503  # tan(pi/8)
    t = jnp.where(reduce, (a - 1.0) / (a + 1.0), a)
    z = t * t
    p = (
        ((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1
    ) * z * t + t
    r = jnp.where(reduce, 0.7853981633974483 + p, p)
    r = jnp.where(ay > ax, 1.5707963267948966 - r, r)
    r = jnp.where(x < 0.0, 3.141592653589793 - r, r)
    return jnp.where(y < 0.0, -r, r)


def rotate(c: Array, s: Array, x: Array, y: Array) -> tuple[Array, Array]:
    """``R(theta) (x, y)`` for ``c, s = cos theta, sin theta``."""
    return c * x - s * y, s * x + c * y


def _sqrt_positive(x: Array) -> Array:
    """``sqrt(max(x, 0))`` with a finite gradient at 0."""
    positive = x > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


# ----------------------------------------------------------------------- boundaries


def _rounded_piece(shape: RoundedPolygon, u: Array):
    """Per-point fields of a rounded polygon's boundary piece at arc length ``u``:
    ``(local, on_arc, centre_x, centre_y, start_angle, turn)`` by selects, no gather."""
    s = u - shape.perimeter * jnp.floor(u / shape.perimeter)
    pieces = shape.segment_start.shape[0]
    local = s
    on_arc = jnp.ones(s.shape, bool)
    cx = jnp.zeros_like(s) + shape.centres[0, 0]
    cy = jnp.zeros_like(s) + shape.centres[0, 1]
    angle0 = jnp.zeros_like(s) + shape.arc_start_angle[0]
    turn = jnp.zeros_like(s) + shape.turn[0]
    for j in range(1, pieces):
        here = s >= shape.segment_start[j]
        vertex = j // 2
        local = jnp.where(here, s - shape.segment_start[j], local)
        on_arc = jnp.where(here, j % 2 == 0, on_arc)
        cx = jnp.where(here, shape.centres[vertex, 0], cx)
        cy = jnp.where(here, shape.centres[vertex, 1], cy)
        angle0 = jnp.where(here, shape.arc_start_angle[vertex], angle0)
        turn = jnp.where(here, shape.turn[vertex], turn)
    return local, on_arc, cx, cy, angle0, turn


def boundary(shape: Shape, u: Array):
    """``(px, py, nx, ny)``: boundary point (m) and outward unit normal at parameter ``u``
    (an angle for a disc or ellipse, arc length for a rounded polygon)."""
    if isinstance(shape, Disc):
        c, s = jnp.cos(u), jnp.sin(u)
        return shape.radius * c, shape.radius * s, c, s
    if isinstance(shape, Ellipse):
        a, b = shape.a, shape.b
        c, s = jnp.cos(u), jnp.sin(u)
        inv = 1.0 / jnp.sqrt((a * s) ** 2 + (b * c) ** 2)
        return a * c, b * s, b * c * inv, a * s * inv
    if isinstance(shape, RoundedPolygon):
        local, on_arc, cx, cy, angle0, turn = _rounded_piece(shape, u)
        r = shape.radius
        angle = angle0 + jnp.where(on_arc, local / r, turn)
        nx, ny = jnp.cos(angle), jnp.sin(angle)
        along = jnp.where(on_arc, 0.0, local)
        return cx + r * nx - along * ny, cy + r * ny + along * nx, nx, ny
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def normal_angle(shape: Shape, u: Array) -> Array:
    """Angle of the outward normal at ``u`` (any representative: compare by wrapped
    differences), rad."""
    if isinstance(shape, Disc):
        return u
    if isinstance(shape, Ellipse):
        return atan2(shape.a * jnp.sin(u), shape.b * jnp.cos(u))
    if isinstance(shape, RoundedPolygon):
        local, on_arc, _, _, angle0, turn = _rounded_piece(shape, u)
        return angle0 + jnp.where(on_arc, local / shape.radius, turn)
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def advance(shape: Shape, u: Array, ds: Array, substeps: int = 1) -> Array:
    """The parameter after moving ``ds`` metres counter-clockwise along the boundary:
    exact for a disc and a rounded polygon; RK4 on ``du/ds = 1 / speed`` for an ellipse."""
    if isinstance(shape, Disc):
        return u + ds / shape.radius
    if isinstance(shape, RoundedPolygon):
        return u + ds
    if isinstance(shape, Ellipse):
        a, b = shape.a, shape.b
        h = ds / substeps

        def rate(v):
            return 1.0 / jnp.sqrt((a * jnp.sin(v)) ** 2 + (b * jnp.cos(v)) ** 2)

        return rk4(rate, u, h, substeps)
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def support(shape: Shape, nx: Array, ny: Array) -> Array:
    """Support function ``max_{x in shape} n . x`` for unit ``n``, m."""
    if isinstance(shape, Disc):
        return jnp.zeros_like(nx) + shape.radius
    if isinstance(shape, Ellipse):
        return jnp.sqrt((shape.a * nx) ** 2 + (shape.b * ny) ** 2)
    if isinstance(shape, RoundedPolygon):
        return polygon_support(shape.centres, nx, ny) + shape.radius
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def polygon_support(vertices: Array, nx: Array, ny: Array) -> Array:
    """Support function of a convex polygon with static vertex count ``(V, 2)``, m."""
    h = vertices[0, 0] * nx + vertices[0, 1] * ny
    for j in range(1, vertices.shape[0]):
        h = jnp.maximum(h, vertices[j, 0] * nx + vertices[j, 1] * ny)
    return h


# ---------------------------------------------------------------------- distances


def point_segment_sq(px, py, ax, ay, bx, by) -> Array:
    """Squared distance from a point to segment ``a``-``b`` (``a == b`` is a point), m^2."""
    dx, dy = bx - ax, by - ay
    denom = dx * dx + dy * dy
    safe = jnp.where(denom > 0.0, denom, 1.0)
    lam = jnp.clip(((px - ax) * dx + (py - ay) * dy) / safe, 0.0, 1.0)
    ex, ey = px - (ax + lam * dx), py - (ay + lam * dy)
    return ex * ex + ey * ey


def segment_distance(a0x, a0y, a1x, a1y, b0x, b0y, b1x, b1y) -> Array:
    """Exact distance between two segments, 0 when they properly cross, m
    (``planar_collision.segment_segment_distance``)."""
    dax, day = a1x - a0x, a1y - a0y
    dbx, dby = b1x - b0x, b1y - b0y

    def side(ux, uy, vx, vy):
        return jnp.sign(ux * vy - uy * vx)

    crossing = (side(dbx, dby, a0x - b0x, a0y - b0y) * side(dbx, dby, a1x - b0x, a1y - b0y) < 0) & (
        side(dax, day, b0x - a0x, b0y - a0y) * side(dax, day, b1x - a0x, b1y - a0y) < 0
    )
    sq = jnp.minimum(
        jnp.minimum(
            point_segment_sq(a0x, a0y, b0x, b0y, b1x, b1y),
            point_segment_sq(a1x, a1y, b0x, b0y, b1x, b1y),
        ),
        jnp.minimum(
            point_segment_sq(b0x, b0y, a0x, a0y, a1x, a1y),
            point_segment_sq(b1x, b1y, a0x, a0y, a1x, a1y),
        ),
    )
    return jnp.where(crossing, 0.0, _sqrt_positive(sq))


def segment_convex_distance(support_fn, ax, ay, bx, by, iterations: int) -> Array:
    """Signed distance between segment ``a``-``b`` and a convex body containing the origin
    whose support function is ``support_fn(nx, ny)``, m (negative: penetration).

    For convex bodies the signed distance is ``max_n [min_{x in segment} n.x - h(n)]``
    over unit ``n`` (the separating-axis form: the distance when apart, minus the
    penetration depth when overlapping). ``n`` is searched by golden section over the half
    circle around ``n0``, the direction of the segment point nearest the origin (every
    separating ``n`` has ``n . x > 0`` on the whole segment, so it lies in that half
    circle), parameterised without trigonometry as
    ``n = ((1 - t^2) n0 + 2 t J n0) / (1 + t^2)``, ``t in [-1, 1]``. The result is a value
    the function takes, so it never overestimates the clearance.
    """
    dx, dy = bx - ax, by - ay
    denom = dx * dx + dy * dy
    lam = jnp.clip(-(ax * dx + ay * dy) / jnp.where(denom > 0.0, denom, 1.0), 0.0, 1.0)
    cx, cy = ax + lam * dx, ay + lam * dy
    norm = jnp.sqrt(cx * cx + cy * cy)
    degenerate = norm <= 1e-12
    n0x = jnp.where(degenerate, 1.0, cx / jnp.where(degenerate, 1.0, norm))
    n0y = jnp.where(degenerate, 0.0, cy / jnp.where(degenerate, 1.0, norm))

    def gap(t):
        inv = 1.0 / (1.0 + t * t)
        c, s = (1.0 - t * t) * inv, 2.0 * t * inv
        nx, ny = c * n0x - s * n0y, s * n0x + c * n0y
        return jnp.minimum(nx * ax + ny * ay, nx * bx + ny * by) - support_fn(nx, ny)

    lo = jnp.full_like(ax, -1.0)
    hi = jnp.full_like(ax, 1.0)
    c = hi - _INV_PHI * (hi - lo)
    d = lo + _INV_PHI * (hi - lo)
    fc, fd = gap(c), gap(d)
    best = jnp.maximum(jnp.maximum(fc, fd), gap(jnp.zeros_like(ax)))

    # A loop, not an unroll: XLA would fuse an unrolled search into one expression that
    # recomputes every earlier iteration.
    def body(_, state):
        lo, hi, c, d, fc, fd, best = state
        left = fc > fd  # maximum bracketed by [lo, d]
        lo, hi = jnp.where(left, lo, c), jnp.where(left, d, hi)
        x = jnp.where(left, hi - _INV_PHI * (hi - lo), lo + _INV_PHI * (hi - lo))
        fx = gap(x)
        c, d = jnp.where(left, x, d), jnp.where(left, c, x)
        fc, fd = jnp.where(left, fx, fd), jnp.where(left, fc, fx)
        return lo, hi, c, d, fc, fd, jnp.maximum(best, fx)

    best = jax.lax.fori_loop(0, iterations, body, (lo, hi, c, d, fc, fd, best))[-1]
    return best


def segment_shape_distance(shape: Shape, ax, ay, bx, by, iterations: int) -> Array:
    """Signed distance between an object-frame segment and the object, m: closed form for
    a disc, :func:`segment_convex_distance` otherwise."""
    if isinstance(shape, Disc):
        return _sqrt_positive(point_segment_sq(0.0, 0.0, ax, ay, bx, by)) - shape.radius
    return segment_convex_distance(
        lambda nx, ny: support(shape, nx, ny), ax, ay, bx, by, iterations
    )


# -------------------------------------------------------------------------- arms


def forward_kinematics(base, links, q):
    """Joint positions of 3R arms, world: ``[(x0, y0), ..., (x3, y3)]`` (base to fingertip
    centre), and the fingertip orientation. ``base`` (x, y, theta) and ``links`` are
    triples of ``(n, 1)`` arrays, ``q`` a triple of ``(n, C)`` joint angles."""
    x, y, angle = base
    points = [(x + 0.0 * q[0], y + 0.0 * q[0])]
    for length, qi in zip(links, q, strict=True):
        angle = angle + qi
        x = x + length * jnp.cos(angle)
        y = y + length * jnp.sin(angle)
        points.append((x, y))
    return points, angle


def inverse_kinematics_3r(base, links, tx, ty, phi, q_reference):
    """Closed-form 3R IK (``planar_arm.inverse_kinematics_3r`` in scalars): the elbow
    branch nearer ``q_reference`` and each angle the representative nearest its reference.
    Returns the joint-angle triple; the wrist is clamped into reach when it lies beyond."""
    bx, by, theta = base
    l1, l2, l3 = links
    wx_world = tx - l3 * jnp.cos(phi) - bx
    wy_world = ty - l3 * jnp.sin(phi) - by
    c, s = jnp.cos(theta), jnp.sin(theta)
    wx, wy = c * wx_world + s * wy_world, -s * wx_world + c * wy_world
    cos_q2 = jnp.clip((wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    sin_q2 = _sqrt_positive(1.0 - cos_q2 * cos_q2)
    toward = atan2(wy, wx)

    def branch(sin_elbow):
        q2 = atan2(sin_elbow, cos_q2)
        q1 = toward - atan2(l2 * sin_elbow, l1 + l2 * cos_q2)
        q3 = phi - theta - q1 - q2
        near = [r + wrap(a - r) for a, r in zip((q1, q2, q3), q_reference, strict=True)]
        distance = sum((a - r) ** 2 for a, r in zip(near, q_reference, strict=True))
        return near, distance

    (up, d_up), (down, d_down) = branch(sin_q2), branch(-sin_q2)
    take_up = d_up <= d_down
    return tuple(jnp.where(take_up, a, b) for a, b in zip(up, down, strict=True))
