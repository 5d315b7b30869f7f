"""A plain NumPy implementation of the chain kernel's energy, chains on the LEADING axis.

The same energy as ``kernels.planar.chain.energy.chain_energy`` (and so, up to that kernel's two
documented numerical choices, as ``kernels.planar.energy.candidate_energy``), written
independently as a reference and as a CPU baseline for the benchmarks:

- contacts advance by ``substeps`` RK4 steps of ``du/ds = 1 / speed`` on an ellipse
  (exact on a disc and a rounded polygon); a rolling contact turns its fingertip by
  ``ds / r`` plus the wrapped change of the object's normal angle;
- every fingertip is placed on the object, and each 3R arm solved in closed form: the
  elbow branch nearer the previous joint angles, each angle the representative nearest
  its previous value;
- at every state (the start and the K steps): the fingertip reach error, the worst
  joint's limit excess and the least joint margin per arm; the links' clearance to the
  object (the last link's end inside the fingertip dropped) and the links' and
  fingertip's clearance to every obstacle by the separating-axis golden search of
  ``chain_geometry.segment_convex_distance`` (same bracket, initialisation, iteration
  count, parameterisation ``n = ((1 - t^2) n0 + 2 t J n0) / (1 + t^2)`` and best-value
  rule), a disc's link clearance in closed form, every agent pair's exact capsule
  distance; the NNLS residual of force equilibrium by FISTA (step ``1 / |W|_F^2``, the
  weight floor, the momentum sequence ``t' = (1 + sqrt(1 + 4 t^2)) / 2``) in the full
  friction cones, warm-started from the state before (the first from ``lam_start``),
  then the same NNLS in the holding contacts' shrunken cones (``holding_mu``) from those
  weights: the friction-margin term;
- at the segment's end, the grasp-quality term: the residuals of six disturbed targets
  from the last state's shrunken-cone generator matrix and weights.

Layout: ``X`` and ``modes`` are ``(C, n, K)`` (chain, agent, step); every state array is
``(C, n)`` or ``(C, n, ...)``; vectorised over chains, with Python loops over steps,
agents, pairs, obstacles and iterations only. Nothing in here imports JAX: a problem is
converted once with :func:`from_jax`, which only calls ``np.asarray`` on its leaves.
Works in float64 (the reference) and float32 (``from_jax(..., dtype=np.float32)``).
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

FIXED, ROLL, SLIDE = 0, 1, 2
INV_PHI = 0.6180339887498949  # 1 / golden ratio
TWO_PI = 2.0 * math.pi
# A hard part above these (m, rad, m, N) counts as violated (kernels.energy_weights).
VIOLATION_TOLERANCES = {"reach": 4e-4, "joint_limits": 4e-6, "penetration": 4e-6, "force": 1e-4}

TERM_NAMES = (
    "energy",
    "reach",
    "joint_limits",
    "penetration",
    "force",
    "sliding",
    "smoothness",
    "clearance_shortfall",
    "joint_margin_shortfall",
    "quality",
    "friction_margin",
)


# ------------------------------------------------------------------------ data


class Disc(NamedTuple):
    radius: np.ndarray  # () m


class Ellipse(NamedTuple):
    a: np.ndarray  # () semi axis along x, m
    b: np.ndarray  # () semi axis along y, m


class RoundedPolygon(NamedTuple):
    centres: np.ndarray  # (V, 2) fillet centres, CCW, m
    radius: np.ndarray  # () fillet radius, m
    arc_start_angle: np.ndarray  # (V,) rad
    turn: np.ndarray  # (V,) rad
    segment_start: np.ndarray  # (2V,) m, arcs and edges alternating
    perimeter: np.ndarray  # () m


class Problem(NamedTuple):
    """``chain_energy.ChainProblem`` as NumPy arrays (same fields, same meaning)."""

    shape: Disc | Ellipse | RoundedPolygon
    poses: np.ndarray  # (K+1, 3)
    targets: np.ndarray  # (K+1, 3)
    object_obstacle: np.ndarray  # (K+1,)
    base: np.ndarray  # (n, 3)
    links: np.ndarray  # (n, 3)
    joint_limits: np.ndarray  # (n, 3, 2)
    tip_radius: np.ndarray  # (n,)
    link_radius: np.ndarray  # (n,)
    mu: np.ndarray  # (n,) friction coefficients
    holding_mu: np.ndarray  # (n,) the margin term's cones, (1 - target_margin) mu
    com_object: np.ndarray  # (2,)
    inv_lever: np.ndarray  # ()
    weight_floor: np.ndarray  # ()
    obstacles: np.ndarray  # (M, V, 2), M may be 0
    u_start: np.ndarray  # (n,)
    phi_start: np.ndarray  # (n,)
    q_start: np.ndarray  # (n, 3)


class Weights(NamedTuple):
    """``kernels.energy_weights.EnergyWeights`` as NumPy scalars."""

    hard: np.ndarray
    sliding: np.ndarray
    smoothness: np.ndarray
    clearance: np.ndarray
    clearance_margin: np.ndarray
    joint_margin: np.ndarray
    joint_margin_threshold: np.ndarray
    quality: np.ndarray
    disturbance: np.ndarray
    joint_step: np.ndarray
    friction_margin: np.ndarray
    violation: np.ndarray


_SHAPES = {"Disc": Disc, "Ellipse": Ellipse, "RoundedPolygon": RoundedPolygon}


def from_jax(problem, weights, dtype=None) -> tuple[Problem, Weights]:
    """A ``ChainProblem`` and ``EnergyWeights`` (any array type) as :class:`Problem` and
    :class:`Weights` of ``dtype`` (default: the problem's pose dtype)."""
    if dtype is None:
        dtype = np.asarray(problem.poses).dtype
    dtype = np.dtype(dtype)

    def cast(x):
        return np.asarray(np.asarray(x), dtype=dtype)

    kind = type(problem.shape).__name__
    if kind not in _SHAPES:
        raise TypeError(f"unknown shape type {kind}")
    shape = _SHAPES[kind](*(cast(v) for v in problem.shape))
    fields = {name: cast(getattr(problem, name)) for name in Problem._fields if name != "shape"}
    return Problem(shape=shape, **fields), Weights(*(cast(v) for v in weights))


# -------------------------------------------------------------------- geometry


def wrap(angle):
    """Wrapped to ``[-pi, pi)`` (``chain_geometry.wrap``)."""
    return angle - TWO_PI * np.floor((angle + math.pi) / TWO_PI)


def _sqrt_positive(x):
    return np.sqrt(np.maximum(x, 0.0))


def _rounded_piece(shape: RoundedPolygon, u):
    """Piece of a rounded polygon's boundary at ``u``: ``(local, on_arc, vertex)``."""
    s = u - shape.perimeter * np.floor(u / shape.perimeter)
    # The last segment whose start is at or before s (segment 0 starts at 0).
    index = np.sum(s[..., None] >= shape.segment_start[1:], axis=-1)
    local = s - shape.segment_start[index]
    return local, index % 2 == 0, index // 2


def boundary(shape, u):
    """``(px, py, nx, ny)`` at boundary parameter ``u``, object frame."""
    if isinstance(shape, Disc):
        c, s = np.cos(u), np.sin(u)
        return shape.radius * c, shape.radius * s, c, s
    if isinstance(shape, Ellipse):
        a, b = shape.a, shape.b
        c, s = np.cos(u), np.sin(u)
        inv = 1.0 / np.sqrt((a * s) ** 2 + (b * c) ** 2)
        return a * c, b * s, b * c * inv, a * s * inv
    if isinstance(shape, RoundedPolygon):
        local, on_arc, vertex = _rounded_piece(shape, u)
        r = shape.radius
        angle = shape.arc_start_angle[vertex] + np.where(on_arc, local / r, shape.turn[vertex])
        nx, ny = np.cos(angle), np.sin(angle)
        along = np.where(on_arc, 0.0, local)
        cx, cy = shape.centres[vertex, 0], shape.centres[vertex, 1]
        return cx + r * nx - along * ny, cy + r * ny + along * nx, nx, ny
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def normal_angle(shape, u):
    """Angle of the outward normal at ``u`` (some representative), rad."""
    if isinstance(shape, Disc):
        return u
    if isinstance(shape, Ellipse):
        return np.arctan2(shape.a * np.sin(u), shape.b * np.cos(u))
    if isinstance(shape, RoundedPolygon):
        local, on_arc, vertex = _rounded_piece(shape, u)
        return shape.arc_start_angle[vertex] + np.where(
            on_arc, local / shape.radius, shape.turn[vertex]
        )
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def advance(shape, u, ds, substeps):
    """The parameter ``ds`` metres further counter-clockwise along the boundary."""
    if isinstance(shape, Disc):
        return u + ds / shape.radius
    if isinstance(shape, RoundedPolygon):
        return u + ds
    if isinstance(shape, Ellipse):
        a, b = shape.a, shape.b
        h = ds / substeps

        def rate(v):
            return 1.0 / np.sqrt((a * np.sin(v)) ** 2 + (b * np.cos(v)) ** 2)

        for _ in range(substeps):
            k1 = rate(u)
            k2 = rate(u + 0.5 * h * k1)
            k3 = rate(u + 0.5 * h * k2)
            k4 = rate(u + h * k3)
            u = u + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return u
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def polygon_support(vertices, nx, ny):
    """``max_v n . v`` over a polygon's vertices ``(V, 2)``."""
    return np.max(np.stack([v[0] * nx + v[1] * ny for v in vertices]), axis=0)


def support(shape, nx, ny):
    """Support function of the object for unit ``(nx, ny)``, object frame."""
    if isinstance(shape, Disc):
        return np.zeros_like(nx) + shape.radius
    if isinstance(shape, Ellipse):
        return np.sqrt((shape.a * nx) ** 2 + (shape.b * ny) ** 2)
    if isinstance(shape, RoundedPolygon):
        return polygon_support(shape.centres, nx, ny) + shape.radius
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def point_segment_sq(px, py, ax, ay, bx, by):
    """Squared distance from point ``p`` to segment ``a``-``b``."""
    dx, dy = bx - ax, by - ay
    denom = dx * dx + dy * dy
    lam = np.clip(((px - ax) * dx + (py - ay) * dy) / np.where(denom > 0.0, denom, 1.0), 0.0, 1.0)
    ex, ey = px - (ax + lam * dx), py - (ay + lam * dy)
    return ex * ex + ey * ey


def segment_distance(a0x, a0y, a1x, a1y, b0x, b0y, b1x, b1y):
    """Exact distance between segments, 0 where they properly cross."""
    dax, day = a1x - a0x, a1y - a0y
    dbx, dby = b1x - b0x, b1y - b0y

    def side(ux, uy, vx, vy):
        return np.sign(ux * vy - uy * vx)

    crossing = (side(dbx, dby, a0x - b0x, a0y - b0y) * side(dbx, dby, a1x - b0x, a1y - b0y) < 0) & (
        side(dax, day, b0x - a0x, b0y - a0y) * side(dax, day, b1x - a0x, b1y - a0y) < 0
    )
    sq = np.minimum(
        np.minimum(
            point_segment_sq(a0x, a0y, b0x, b0y, b1x, b1y),
            point_segment_sq(a1x, a1y, b0x, b0y, b1x, b1y),
        ),
        np.minimum(
            point_segment_sq(b0x, b0y, a0x, a0y, a1x, a1y),
            point_segment_sq(b1x, b1y, a0x, a0y, a1x, a1y),
        ),
    )
    return np.where(crossing, 0.0, _sqrt_positive(sq))


def segment_convex_distance(support_fn, ax, ay, bx, by, iterations):
    """Separating-axis signed distance between segment ``a``-``b`` and a convex body
    containing the origin with support function ``support_fn``: the best value met by a
    golden-section maximisation over ``t in [-1, 1]`` of
    ``gap(n) = min(n . a, n . b) - h(n)``, ``n = ((1 - t^2) n0 + 2 t J n0) / (1 + t^2)``,
    with ``n0`` the direction of the segment's point nearest the origin."""
    dx, dy = bx - ax, by - ay
    denom = dx * dx + dy * dy
    lam = np.clip(-(ax * dx + ay * dy) / np.where(denom > 0.0, denom, 1.0), 0.0, 1.0)
    cx, cy = ax + lam * dx, ay + lam * dy
    norm = np.sqrt(cx * cx + cy * cy)
    degenerate = norm <= 1e-12
    safe = np.where(degenerate, 1.0, norm)
    n0x = np.where(degenerate, 1.0, cx / safe)
    n0y = np.where(degenerate, 0.0, cy / safe)

    def gap(t):
        inv = 1.0 / (1.0 + t * t)
        c, s = (1.0 - t * t) * inv, 2.0 * t * inv
        nx, ny = c * n0x - s * n0y, s * n0x + c * n0y
        return np.minimum(nx * ax + ny * ay, nx * bx + ny * by) - support_fn(nx, ny)

    lo = np.full_like(ax, -1.0)
    hi = np.full_like(ax, 1.0)
    c = hi - INV_PHI * (hi - lo)
    d = lo + INV_PHI * (hi - lo)
    fc, fd = gap(c), gap(d)
    best = np.maximum(np.maximum(fc, fd), gap(np.zeros_like(ax)))
    for _ in range(iterations):
        left = fc > fd  # the maximum lies in [lo, d]
        lo, hi = np.where(left, lo, c), np.where(left, d, hi)
        x = np.where(left, hi - INV_PHI * (hi - lo), lo + INV_PHI * (hi - lo))
        fx = gap(x)
        c, d = np.where(left, x, d), np.where(left, c, x)
        fc, fd = np.where(left, fx, fd), np.where(left, fc, fx)
        best = np.maximum(best, fx)
    return best


def segment_shape_distance(shape, ax, ay, bx, by, iterations):
    """Signed distance between an object-frame segment and the object."""
    if isinstance(shape, Disc):
        return _sqrt_positive(point_segment_sq(0.0, 0.0, ax, ay, bx, by)) - shape.radius
    return segment_convex_distance(
        lambda nx, ny: support(shape, nx, ny), ax, ay, bx, by, iterations
    )


# ------------------------------------------------------------------------ arms


def forward_kinematics(base, links, q):
    """Joint positions ``[(x, y)] * 4`` (base to fingertip centre), world.
    ``base`` (n, 3), ``links`` (n, 3), ``q`` (C, n, 3)."""
    x = base[:, 0] + 0.0 * q[..., 0]
    y = base[:, 1] + 0.0 * q[..., 0]
    angle = base[:, 2]
    points = [(x, y)]
    for j in range(3):
        angle = angle + q[..., j]
        x = x + links[:, j] * np.cos(angle)
        y = y + links[:, j] * np.sin(angle)
        points.append((x, y))
    return points


def inverse_kinematics_3r(base, links, tx, ty, phi, q_reference):
    """Closed-form 3R IK for fingertip centres ``(tx, ty)`` and orientations ``phi``
    (C, n): the elbow branch nearer ``q_reference`` (C, n, 3), angles nearest it."""
    l1, l2, l3 = links[:, 0], links[:, 1], links[:, 2]
    theta = base[:, 2]
    wx_world = tx - l3 * np.cos(phi) - base[:, 0]
    wy_world = ty - l3 * np.sin(phi) - base[:, 1]
    c, s = np.cos(theta), np.sin(theta)
    wx, wy = c * wx_world + s * wy_world, -s * wx_world + c * wy_world
    cos_q2 = np.clip((wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    sin_q2 = _sqrt_positive(1.0 - cos_q2 * cos_q2)
    toward = np.arctan2(wy, wx)

    def branch(sin_elbow):
        q2 = np.arctan2(sin_elbow, cos_q2)
        q1 = toward - np.arctan2(l2 * sin_elbow, l1 + l2 * cos_q2)
        q3 = phi - theta - q1 - q2
        raw = np.stack([q1, q2, q3], axis=-1)
        near = q_reference + wrap(raw - q_reference)
        distance = ((near - q_reference) ** 2).sum(axis=-1)
        return near, distance

    (up, d_up), (down, d_down) = branch(sin_q2), branch(-sin_q2)
    return np.where((d_up <= d_down)[..., None], up, down)


# -------------------------------------------------------------- force feasibility


def slip_signs(X):
    """Sign of each contact's slip along the object's tangent (the force on a sliding
    contact's object points along it)."""
    return np.sign(X)


def rolling_turn(ds, tip_radius, turned):
    """Fingertip turn relative to the object when rolling ``ds`` along the boundary while
    the object's normal turns by ``turned``: ``integral (kappa_o + kappa_f) ds``."""
    return ds / tip_radius + turned


def generator_matrix(problem: Problem, T, px, py, nx, ny, mode, slip, holding):
    """(C, 3, 2n) wrench per unit generator weight, column ``2i + j`` = contact i's
    generator j ``(e_t, -1)`` in its contact frame, holding contacts' cones of slope
    ``holding`` (n,); world contact points and normals (C, n), torque row scaled by
    ``inv_lever``."""
    c, s = np.cos(T[2]), np.sin(T[2])
    comx = c * problem.com_object[0] - s * problem.com_object[1]
    comy = s * problem.com_object[0] + c * problem.com_object[1]
    rx, ry = px - (T[0] + comx), py - (T[1] + comy)
    tx, ty = -ny, nx
    torque_t = (rx * ty - ry * tx) * problem.inv_lever
    torque_n = (rx * ny - ry * nx) * problem.inv_lever
    mu = problem.mu
    sliding = (mode == SLIDE) & (slip != 0)
    first = np.where(sliding, mu * slip, holding)
    second = np.where(sliding, mu * slip, -holding)
    C, n = mode.shape
    W = np.empty((C, 3, 2 * n), dtype=px.dtype)
    for j, e_t in enumerate((first, second)):
        W[:, 0, j::2] = e_t * tx - nx
        W[:, 1, j::2] = e_t * ty - ny
        W[:, 2, j::2] = e_t * torque_t - torque_n
    return W


def nnls(W, b, lam, floor, iterations):
    """FISTA for ``min |W lam - b|``, ``lam >= floor``: ``W`` (..., 3, m), ``b`` (..., 3),
    ``lam`` (..., m). Returns ``(lam, residual (...))`` at the last iterate."""
    dtype = W.dtype
    lipschitz = np.sum(W * W, axis=(-2, -1))
    step = (1.0 / np.maximum(lipschitz, np.finfo(dtype).tiny))[..., None]

    def residual(x):
        return np.sum(W * x[..., None, :], axis=-1) - b

    lam = np.maximum(lam, floor)
    y = lam
    t = dtype.type(1.0)
    for _ in range(iterations):
        gradient = np.sum(W * residual(y)[..., :, None], axis=-2)
        lam_next = np.maximum(y - step * gradient, floor)
        t_next = dtype.type(0.5) * (1 + np.sqrt(1 + 4 * t * t))
        y = lam_next + ((t - 1) / t_next) * (lam_next - lam)
        lam, t = lam_next, t_next
    r = residual(lam)
    return lam, np.sqrt(np.sum(r * r, axis=-1))


# ------------------------------------------------------------------ one state


def _relu(x):
    return np.maximum(x, 0.0)


def tip_targets(problem: Problem, T, u, phi):
    """World fingertip centres and orientations (C, n) for contacts ``u``, ``phi``."""
    c, s = np.cos(T[2]), np.sin(T[2])
    px, py, nx, ny = boundary(problem.shape, u)
    r = problem.tip_radius
    x, y = px + r * nx, py + r * ny
    return c * x - s * y + T[0], s * x + c * y + T[1], T[2] + phi


def state_terms(
    problem: Problem,
    weights: Weights,
    T,
    b,
    object_obstacle,
    u,
    q,
    tip_x,
    tip_y,
    mode,
    slip,
    lam,
    force_iterations,
    clearance_iterations,
):
    """Residuals of one state (each (C,)) and its NNLS weights (C, 2n) and matrix."""
    shape = problem.shape
    joints = forward_kinematics(problem.base, problem.links, q)
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = joints
    reach = np.sum(np.sqrt((x3 - tip_x) ** 2 + (y3 - tip_y) ** 2), axis=1)

    lower, upper = problem.joint_limits[..., 0], problem.joint_limits[..., 1]  # (n, 3)
    excess = np.max(_relu(lower - q) + _relu(q - upper), axis=-1)
    margin = np.min(np.minimum(q - lower, upper - q), axis=-1)
    joint_limits = np.sum(excess, axis=1)
    joint_margin = np.sum(_relu(weights.joint_margin_threshold - margin), axis=1)

    # Links against the object, object frame; the last link stops at the fingertip.
    c, s = np.cos(T[2]), np.sin(T[2])
    l3, tip_r, link_r = problem.links[:, 2], problem.tip_radius, problem.link_radius
    keep = _relu(l3 - tip_r) / l3
    x3c, y3c = x2 + keep * (x3 - x2), y2 + keep * (y3 - y2)

    def to_object(x, y):
        dx, dy = x - T[0], y - T[1]
        return c * dx + s * dy, -s * dx + c * dy

    starts = [to_object(x0, y0), to_object(x1, y1), to_object(x2, y2)]
    ends = [to_object(x1, y1), to_object(x2, y2), to_object(x3c, y3c)]
    ax, ay = np.stack([p[0] for p in starts], -1), np.stack([p[1] for p in starts], -1)
    bx, by = np.stack([p[0] for p in ends], -1), np.stack([p[1] for p in ends], -1)
    link_object = segment_shape_distance(shape, ax, ay, bx, by, clearance_iterations)
    object_clearance = np.min(link_object, axis=-1) - link_r  # (C, n)

    penetration = np.sum(_relu(-object_clearance), axis=1) + _relu(-object_obstacle)
    shortfall = np.sum(_relu(weights.clearance_margin - object_clearance), axis=1)

    # Bodies (C, n, 4): three link capsules and the fingertip disc; radii (n, 4).
    body_ax, body_ay = np.stack([x0, x1, x2, x3], -1), np.stack([y0, y1, y2, y3], -1)
    body_bx, body_by = np.stack([x1, x2, x3, x3], -1), np.stack([y1, y2, y3, y3], -1)
    radii = np.stack([link_r, link_r, link_r, tip_r], -1)

    if problem.obstacles.shape[0] > 0:
        obstacle_clearance = None
        for vertices in problem.obstacles:
            centre = np.mean(vertices, axis=0)
            relative = vertices - centre
            d = segment_convex_distance(
                lambda nx, ny, v=relative: polygon_support(v, nx, ny),
                body_ax - centre[0],
                body_ay - centre[1],
                body_bx - centre[0],
                body_by - centre[1],
                clearance_iterations,
            )
            d = np.min(d - radii, axis=-1)  # (C, n)
            obstacle_clearance = (
                d if obstacle_clearance is None else np.minimum(obstacle_clearance, d)
            )
        penetration = penetration + np.sum(_relu(-obstacle_clearance), axis=1)
        shortfall = shortfall + np.sum(_relu(weights.clearance_margin - obstacle_clearance), 1)

    n = u.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            # (C, 4, 1) bodies of agent i against (C, 1, 4) of agent j.
            mine = [f[:, i, :, None] for f in (body_ax, body_ay, body_bx, body_by)]
            theirs = [f[:, j, None, :] for f in (body_ax, body_ay, body_bx, body_by)]
            d = segment_distance(*mine, *theirs)
            d = d - radii[i][:, None] - radii[j][None, :]
            agent_clearance = np.min(d, axis=(1, 2))
            penetration = penetration + _relu(-agent_clearance)
            shortfall = shortfall + _relu(weights.clearance_margin - agent_clearance)

    # Force feasibility at the contacts.
    px, py, nx, ny = boundary(shape, u)
    wpx, wpy = c * px - s * py + T[0], s * px + c * py + T[1]
    wnx, wny = c * nx - s * ny, s * nx + c * ny
    W = generator_matrix(problem, T, wpx, wpy, wnx, wny, mode, slip, problem.mu)
    lam, force = nnls(W, b, lam, problem.weight_floor, force_iterations)
    W_hold = generator_matrix(problem, T, wpx, wpy, wnx, wny, mode, slip, problem.holding_mu)
    _, margin = nnls(W_hold, b, lam, problem.weight_floor, force_iterations)
    return (
        dict(
            reach=reach,
            joint_limits=joint_limits,
            penetration=penetration,
            force=force,
            friction_margin=margin,
            clearance_shortfall=shortfall,
            joint_margin_shortfall=joint_margin,
        ),
        lam,
        W_hold,
    )


# ---------------------------------------------------------------------- energy


def disturbance_targets(b, disturbance):
    """(6, 3): ``b`` plus and minus ``disturbance`` along each of its axes."""
    eye = np.eye(3, dtype=b.dtype)
    return b[None] + disturbance * np.concatenate([eye, -eye])


def energy_terms(
    problem: Problem,
    weights: Weights,
    X,
    modes,
    lam_start,
    force_iterations: int = 10,
    clearance_iterations: int = 12,
    substeps: int = 1,
) -> dict:
    """Every chain's energy and its parts: ``X``, ``modes`` (C, n, K).

    ``lam_start`` warm-starts the NNLS as in ``candidate_energy``: (C, 2n) starts the
    first state's, and every later state starts from the state before's solution;
    (C, K+1, 2n) gives every state its own start (a chain's weights for its current
    candidate).

    Returns a dict of (C,) arrays named as ``ChainTerms``'s energy fields, plus ``lam``
    (C, K+1, 2n), the NNLS weights at every state, and ``lam_start`` (C, 2n), the first
    state's (``lam[:, 0]``)."""
    dtype = problem.poses.dtype
    X = np.asarray(X, dtype)
    modes = np.asarray(modes)
    C, n, K = X.shape
    lam_start = np.asarray(lam_start, dtype)
    per_state = lam_start.ndim == 3
    if lam_start.shape != ((C, K + 1, 2 * n) if per_state else (C, 2 * n)):
        raise ValueError(f"lam_start has shape {lam_start.shape}; want (C, 2n) or (C, K+1, 2n)")
    shape = problem.shape
    kwargs = dict(force_iterations=force_iterations, clearance_iterations=clearance_iterations)

    u = np.broadcast_to(problem.u_start, (C, n)).astype(dtype)
    phi = np.broadcast_to(problem.phi_start, (C, n)).astype(dtype)
    q = np.broadcast_to(problem.q_start, (C, n, 3)).astype(dtype)
    T = problem.poses[0]
    tx, ty, _ = tip_targets(problem, T, u, phi)
    totals, lam, W = state_terms(
        problem,
        weights,
        T,
        problem.targets[0],
        problem.object_obstacle[0],
        u,
        q,
        tx,
        ty,
        modes[:, :, 0],
        slip_signs(X[:, :, 0]),
        lam_start[:, 0] if per_state else lam_start,
        **kwargs,
    )
    lams = [lam]
    for k in range(K):
        T = problem.poses[k + 1]
        mode = modes[:, :, k]
        leaving = min(k + 1, K - 1)  # the motion leaving the state; the last repeats
        ds = np.where(mode != FIXED, X[:, :, k], 0.0)
        u_new = advance(shape, u, ds, substeps)
        turned = wrap(normal_angle(shape, u_new) - normal_angle(shape, u))
        phi_previous = phi
        phi = phi + np.where(mode == ROLL, rolling_turn(ds, problem.tip_radius, turned), 0.0)
        u = u_new
        tx, ty, tphi = tip_targets(problem, T, u, phi)
        q_previous = q
        q = inverse_kinematics_3r(problem.base, problem.links, tx, ty, tphi, q)
        jumps = np.max(_relu(np.abs(q - q_previous) - weights.joint_step), axis=-1)
        # Fingertip turns the joints do not realise: whole turns lost by the IK (contact
        # state's world turn against FK's sum(dq)), and rolls beyond half a fingertip turn.
        contact_turn = (T[2] - problem.poses[k, 2]) + (phi - phi_previous)
        joint_turn = np.sum(q, axis=-1) - np.sum(q_previous, axis=-1)
        jumps = jumps + 2.0 * math.pi * np.abs(
            np.rint((contact_turn - joint_turn) / (2.0 * math.pi))
        )
        rolled = np.where(mode == ROLL, np.abs(ds), 0.0) / problem.tip_radius
        jumps = jumps + _relu(rolled - math.pi)
        terms, lam, W = state_terms(
            problem,
            weights,
            T,
            problem.targets[k + 1],
            problem.object_obstacle[k + 1],
            u,
            q,
            tx,
            ty,
            modes[:, :, leaving],
            slip_signs(X[:, :, leaving]),
            lam_start[:, k + 1] if per_state else lam,
            **kwargs,
        )
        lams.append(lam)
        terms["joint_limits"] = terms["joint_limits"] + np.sum(jumps, axis=1)
        for name, value in terms.items():
            totals[name] = totals[name] + value

    # End-of-segment grasp quality: six disturbances from the last state's W and weights.
    disturbed = disturbance_targets(problem.targets[-1], weights.disturbance)  # (6, 3)
    lam6 = np.broadcast_to(lam[:, None, :], (C, 6, 2 * n))
    _, residuals = nnls(W[:, None], disturbed[None], lam6, problem.weight_floor, force_iterations)
    quality = np.sum(residuals, axis=1)

    sliding = np.sum(np.where(modes == SLIDE, np.abs(X), 0.0), axis=(1, 2))
    smoothness = np.sum(np.diff(X, axis=2) ** 2, axis=(1, 2))
    energy = (
        weights.hard
        * (totals["reach"] + totals["joint_limits"] + totals["penetration"] + totals["force"])
        + weights.sliding * sliding
        + weights.smoothness * smoothness
        + weights.clearance * totals["clearance_shortfall"]
        + weights.joint_margin * totals["joint_margin_shortfall"]
        + weights.quality * quality
        + weights.friction_margin * totals["friction_margin"]
        + weights.violation
        * sum(
            np.where(totals[name] > VIOLATION_TOLERANCES[name], 1.0, 0.0)
            for name in ("reach", "joint_limits", "penetration", "force")
        )
    )
    return dict(
        energy=energy,
        **totals,
        sliding=sliding,
        smoothness=smoothness,
        quality=quality,
        lam=np.stack(lams, axis=1),
        lam_start=lams[0],
    )


# ------------------------------------------------------------------- benchmark


def random_candidates(n, K, chains, seed=0, std=0.004, dtype=np.float64):
    """``X`` (C, n, K) Gaussian (std ``std`` m), ``modes`` uniform in {0, 1, 2}."""
    rng = np.random.default_rng(seed)
    X = rng.normal(0.0, std, (chains, n, K)).astype(dtype)
    modes = rng.integers(0, 3, (chains, n, K)).astype(np.int32)
    return X, modes


def measure_rate(
    problem,
    weights,
    chains,
    repeats=3,
    force_iterations=10,
    clearance_iterations=12,
    substeps=1,
    dtype=None,
    seed=0,
):
    """Step evaluations per second of :func:`energy_terms` at ``chains`` chains: one
    candidate times one of its K steps, all terms; ``chains * K / seconds``, the median
    of ``repeats`` timed calls (set-up and candidate generation not timed). ``problem``
    and ``weights`` may be the JAX ones (converted to ``dtype``) or this module's."""
    if not isinstance(problem, Problem) or dtype is not None:
        problem, weights = from_jax(problem, weights, dtype)
    dtype = problem.poses.dtype
    n, K = problem.base.shape[0], problem.poses.shape[0] - 1
    X, modes = random_candidates(n, K, chains, seed, dtype=dtype)
    lam_start = np.zeros((chains, 2 * n), dtype)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        energy_terms(
            problem,
            weights,
            X,
            modes,
            lam_start,
            force_iterations,
            clearance_iterations,
            substeps,
        )
        times.append(time.perf_counter() - t0)
    return chains * K / float(np.median(times))


if __name__ == "__main__":
    from benchmarks.problem import benchmark_problem

    problem, weights = benchmark_problem()
    for dtype in (np.float64, np.float32):
        for chains in (1024, 16384):
            rate = measure_rate(problem, weights, chains, dtype=dtype)
            print(f"numpy {np.dtype(dtype).name} C={chains}: {rate:.4g} step evaluations/s")
