"""The chain kernel's energy in pure Python, one candidate at a time (the prior art's style).

The same energy as ``kernels.planar.chain.energy.chain_energy`` and :mod:`benchmarks.numpy_energy`
(see that module's docstring for the algorithms: RK4 contact advance, closed-form 3R IK
with branch choice and nearest representatives, the separating-axis golden search,
exact segment distances, FISTA warm-started NNLS, the end-of-segment disturbance
quality term), written with ``math`` scalars and Python loops over steps, agents, links,
pairs and iterations: no NumPy anywhere in the evaluation (only :func:`from_jax` and the
benchmark's candidate generation touch arrays).

Supports every shape of ``kernels.planar.shapes`` (disc, ellipse, rounded polygon) and
convex polygon obstacles (none is fine). It exists as a baseline for the benchmarks
(:func:`measure_rate`) and as a second independent reference in the tests.

A candidate is ``X`` (n, K) nested lists of contact advances (m), ``modes`` (n, K) ints
(0 fixed, 1 roll, 2 slide); ``lam_start`` is a list of 2n NNLS weights (the first state's
start; each later state starts from the state before's solution) or K+1 such lists (one
start per state).
"""

from __future__ import annotations

import math
import statistics
import time
from typing import NamedTuple

FIXED, ROLL, SLIDE = 0, 1, 2
INV_PHI = 0.6180339887498949
TWO_PI = 2.0 * math.pi
TINY64 = 2.2250738585072014e-308  # smallest normal float64 (the NNLS step guard)
# A hard part above these (m, rad, m, N) counts as violated (kernels.energy_weights).
VIOLATION_TOLERANCES = {"reach": 4e-4, "joint_limits": 4e-6, "penetration": 4e-6, "force": 1e-4}


class Disc(NamedTuple):
    radius: float


class Ellipse(NamedTuple):
    a: float
    b: float


class RoundedPolygon(NamedTuple):
    centres: list  # [[x, y]] * V
    radius: float
    arc_start_angle: list
    turn: list
    segment_start: list  # 2V
    perimeter: float


class Problem(NamedTuple):
    """``chain_energy.ChainProblem`` as Python floats and nested lists."""

    shape: Disc | Ellipse | RoundedPolygon
    poses: list  # (K+1) x [x, y, theta]
    targets: list  # (K+1) x [3]
    object_obstacle: list  # (K+1,), inf without obstacles
    base: list  # n x [x, y, theta]
    links: list  # n x [l1, l2, l3]
    joint_limits: list  # n x 3 x [lo, hi]
    tip_radius: list
    link_radius: list
    mu: list  # friction coefficients
    holding_mu: list  # the margin term's cones, (1 - target_margin) mu
    com_object: list  # [x, y]
    inv_lever: float
    weight_floor: float
    obstacles: list  # M x V x [x, y]
    u_start: list
    phi_start: list
    q_start: list  # n x [3]


class Weights(NamedTuple):
    hard: float
    sliding: float
    smoothness: float
    clearance: float
    clearance_margin: float
    joint_margin: float
    joint_margin_threshold: float
    quality: float
    disturbance: float
    joint_step: float
    friction_margin: float
    violation: float


_SHAPES = {"Disc": Disc, "Ellipse": Ellipse, "RoundedPolygon": RoundedPolygon}


def _plain(x):
    """An array (JAX or NumPy) as a float or nested lists of floats."""
    import numpy as np  # conversion only

    value = np.asarray(x, dtype=np.float64).tolist()
    return value


def from_jax(problem, weights) -> tuple[Problem, Weights]:
    """A ``ChainProblem`` and ``EnergyWeights`` as :class:`Problem`, :class:`Weights`."""
    kind = type(problem.shape).__name__
    if kind not in _SHAPES:
        raise TypeError(f"unknown shape type {kind}")
    shape = _SHAPES[kind](*(_plain(v) for v in problem.shape))
    fields = {name: _plain(getattr(problem, name)) for name in Problem._fields if name != "shape"}
    return Problem(shape=shape, **fields), Weights(*(float(_plain(v)) for v in weights))


# -------------------------------------------------------------------- geometry


def wrap(angle):
    return angle - TWO_PI * math.floor((angle + math.pi) / TWO_PI)


def sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def relu(x):
    return x if x > 0.0 else 0.0


def sqrt_positive(x):
    return math.sqrt(x) if x > 0.0 else 0.0


def clip01(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def _rounded_piece(shape, u):
    s = u - shape.perimeter * math.floor(u / shape.perimeter)
    index = 0
    for j in range(1, len(shape.segment_start)):
        if s >= shape.segment_start[j]:
            index = j
    return s - shape.segment_start[index], index % 2 == 0, index // 2


def boundary(shape, u):
    """``(px, py, nx, ny)`` at boundary parameter ``u``, object frame."""
    if isinstance(shape, Disc):
        c, s = math.cos(u), math.sin(u)
        return shape.radius * c, shape.radius * s, c, s
    if isinstance(shape, Ellipse):
        a, b = shape.a, shape.b
        c, s = math.cos(u), math.sin(u)
        inv = 1.0 / math.sqrt((a * s) ** 2 + (b * c) ** 2)
        return a * c, b * s, b * c * inv, a * s * inv
    if isinstance(shape, RoundedPolygon):
        local, on_arc, vertex = _rounded_piece(shape, u)
        r = shape.radius
        angle = shape.arc_start_angle[vertex] + (local / r if on_arc else shape.turn[vertex])
        nx, ny = math.cos(angle), math.sin(angle)
        along = 0.0 if on_arc else local
        cx, cy = shape.centres[vertex]
        return cx + r * nx - along * ny, cy + r * ny + along * nx, nx, ny
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def normal_angle(shape, u):
    if isinstance(shape, Disc):
        return u
    if isinstance(shape, Ellipse):
        return math.atan2(shape.a * math.sin(u), shape.b * math.cos(u))
    if isinstance(shape, RoundedPolygon):
        local, on_arc, vertex = _rounded_piece(shape, u)
        return shape.arc_start_angle[vertex] + (
            local / shape.radius if on_arc else shape.turn[vertex]
        )
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def advance(shape, u, ds, substeps):
    if isinstance(shape, Disc):
        return u + ds / shape.radius
    if isinstance(shape, RoundedPolygon):
        return u + ds
    if isinstance(shape, Ellipse):
        a, b = shape.a, shape.b
        h = ds / substeps

        def rate(v):
            return 1.0 / math.sqrt((a * math.sin(v)) ** 2 + (b * math.cos(v)) ** 2)

        for _ in range(substeps):
            k1 = rate(u)
            k2 = rate(u + 0.5 * h * k1)
            k3 = rate(u + 0.5 * h * k2)
            k4 = rate(u + h * k3)
            u = u + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return u
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def polygon_support(vertices, nx, ny):
    return max(vx * nx + vy * ny for vx, vy in vertices)


def support(shape, nx, ny):
    if isinstance(shape, Disc):
        return shape.radius
    if isinstance(shape, Ellipse):
        return math.sqrt((shape.a * nx) ** 2 + (shape.b * ny) ** 2)
    if isinstance(shape, RoundedPolygon):
        return polygon_support(shape.centres, nx, ny) + shape.radius
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def point_segment_sq(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    denom = dx * dx + dy * dy
    lam = clip01(((px - ax) * dx + (py - ay) * dy) / (denom if denom > 0.0 else 1.0))
    ex, ey = px - (ax + lam * dx), py - (ay + lam * dy)
    return ex * ex + ey * ey


def segment_distance(a0x, a0y, a1x, a1y, b0x, b0y, b1x, b1y):
    """Exact distance between two segments, 0 where they properly cross."""
    dax, day = a1x - a0x, a1y - a0y
    dbx, dby = b1x - b0x, b1y - b0y
    crossing = (
        sign(dbx * (a0y - b0y) - dby * (a0x - b0x)) * sign(dbx * (a1y - b0y) - dby * (a1x - b0x))
        < 0
        and sign(dax * (b0y - a0y) - day * (b0x - a0x))
        * sign(dax * (b1y - a0y) - day * (b1x - a0x))
        < 0
    )
    if crossing:
        return 0.0
    sq = min(
        point_segment_sq(a0x, a0y, b0x, b0y, b1x, b1y),
        point_segment_sq(a1x, a1y, b0x, b0y, b1x, b1y),
        point_segment_sq(b0x, b0y, a0x, a0y, a1x, a1y),
        point_segment_sq(b1x, b1y, a0x, a0y, a1x, a1y),
    )
    return sqrt_positive(sq)


def segment_convex_distance(support_fn, ax, ay, bx, by, iterations):
    """Separating-axis golden search (see ``chain_geometry.segment_convex_distance``)."""
    dx, dy = bx - ax, by - ay
    denom = dx * dx + dy * dy
    lam = clip01(-(ax * dx + ay * dy) / (denom if denom > 0.0 else 1.0))
    cx, cy = ax + lam * dx, ay + lam * dy
    norm = math.sqrt(cx * cx + cy * cy)
    if norm <= 1e-12:
        n0x, n0y = 1.0, 0.0
    else:
        n0x, n0y = cx / norm, cy / norm

    def gap(t):
        inv = 1.0 / (1.0 + t * t)
        c, s = (1.0 - t * t) * inv, 2.0 * t * inv
        nx, ny = c * n0x - s * n0y, s * n0x + c * n0y
        return min(nx * ax + ny * ay, nx * bx + ny * by) - support_fn(nx, ny)

    lo, hi = -1.0, 1.0
    c = hi - INV_PHI * (hi - lo)
    d = lo + INV_PHI * (hi - lo)
    fc, fd = gap(c), gap(d)
    best = max(max(fc, fd), gap(0.0))
    for _ in range(iterations):
        if fc > fd:  # the maximum lies in [lo, d]
            hi = d
            x = hi - INV_PHI * (hi - lo)
            fx = gap(x)
            c, d, fc, fd = x, c, fx, fc
        else:
            lo = c
            x = lo + INV_PHI * (hi - lo)
            fx = gap(x)
            c, d, fc, fd = d, x, fd, fx
        best = max(best, fx)
    return best


def segment_shape_distance(shape, ax, ay, bx, by, iterations):
    if isinstance(shape, Disc):
        return sqrt_positive(point_segment_sq(0.0, 0.0, ax, ay, bx, by)) - shape.radius
    return segment_convex_distance(
        lambda nx, ny: support(shape, nx, ny), ax, ay, bx, by, iterations
    )


# ------------------------------------------------------------------------ arms


def forward_kinematics(base, links, q):
    x, y, angle = base
    points = [(x, y)]
    for length, qi in zip(links, q, strict=True):
        angle = angle + qi
        x = x + length * math.cos(angle)
        y = y + length * math.sin(angle)
        points.append((x, y))
    return points


def inverse_kinematics_3r(base, links, tx, ty, phi, q_reference):
    bx, by, theta = base
    l1, l2, l3 = links
    wx_world = tx - l3 * math.cos(phi) - bx
    wy_world = ty - l3 * math.sin(phi) - by
    c, s = math.cos(theta), math.sin(theta)
    wx, wy = c * wx_world + s * wy_world, -s * wx_world + c * wy_world
    cos_q2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    cos_q2 = -1.0 if cos_q2 < -1.0 else (1.0 if cos_q2 > 1.0 else cos_q2)
    sin_q2 = sqrt_positive(1.0 - cos_q2 * cos_q2)
    toward = math.atan2(wy, wx)

    def branch(sin_elbow):
        q2 = math.atan2(sin_elbow, cos_q2)
        q1 = toward - math.atan2(l2 * sin_elbow, l1 + l2 * cos_q2)
        q3 = phi - theta - q1 - q2
        near = [r + wrap(a - r) for a, r in zip((q1, q2, q3), q_reference, strict=True)]
        distance = 0.0
        for a, r in zip(near, q_reference, strict=True):
            distance += (a - r) ** 2
        return near, distance

    (up, d_up), (down, d_down) = branch(sin_q2), branch(-sin_q2)
    return up if d_up <= d_down else down


# -------------------------------------------------------------- force feasibility


def generator_matrix(problem, T, points, normals, modes, slips, holding_mu):
    """3 rows x 2n: column ``2i + j`` is contact i's generator j, the holding contacts'
    cones of slope ``holding_mu`` (per agent); world contact points and normals per
    agent."""
    c, s = math.cos(T[2]), math.sin(T[2])
    comx = c * problem.com_object[0] - s * problem.com_object[1]
    comy = s * problem.com_object[0] + c * problem.com_object[1]
    rows = [[], [], []]
    for (px, py), (nx, ny), mu, holding, mode, slip in zip(
        points, normals, problem.mu, holding_mu, modes, slips, strict=True
    ):
        rx, ry = px - (T[0] + comx), py - (T[1] + comy)
        tx, ty = -ny, nx
        torque_t = (rx * ty - ry * tx) * problem.inv_lever
        torque_n = (rx * ny - ry * nx) * problem.inv_lever
        if mode == SLIDE and slip != 0:
            generators = (mu * slip, mu * slip)
        else:
            generators = (holding, -holding)
        for e_t in generators:
            rows[0].append(e_t * tx - nx)
            rows[1].append(e_t * ty - ny)
            rows[2].append(e_t * torque_t - torque_n)
    return rows


def nnls(W, b, lam, floor, iterations):
    """FISTA for ``min |W lam - b|``, ``lam >= floor`` (``force_feasibility.nnls_residual``)."""
    m = len(W[0])
    lipschitz = 0.0
    for row in W:
        for w in row:
            lipschitz += w * w
    step = 1.0 / max(lipschitz, TINY64)

    def residual(x):
        out = []
        for row, target in zip(W, b, strict=True):
            total = 0.0
            for w, xj in zip(row, x, strict=True):
                total += w * xj
            out.append(total - target)
        return out

    lam = [max(v, floor) for v in lam]
    y = lam
    t = 1.0
    for _ in range(iterations):
        r = residual(y)
        lam_next = []
        for j in range(m):
            gradient = 0.0
            for i in range(3):
                gradient += W[i][j] * r[i]
            lam_next.append(max(y[j] - step * gradient, floor))
        t_next = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        momentum = (t - 1.0) / t_next
        y = [a + momentum * (a - a_old) for a, a_old in zip(lam_next, lam, strict=True)]
        lam, t = lam_next, t_next
    r = residual(lam)
    return lam, math.sqrt(sum(ri * ri for ri in r))


# ------------------------------------------------------------------ one state


def tip_target(problem, T, i, u, phi):
    c, s = math.cos(T[2]), math.sin(T[2])
    px, py, nx, ny = boundary(problem.shape, u)
    r = problem.tip_radius[i]
    x, y = px + r * nx, py + r * ny
    return c * x - s * y + T[0], s * x + c * y + T[1], T[2] + phi


def state_terms(
    problem,
    weights,
    T,
    b,
    object_obstacle,
    u,
    q,
    tips,
    modes,
    slips,
    lam,
    force_iterations,
    clearance_iterations,
):
    """Residuals of one state: ``u`` (n), ``q`` (n x 3), ``tips`` n x (x, y) targets,
    ``modes``, ``slips`` (n) of the motion leaving it. Returns (terms, lam, W)."""
    shape = problem.shape
    n = len(u)
    c, s = math.cos(T[2]), math.sin(T[2])
    reach = joint_limits = joint_margin = penetration = shortfall = 0.0
    margin_c = weights.clearance_margin
    bodies = []  # per agent: four (ax, ay, bx, by, radius)
    for i in range(n):
        joints = forward_kinematics(problem.base[i], problem.links[i], q[i])
        (x0, y0), (x1, y1), (x2, y2), (x3, y3) = joints
        reach += math.sqrt((x3 - tips[i][0]) ** 2 + (y3 - tips[i][1]) ** 2)

        excess, margin = None, None
        for j in range(3):
            lo, hi = problem.joint_limits[i][j]
            e = relu(lo - q[i][j]) + relu(q[i][j] - hi)
            mj = min(q[i][j] - lo, hi - q[i][j])
            excess = e if excess is None else max(excess, e)
            margin = mj if margin is None else min(margin, mj)
        joint_limits += excess
        joint_margin += relu(weights.joint_margin_threshold - margin)

        l3, tip_r, link_r = problem.links[i][2], problem.tip_radius[i], problem.link_radius[i]
        keep = relu(l3 - tip_r) / l3
        x3c, y3c = x2 + keep * (x3 - x2), y2 + keep * (y3 - y2)

        def to_object(x, y):
            dx, dy = x - T[0], y - T[1]
            return c * dx + s * dy, -s * dx + c * dy

        clearance = None
        for (xa, ya), (xb, yb) in (
            ((x0, y0), (x1, y1)),
            ((x1, y1), (x2, y2)),
            ((x2, y2), (x3c, y3c)),
        ):
            ax, ay = to_object(xa, ya)
            bx, by = to_object(xb, yb)
            d = segment_shape_distance(shape, ax, ay, bx, by, clearance_iterations)
            clearance = d if clearance is None else min(clearance, d)
        clearance -= link_r
        penetration += relu(-clearance)
        shortfall += relu(margin_c - clearance)
        bodies.append(
            [
                (x0, y0, x1, y1, link_r),
                (x1, y1, x2, y2, link_r),
                (x2, y2, x3, y3, link_r),
                (x3, y3, x3, y3, tip_r),
            ]
        )
    penetration += relu(-object_obstacle)

    if problem.obstacles:
        for i in range(n):
            clearance = None
            for vertices in problem.obstacles:
                V = len(vertices)
                ox = sum(v[0] for v in vertices) / V
                oy = sum(v[1] for v in vertices) / V
                relative = [(vx - ox, vy - oy) for vx, vy in vertices]
                for ax, ay, bx, by, radius in bodies[i]:
                    d = (
                        segment_convex_distance(
                            lambda nx, ny, v=relative: polygon_support(v, nx, ny),
                            ax - ox,
                            ay - oy,
                            bx - ox,
                            by - oy,
                            clearance_iterations,
                        )
                        - radius
                    )
                    clearance = d if clearance is None else min(clearance, d)
            penetration += relu(-clearance)
            shortfall += relu(margin_c - clearance)

    for i in range(n):
        for j in range(i + 1, n):
            clearance = None
            for ax, ay, bx, by, ra in bodies[i]:
                for cx, cy, dx, dy, rb in bodies[j]:
                    d = segment_distance(ax, ay, bx, by, cx, cy, dx, dy) - ra - rb
                    clearance = d if clearance is None else min(clearance, d)
            penetration += relu(-clearance)
            shortfall += relu(margin_c - clearance)

    points, normals = [], []
    for i in range(n):
        px, py, nx, ny = boundary(shape, u[i])
        points.append((c * px - s * py + T[0], s * px + c * py + T[1]))
        normals.append((c * nx - s * ny, s * nx + c * ny))
    W = generator_matrix(problem, T, points, normals, modes, slips, problem.mu)
    lam, force = nnls(W, b, lam, problem.weight_floor, force_iterations)
    W_hold = generator_matrix(problem, T, points, normals, modes, slips, problem.holding_mu)
    margin = nnls(W_hold, b, lam, problem.weight_floor, force_iterations)[1]
    terms = dict(
        reach=reach,
        joint_limits=joint_limits,
        penetration=penetration,
        force=force,
        friction_margin=margin,
        clearance_shortfall=shortfall,
        joint_margin_shortfall=joint_margin,
    )
    return terms, lam, W_hold


# ---------------------------------------------------------------------- energy


def energy_terms(
    problem, weights, X, modes, lam_start, force_iterations=10, clearance_iterations=12, substeps=1
) -> dict:
    """One candidate's energy and its parts (floats), plus ``lam`` ((K+1) x 2n lists)."""
    shape = problem.shape
    n, K = len(X), len(X[0])
    per_state = isinstance(lam_start[0], list | tuple)
    kwargs = dict(force_iterations=force_iterations, clearance_iterations=clearance_iterations)
    u = list(problem.u_start)
    phi = list(problem.phi_start)
    q = [list(qi) for qi in problem.q_start]

    def column(k):
        leaving = min(k, K - 1)
        return [modes[i][leaving] for i in range(n)], [sign(X[i][leaving]) for i in range(n)]

    T = problem.poses[0]
    tips = [tip_target(problem, T, i, u[i], phi[i])[:2] for i in range(n)]
    mode_out, slip_out = column(0)
    totals, lam, W = state_terms(
        problem,
        weights,
        T,
        problem.targets[0],
        problem.object_obstacle[0],
        u,
        q,
        tips,
        mode_out,
        slip_out,
        list(lam_start[0] if per_state else lam_start),
        **kwargs,
    )
    lams = [lam]
    for k in range(K):
        T = problem.poses[k + 1]
        tips, jumps = [], 0.0
        for i in range(n):
            mode = modes[i][k]
            ds = X[i][k] if mode != FIXED else 0.0
            u_new = advance(shape, u[i], ds, substeps)
            phi_previous = phi[i]
            if mode == ROLL:
                turned = wrap(normal_angle(shape, u_new) - normal_angle(shape, u[i]))
                phi[i] = phi[i] + (ds / problem.tip_radius[i] + turned)
                # A roll beyond half a fingertip turn per step.
                jumps += relu(abs(ds) / problem.tip_radius[i] - math.pi)
            u[i] = u_new
            tx, ty, tphi = tip_target(problem, T, i, u[i], phi[i])
            q_new = inverse_kinematics_3r(problem.base[i], problem.links[i], tx, ty, tphi, q[i])
            jumps += max(
                relu(abs(a - b) - weights.joint_step) for a, b in zip(q_new, q[i], strict=True)
            )
            # Whole fingertip turns the IK lost: the contact's world turn against sum(dq).
            contact_turn = (T[2] - problem.poses[k][2]) + (phi[i] - phi_previous)
            joint_turn = sum(q_new) - sum(q[i])
            jumps += 2.0 * math.pi * abs(round((contact_turn - joint_turn) / (2.0 * math.pi)))
            q[i] = q_new
            tips.append((tx, ty))
        mode_out, slip_out = column(k + 1)
        terms, lam, W = state_terms(
            problem,
            weights,
            T,
            problem.targets[k + 1],
            problem.object_obstacle[k + 1],
            u,
            q,
            tips,
            mode_out,
            slip_out,
            list(lam_start[k + 1]) if per_state else lam,
            **kwargs,
        )
        lams.append(lam)
        terms["joint_limits"] += jumps
        for name, value in terms.items():
            totals[name] += value

    # End-of-segment grasp quality: six disturbances from the last state's W and weights.
    quality = 0.0
    b_end = problem.targets[-1]
    for axis in range(3):
        for direction in (1.0, -1.0):
            b = list(b_end)
            b[axis] = b[axis] + direction * weights.disturbance
            quality += nnls(W, b, lam, problem.weight_floor, force_iterations)[1]

    sliding = smoothness = 0.0
    for i in range(n):
        for k in range(K):
            if modes[i][k] == SLIDE:
                sliding += abs(X[i][k])
            if k > 0:
                smoothness += (X[i][k] - X[i][k - 1]) ** 2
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
            1.0 if totals[name] > VIOLATION_TOLERANCES[name] else 0.0
            for name in ("reach", "joint_limits", "penetration", "force")
        )
    )
    return dict(
        energy=energy, **totals, sliding=sliding, smoothness=smoothness, quality=quality, lam=lams
    )


def energy(
    problem, weights, X, modes, lam_start, force_iterations=10, clearance_iterations=12, substeps=1
) -> float:
    """One candidate's energy (see :func:`energy_terms`)."""
    return energy_terms(
        problem, weights, X, modes, lam_start, force_iterations, clearance_iterations, substeps
    )["energy"]


# ------------------------------------------------------------------- benchmark


def measure_rate(
    problem,
    weights,
    chains=20,
    repeats=3,
    force_iterations=10,
    clearance_iterations=12,
    substeps=1,
    seed=0,
):
    """Step evaluations per second of :func:`energy` over ``chains`` candidates (one
    candidate times one of its K steps, all terms): ``chains * K / seconds``, the median of
    ``repeats`` timed passes (conversion and candidate generation not timed). ``problem``
    and ``weights`` may be the JAX ones or this module's."""
    if not isinstance(problem, Problem):
        problem, weights = from_jax(problem, weights)
    import random

    rng = random.Random(seed)
    n, K = len(problem.base), len(problem.poses) - 1
    candidates = [
        (
            [[rng.gauss(0.0, 0.004) for _ in range(K)] for _ in range(n)],
            [[rng.randrange(3) for _ in range(K)] for _ in range(n)],
        )
        for _ in range(chains)
    ]
    lam_start = [0.0] * (2 * n)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for X, modes in candidates:
            energy(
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
    return chains * K / statistics.median(times)


if __name__ == "__main__":
    from benchmarks.problem import benchmark_problem

    problem, weights = benchmark_problem()
    print(f"pure Python, 20 candidates: {measure_rate(problem, weights):.4g} step evaluations/s")
