"""The global planner: A* over a lattice of planar object poses (MODEL.md §8).

Poses are ``(x, y, theta)`` of the object frame in the world; ``theta`` is NOT wrapped (a
turn of +pi/2 differs from one of -3 pi/2: the arms must follow the rotation).

Lattice. Anchored at the search's start: node ``(i, j, k)`` is the pose
``start + (i dxy, j dxy, k dtheta)`` with ``dxy = position_step`` and ``dtheta =
angle_step``; nodes are deduplicated by their integer index. Each node has 26 neighbours
(``{-1, 0, 1}^3`` minus 0). Nodes keep ``theta`` within :data:`THETA_MARGIN` (one half
turn) beyond the range between start and goal, which keeps the lattice finite (the reach
test already bounds ``x`` and ``y``) so that an unreachable goal exhausts it.

Metric. Edge cost and heuristic are the same metric of a pose difference,
``|delta_xy| + rotation_weight * |delta_theta|`` (m). The heuristic ``h(n) = metric(goal -
n)`` is admissible and consistent: every edge costs the metric of its own difference, and
the triangle inequality of the metric gives ``h(u) <= cost(u, v) + h(v)`` along an edge,
hence ``h(n) <=`` the cost of any path from ``n`` to the goal.

Goal. A node within one lattice step of the goal in each coordinate (``|dx|, |dy| <= dxy``,
``|dtheta| <= dtheta``) connects to the exact goal by a straight motion when that motion is
valid (and not blocked); the connection costs the metric too and the search ends when the
goal is popped from the queue, so the returned cost is optimal over lattice paths plus
one final connection.

Validity. A pose is valid (:func:`pose_valid`) when

* the object is clear of every obstacle by at least ``clearance``, measured with
  ``kernels.planar.collision.shape_polygon_distance``. Poses that a cheap separating-axis
  lower bound (the closed-form support functions along 32 uniform directions and the edge
  normals of the obstacle and of the object) already proves clear by ``clearance`` skip that
  exact call; it only ever skips poses the exact distance would accept;
* the cheap reach test holds: for every agent, some fingertip-centre position around the
  object (a boundary point pushed outward by the agent's ``tip_radius``, 64 boundary
  parameters spread evenly over ``parameter_period``) lies within the annulus
  ``[r_min, r_max]`` of ``kernels.planar.arm.reach_bounds`` around the agent's base.
  Joint limits, the arms' own collisions and force closure are left to the local planner.

A motion ``a -> b`` is the planar screw of ``kernels.lie.se2.interpolate`` (rotation taken as
given). It is valid (:func:`motion_valid`) when the poses at fractions ``k / n``,
``k = 0..n``, are valid, with ``n`` the least count for which, between consecutive samples,

* the object origin moves at most ``max_step_translation`` (along its arc),
* the object turns at most ``max_step_rotation / 2``,
* every point of the object moves at most ``s = max(clearance, MIN_POINT_STEP)``: the
  bound used is ``L + R |delta_theta|`` per unit fraction, with ``L`` the origin's arc
  length and ``R`` the object's radius about its frame origin.

So every pose along the motion is within ``s / 2`` of a sampled one, and an accepted motion
keeps the object at least ``clearance - s / 2 >= clearance / 2`` from every obstacle: it
cannot tunnel through an obstacle corner. A* checks each lattice edge the same way (one
count ``n`` for all 26 edges, that of the longest), all the candidate edges of an
expansion in one batch.

Blocked motions. ``blocked`` lists motions ``(pose_a, pose_b)`` that the local planner
failed on. In lattice units (x and y divided by ``dxy``, theta by ``dtheta``) the blocked
motion is sampled every quarter unit, each sample with the motion's direction there. A
lattice edge (or a piece, at most half a unit long, of any other motion) is *blocked* when
its midpoint lies within one lattice unit in every coordinate of some sample (the Chebyshev
ball of radius 1) and its direction has a positive dot product with that sample's
direction. So no route can advance along a blocked motion anywhere within one lattice step
of it, in any coordinate: edges crossing its tube sideways (zero or negative component along
it) stay usable, so a search started on it can leave, but the new route has to run at
least one step beside it. Zero-length blocked motions block nothing.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se2
from kernels.planar import arm as planar_arm
from kernels.planar import collision as planar_collision
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.config.settings import PlannerSettings
from reconfig.errors import ReconfigError
from reconfig.planar import model as geometry

__all__ = [
    "GlobalPath",
    "MIN_POINT_STEP",
    "THETA_MARGIN",
    "metric",
    "motion_valid",
    "pose_valid",
    "search",
    "shortcut",
]

THETA_MARGIN = math.pi
"""rad. Lattice nodes keep theta within this much beyond [min, max] of start and goal."""
MIN_POINT_STEP = 5e-4
"""m. Floor of the per-sample point displacement ``s`` when ``clearance`` is smaller."""
REACH_SAMPLES = 64
"""Boundary parameters of the cheap reach test."""
SAT_DIRECTIONS = 32
"""Uniform directions of the cheap separating-axis lower bound on clearance."""
PROGRESS_EVERY = 500
"""Expansions between calls of ``search``'s ``progress``."""
BLOCKED_SAMPLE = 0.25
"""Lattice units between the samples of a blocked motion."""
MOTION_PIECE = 0.5
"""Lattice units: longest piece of a motion tested against blocked motions."""
_EXACT_CHUNK = 16  # (pose, obstacle) pairs per call of the exact distance
_CHEAP_SMALL = 64  # poses per call of the cheap tests, small batches
_CHEAP_CHUNK = 256  # poses per call of the cheap tests (and of interpolation), large batches
_TOLERANCE = 1e-9


# --------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GlobalPath:
    """What :func:`search` found, or how far it got."""

    status: str
    """``"found"`` or ``"failed"``."""
    reason: str
    """``""`` when found; otherwise why the search failed."""
    poses: np.ndarray = field(repr=False)
    """(N, 3) world poses: from the exact start to the exact goal when found; when failed,
    from the start to the reached node closest to the goal (in the metric)."""
    cost: float
    """Path cost in the metric ``|delta_xy| + rotation_weight * |delta_theta|``, m."""
    expansions: int
    """Nodes expanded."""
    seconds: float
    """Wall time of the search, s."""

    @property
    def found(self) -> bool:
        return self.status == "found"


# --------------------------------------------------------------------------------------
# The metric
# --------------------------------------------------------------------------------------


def metric(a, b, rotation_weight: float) -> np.ndarray:
    """``|xy_b - xy_a| + rotation_weight * |theta_b - theta_a|`` (m), for poses ``(..., 3)``:
    the edge cost and the heuristic."""
    d = np.asarray(b, np.float64) - np.asarray(a, np.float64)
    return np.hypot(d[..., 0], d[..., 1]) + rotation_weight * np.abs(d[..., 2])


# --------------------------------------------------------------------------------------
# Validity kernels
# --------------------------------------------------------------------------------------


class _Arrays(NamedTuple):
    """The scene geometry the jitted tests take as arguments (a pytree). Obstacles are
    padded to ``O`` polygons of ``V`` vertices (see :func:`_pad_polygon`), so scenes that
    differ only in their numbers share compiled code."""

    shape: planar_shapes.Shape
    polygons: jax.Array  # (O, V, 2) obstacle vertices, world, CCW
    inward: jax.Array  # (O, V, 2) inward unit edge normals
    directions: jax.Array  # (D, 2) uniform unit directions
    object_normals: jax.Array  # (E, 2) object-frame outward edge normals (rounded polygon)
    ring: jax.Array  # (A, K, 2) fingertip-centre positions around the object, object frame
    bases: jax.Array  # (A, 2) agent base positions, world
    r_min: jax.Array  # (A,)
    r_max: jax.Array  # (A,)


@dataclass(frozen=True)
class _Geometry:
    arrays: _Arrays
    polygons: np.ndarray  # (O, V, 2) as in arrays, on the host
    obstacle_count: int  # real obstacles: the first ones of ``polygons``
    radius: float  # m, the object's largest distance from its frame origin
    names: tuple[str, ...]  # agent names


def _pad_polygon(vertices: np.ndarray, count: int) -> np.ndarray:
    """The same convex polygon with ``count`` vertices: midpoints of the longest edges
    inserted (collinear vertices change no distance, and no edge has zero length)."""
    v = [np.asarray(p, np.float64) for p in vertices]
    while len(v) < count:
        lengths = [np.linalg.norm(v[(i + 1) % len(v)] - v[i]) for i in range(len(v))]
        i = int(np.argmax(lengths))
        v.insert(i + 1, 0.5 * (v[i] + v[(i + 1) % len(v)]))
    return np.stack(v)


def _sat_lower(g: _Arrays, pose):
    """(O,) per obstacle a lower bound on the clearance, m: the largest separating-axis gap
    ``min_v n . v - h_obj(n)`` over the candidate directions ``n`` (each gap is at most the
    distance of disjoint convex sets; a positive one proves them disjoint)."""
    p = pose[:2]
    R = se2.rotation(pose[2])
    own = g.object_normals @ R.T

    def per_obstacle(v, n_in):
        n = jnp.concatenate([g.directions, n_in, own], axis=0)
        h_obj = jax.vmap(lambda d: planar_shapes.support(g.shape, R.T @ d))(n) + n @ p
        return jnp.max(jnp.min(n @ v.T, axis=1) - h_obj)

    return jax.vmap(per_obstacle)(g.polygons, g.inward)


def _reach_margin(g: _Arrays, poses):
    """(N, A) per agent ``max_k min(d_k - r_min, r_max - d_k)``, m, with ``d_k`` the
    distance of fingertip-centre position ``k`` from the agent's base (>= 0: reachable)."""
    c = jnp.cos(poses[:, 2])[:, None, None]
    s = jnp.sin(poses[:, 2])[:, None, None]
    rx, ry = g.ring[None, ..., 0], g.ring[None, ..., 1]
    x = poses[:, 0, None, None] + c * rx - s * ry - g.bases[None, :, None, 0]
    y = poses[:, 1, None, None] + s * rx + c * ry - g.bases[None, :, None, 1]
    d = jnp.hypot(x, y)
    return jnp.max(jnp.minimum(d - g.r_min[None, :, None], g.r_max[None, :, None] - d), axis=2)


@jax.jit
def _cheap(g: _Arrays, poses):
    """The cheap tests of a batch: ``(lower (N, O), reach margin (N, A))``."""
    return jax.vmap(_sat_lower, (None, 0))(g, poses), _reach_margin(g, poses)


_exact = jax.jit(jax.vmap(planar_collision.shape_polygon_distance, (None, 0, 0)))
_interpolate = jax.jit(jax.vmap(se2.interpolate))


def _boundary_points(shape, u):
    b = jax.vmap(lambda ui: planar_shapes.boundary(shape, ui))(u)
    return b.point, b.normal


def _geometry(scene: sc.Scene) -> _Geometry:
    key = (scene.object.shape, scene.environment.obstacles, scene.agents)
    return _geometry_for(key)


@lru_cache(maxsize=32)
def _geometry_for(key) -> _Geometry:
    shape_spec, obstacles, agents = key
    shape = geometry.object_shape(shape_spec)
    polygons = [np.asarray(o.vertices, np.float64) for o in obstacles]
    count = 4 * math.ceil(max([4] + [len(v) for v in polygons]) / 4)
    padded = [_pad_polygon(v, count) for v in polygons]
    far = np.array([[1e6, 1e6], [1e6 + 1, 1e6], [1e6, 1e6 + 1]])  # fills up to O
    padded += [_pad_polygon(far, count)] * (_bucket(len(padded), 1) - len(padded))
    stacked = np.stack(padded)
    edges = np.roll(stacked, -1, axis=1) - stacked
    inward = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    inward /= np.linalg.norm(inward, axis=-1, keepdims=True)
    angles = np.arange(SAT_DIRECTIONS) * (2 * np.pi / SAT_DIRECTIONS)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    if isinstance(shape, planar_shapes.RoundedPolygon):
        centres = np.asarray(shape.centres)
        edges = np.roll(centres, -1, axis=0) - centres
        object_normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        object_normals /= np.linalg.norm(object_normals, axis=1, keepdims=True)
        radius = float(np.max(np.linalg.norm(centres, axis=1)) + float(shape.radius))
    elif isinstance(shape, planar_shapes.Ellipse):
        object_normals = np.zeros((0, 2))
        radius = float(max(shape.a, shape.b))
    else:
        object_normals = np.zeros((0, 2))
        radius = float(shape.radius)
    period = float(planar_shapes.parameter_period(shape))
    u = np.arange(REACH_SAMPLES) * (period / REACH_SAMPLES)
    points, normals = geometry.evaluate(_boundary_points, shape, jnp.asarray(u))
    ring, bases, r_min, r_max = [], [], [], []
    for agent in agents:
        ring.append(points + agent.tip_radius * normals)
        bases.append(agent.base[:2])
        low, high = geometry.evaluate(planar_arm.reach_bounds, geometry.arm_model(agent))
        r_min.append(float(low))
        r_max.append(float(high))
    arrays = _Arrays(
        shape,
        jnp.asarray(stacked),
        jnp.asarray(inward),
        jnp.asarray(directions),
        jnp.asarray(object_normals),
        jnp.asarray(np.stack(ring)),
        jnp.asarray(np.asarray(bases, np.float64)),
        jnp.asarray(r_min),
        jnp.asarray(r_max),
    )
    return _Geometry(arrays, stacked, len(polygons), radius, tuple(a.name for a in agents))


def _bucket(n: int, least: int) -> int:
    """The padded size of a batch of ``n``: a power of two, at least ``least``."""
    return max(least, 1 << max(0, n - 1).bit_length())


def _cheap_batch(geo: _Geometry, poses: np.ndarray):
    """``(lower (N, obstacles), reach margins (N, A))``: one call for up to 64 poses, else
    calls of 256."""
    size = _CHEAP_SMALL if len(poses) <= _CHEAP_SMALL else _CHEAP_CHUNK
    lowers, margins = [], []
    for begin in range(0, len(poses), size):
        chunk = poses[begin : begin + size]
        padded = np.zeros((size, 3))
        padded[: len(chunk)] = chunk
        lower, margin = _cheap(geo.arrays, padded)
        lowers.append(np.asarray(lower)[: len(chunk), : geo.obstacle_count])
        margins.append(np.asarray(margin)[: len(chunk)])
    return np.concatenate(lowers), np.concatenate(margins)


def _exact_pairs(geo: _Geometry, poses: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """(P,) ``shape_polygon_distance`` of the object at ``poses[i]`` to obstacle
    ``obstacles[i]``, m, in chunks of ``_EXACT_CHUNK`` pairs."""
    out = np.empty(len(poses))
    for begin in range(0, len(poses), _EXACT_CHUNK):
        end = min(begin + _EXACT_CHUNK, len(poses))
        which = np.full(_EXACT_CHUNK, obstacles[begin])
        which[: end - begin] = obstacles[begin:end]
        padded = np.repeat(poses[begin : begin + 1], _EXACT_CHUNK, axis=0)
        padded[: end - begin] = poses[begin:end]
        distances = _exact(geo.arrays.shape, padded, geo.polygons[which])
        out[begin:end] = np.asarray(distances)[: end - begin]
    return out


def _valid(geo: _Geometry, poses: np.ndarray, clearance: float) -> np.ndarray:
    poses = np.asarray(poses, np.float64).reshape(-1, 3)
    valid = np.all(np.isfinite(poses), axis=1)
    if not valid.any():
        return valid
    safe = np.where(valid[:, None], poses, 0.0)
    lower, margin = _cheap_batch(geo, safe)
    valid &= np.all(margin >= 0.0, axis=1)
    rows, obstacles = np.nonzero(valid[:, None] & (lower < clearance))
    if rows.size:
        distances = _exact_pairs(geo, safe[rows], obstacles)
        too_close = np.zeros(len(poses), bool)
        too_close[rows[distances < clearance]] = True
        valid &= ~too_close
    return valid


def pose_valid(scene: sc.Scene, poses, clearance: float | None = None) -> np.ndarray:
    """(N,) bool for poses (N, 3) (or one pose (3,)): the object clear of every obstacle by
    at least ``clearance`` (default ``scene.planner.clearance``) and the cheap reach test
    passed (module docstring). Non-finite poses are invalid. Vectorised: one jitted,
    vmapped call of the cheap tests per 256 poses (64 for small batches), then one of the
    exact distance per 16 (pose, obstacle) pairs that the cheap bound cannot clear.
    Compiled once per scene structure (shape type, agent count, obstacles padded to a power
    of two of them with a multiple of 4 vertices each); the scene's arrays are cached."""
    c = scene.planner.clearance if clearance is None else float(clearance)
    return _valid(_geometry(scene), poses, c)


# --------------------------------------------------------------------------------------
# Motions
# --------------------------------------------------------------------------------------


def _arc_length(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) length of the origin's path along the screw a -> b (inf where undefined: a
    whole number of turns with a translation)."""
    dp = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    half = 0.5 * np.abs(b[:, 2] - a[:, 2])
    sine = np.sin(half)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(half < 1e-9, 1.0, half / sine)
    length = np.where(dp == 0.0, 0.0, dp * factor)
    return np.where((half >= 1e-9) & (np.abs(sine) < 1e-12) & (dp > 0), np.inf, length)


def _sample_counts(a, b, settings: PlannerSettings, radius: float) -> np.ndarray:
    """(N,) sample intervals ``n`` of each motion (module docstring); 0 where undefined."""
    length = _arc_length(a, b)
    turn = np.abs(b[:, 2] - a[:, 2])
    point_step = max(settings.clearance, MIN_POINT_STEP)
    with np.errstate(invalid="ignore"):
        n = np.maximum.reduce(
            [
                np.ones(len(a)),
                np.ceil(length / settings.max_step_translation - _TOLERANCE),
                np.ceil(turn / (0.5 * settings.max_step_rotation) - _TOLERANCE),
                np.ceil((length + radius * turn) / point_step - _TOLERANCE),
            ]
        )
    finite = np.isfinite(n) & np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    return np.where(finite, n, 0).astype(np.int64)


def _interpolate_many(a: np.ndarray, b: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``se2.interpolate(a_i, b_i, f_i)`` for rows i, in chunks of ``_CHEAP_CHUNK``."""
    out = []
    for begin in range(0, len(f), _CHEAP_CHUNK):
        rows = slice(begin, begin + _CHEAP_CHUNK)
        count = len(f[rows])
        args = [np.zeros((_CHEAP_CHUNK, 3)), np.zeros((_CHEAP_CHUNK, 3)), np.zeros(_CHEAP_CHUNK)]
        for padded, given in zip(args, (a, b, f), strict=True):
            padded[:count] = given[rows]
        out.append(np.asarray(_interpolate(*args))[:count])
    return np.concatenate(out) if out else np.zeros((0, 3))


def _motions_valid(geo, settings, a, b, include_start=True) -> np.ndarray:
    """(M,) validity of motions a_i -> b_i, all sampled poses in one batch."""
    a = np.asarray(a, np.float64).reshape(-1, 3)
    b = np.asarray(b, np.float64).reshape(-1, 3)
    counts = _sample_counts(a, b, settings, geo.radius)
    defined = counts > 0
    first = 0 if include_start else 1
    per = np.where(defined, counts + 1 - first, 0)
    owner = np.repeat(np.arange(len(a)), per)
    if owner.size == 0:
        return defined
    offsets = np.concatenate([[0], np.cumsum(per)[:-1]])
    k = np.arange(owner.size) - offsets[owner] + first
    fractions = k / counts[owner]
    poses = _interpolate_many(a[owner], b[owner], fractions)
    ok = _valid(geo, poses, settings.clearance)
    bad = np.zeros(len(a), bool)
    np.logical_or.at(bad, owner, ~ok)
    return defined & ~bad


def motion_valid(scene: sc.Scene, a, b, settings: PlannerSettings | None = None) -> bool:
    """Whether the straight motion (the screw of ``se2.interpolate``) ``a -> b`` is valid:
    :func:`pose_valid` at every sample, samples spaced as the module docstring says (at
    most ``max_step_translation`` of the origin, ``max_step_rotation / 2`` of rotation and
    ``max(clearance, MIN_POINT_STEP)`` of any object point), both ends included."""
    settings = scene.planner if settings is None else settings
    return bool(_motions_valid(_geometry(scene), settings, a, b)[0])


# --------------------------------------------------------------------------------------
# Blocked motions
# --------------------------------------------------------------------------------------


class _Blocked:
    """Samples and directions of blocked motions, in lattice units (module docstring)."""

    def __init__(self, motions, settings: PlannerSettings):
        self.unit = np.array([settings.position_step, settings.position_step, settings.angle_step])
        points, directions = [], []
        for index, motion in enumerate(motions):
            try:
                pair = np.asarray(motion, np.float64)
            except (TypeError, ValueError):
                pair = None
            if pair is None or pair.shape != (2, 3) or not np.all(np.isfinite(pair)):
                raise ReconfigError(
                    f"blocked[{index}] must be a pair of finite poses (x, y, theta); got {motion!r}"
                )
            a, b = pair
            if np.all(a == b):
                continue  # zero-length: blocks nothing
            length = float(_arc_length(a[None], b[None])[0])
            if not np.isfinite(length):
                raise ReconfigError(
                    f"blocked[{index}]: the screw from {_show(a)} to {_show(b)} is undefined "
                    "(a whole number of turns together with a translation)"
                )
            span = length / settings.position_step + abs(b[2] - a[2]) / settings.angle_step
            n = max(1, math.ceil(span / BLOCKED_SAMPLE))
            f = np.linspace(0.0, 1.0, n + 1)
            samples = _interpolate_many(
                np.repeat(a[None], n + 1, 0), np.repeat(b[None], n + 1, 0), f
            )
            lattice = samples / self.unit
            tangent = np.gradient(lattice, axis=0)
            points.append(lattice)
            directions.append(tangent)
        self.points = np.concatenate(points) if points else np.zeros((0, 3))
        self.directions = np.concatenate(directions) if directions else np.zeros((0, 3))

    def __bool__(self) -> bool:
        return len(self.points) > 0

    def pieces_blocked(self, midpoints: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(m,) whether each piece (midpoint and direction in lattice units) is blocked."""
        if not self or len(midpoints) == 0:
            return np.zeros(len(midpoints), bool)
        near = np.all(np.abs(midpoints[:, None, :] - self.points[None]) <= 1.0 + _TOLERANCE, axis=2)
        forward = directions @ self.directions.T > _TOLERANCE
        return np.any(near & forward, axis=1)

    def motion_blocked(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the screw a -> b has a blocked piece (pieces <= MOTION_PIECE units)."""
        if not self:
            return False
        length = float(_arc_length(a[None], b[None])[0])
        span = length / self.unit[0] + abs(b[2] - a[2]) / self.unit[2]
        if not np.isfinite(span):
            return True
        n = max(1, math.ceil(span / MOTION_PIECE))
        f = np.linspace(0.0, 1.0, n + 1)
        samples = _interpolate_many(np.repeat(a[None], n + 1, 0), np.repeat(b[None], n + 1, 0), f)
        lattice = samples / self.unit
        mid = 0.5 * (lattice[1:] + lattice[:-1])
        return bool(np.any(self.pieces_blocked(mid, np.diff(lattice, axis=0))))


# --------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------


def _show(pose) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in pose) + ")"


def _pose_argument(value, what: str) -> np.ndarray:
    try:
        pose = np.asarray(value, np.float64)
    except (TypeError, ValueError):
        pose = None
    if pose is None or pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ReconfigError(f"{what} must be 3 finite numbers (x, y, theta); got {value!r}")
    return pose


def _why_invalid(geo: _Geometry, scene: sc.Scene, pose: np.ndarray, clearance: float) -> str:
    """Every reason ``pose`` fails :func:`pose_valid`, joined by "; "."""
    reasons = []
    if geo.obstacle_count:
        count = geo.obstacle_count
        distances = _exact_pairs(geo, np.repeat(pose[None], count, 0), np.arange(count))
        for i, d in enumerate(distances):
            if d < 0:
                reasons.append(f"the object overlaps obstacle {i} by {-d:.3g} m")
            elif d < clearance:
                reasons.append(
                    f"the object is {d:.3g} m from obstacle {i} (clearance {clearance:g} m needed)"
                )
    g = geo.arrays
    c, s = math.cos(pose[2]), math.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    world = pose[:2] + np.einsum("akj,ij->aki", np.asarray(g.ring), R)
    d = np.linalg.norm(world - np.asarray(g.bases)[:, None, :], axis=-1)
    low, high = np.asarray(g.r_min), np.asarray(g.r_max)
    for a, name in enumerate(geo.names):
        if not np.any((d[a] >= low[a]) & (d[a] <= high[a])):
            reasons.append(
                f"agent {name!r} cannot reach the object: its fingertip centre would be "
                f"{d[a].min():.3g} to {d[a].max():.3g} m from its base, its reach is "
                f"{low[a]:.3g} to {high[a]:.3g} m"
            )
    return "; ".join(reasons) or "no reason found (numerical edge case)"


# --------------------------------------------------------------------------------------
# A*
# --------------------------------------------------------------------------------------

_OFFSETS = np.array(
    [
        (i, j, k)
        for i in (-1, 0, 1)
        for j in (-1, 0, 1)
        for k in (-1, 0, 1)
        if (i, j, k) != (0, 0, 0)
    ]
)


def search(
    scene: sc.Scene,
    start=None,
    goal=None,
    settings: PlannerSettings | None = None,
    blocked: Iterable = (),
    progress: Callable[[int], object] | None = None,
    *,
    heuristic_weight: float = 1.0,
) -> GlobalPath:
    """A* from ``start`` to ``goal`` (default: the scene object's) over the pose lattice.

    ``settings`` defaults to ``scene.planner``. ``blocked``: motions ``(pose_a, pose_b)``
    no route may run along (module docstring). ``progress(expansions)`` is called every
    :data:`PROGRESS_EVERY` expansions and once at the end. ``heuristic_weight`` scales the
    heuristic: 1 is A* (optimal), 0 is Dijkstra, above 1 weighted A* (not optimal).

    Raises :class:`ReconfigError` for bad input (a start or goal that is not 3 finite
    numbers or is not a valid pose, a malformed blocked motion) before searching. A search
    that fails returns ``status = "failed"`` with its reason and the route to the reached
    node closest to the goal. At most ``settings.max_expansions`` nodes are expanded; if the
    limit comes after a route to the goal was found but before it was proven shortest, that
    route is returned as found (valid, though possibly not the cheapest).
    """
    began = time.perf_counter()
    settings = scene.planner if settings is None else settings
    start = _pose_argument(scene.object.start if start is None else start, "search start")
    goal = _pose_argument(scene.object.goal if goal is None else goal, "search goal")
    if not (heuristic_weight >= 0 and math.isfinite(heuristic_weight)):
        raise ReconfigError(
            f"heuristic_weight must be a finite number >= 0; got {heuristic_weight!r}"
        )
    tube = _Blocked(blocked, settings)
    geo = _geometry(scene)
    clearance = settings.clearance
    for pose, what in ((start, "start"), (goal, "goal")):
        if not _valid(geo, pose[None], clearance)[0]:
            why = _why_invalid(geo, scene, pose, clearance)
            raise ReconfigError(f"search {what} {_show(pose)} is invalid: {why}")

    w = settings.rotation_weight
    unit = np.array([settings.position_step, settings.position_step, settings.angle_step])
    theta_low = min(start[2], goal[2]) - THETA_MARGIN
    theta_high = max(start[2], goal[2]) + THETA_MARGIN
    steps = _OFFSETS * unit
    edge_cost = metric(np.zeros(3), steps, w)
    counts = _sample_counts(np.zeros((26, 3)), steps, settings, geo.radius)
    n = int(counts.max())
    f = np.arange(1, n + 1) / n
    edge_samples = _interpolate_many(
        np.zeros((26 * n, 3)), np.repeat(steps, n, axis=0), np.tile(f, 26)
    ).reshape(26, n, 3)

    def pose_of(node):
        return start + np.asarray(node) * unit

    def h(poses):
        return heuristic_weight * metric(poses, goal, w)

    origin = (0, 0, 0)
    g = {origin: 0.0}
    parent: dict = {origin: None}
    closed: set = set()
    invalid: set = set()
    best_node, best_h = origin, float(metric(start, goal, w))
    counter = 0
    heap = [(float(h(start)), 0.0, counter, origin)]
    goal_cost, goal_parent = math.inf, None
    expansions = 0
    outcome = "exhausted"

    while heap:
        _, _, _, node = heapq.heappop(heap)
        if node is None:  # the goal
            outcome = "found"
            break
        if node in closed:
            continue
        if expansions >= settings.max_expansions:
            outcome = "limit"
            break
        closed.add(node)
        expansions += 1
        if progress is not None and expansions % PROGRESS_EVERY == 0:
            progress(expansions)
        here = pose_of(node)
        g_here = g[node]

        # Connect to the exact goal.
        difference = np.abs(goal - here)
        if np.all(difference <= unit + _TOLERANCE):
            total = g_here + float(metric(here, goal, w))
            if total < goal_cost - _TOLERANCE and not tube.motion_blocked(here, goal):
                if _motions_valid(geo, settings, here[None], goal[None], include_start=False)[0]:
                    goal_cost, goal_parent = total, node
                    counter += 1
                    heapq.heappush(heap, (total, -total, counter, None))

        # Neighbours worth checking.
        index = np.asarray(node) + _OFFSETS
        new_g = g_here + edge_cost
        theta = here[2] + _OFFSETS[:, 2] * unit[2]
        keep = (theta >= theta_low - _TOLERANCE) & (theta <= theta_high + _TOLERANCE)
        keys = [tuple(int(v) for v in row) for row in index]
        for e, key in enumerate(keys):
            if keep[e] and (key in closed or key in invalid or g.get(key, math.inf) <= new_g[e]):
                keep[e] = False
        if tube and keep.any():
            mid = np.asarray(node) + 0.5 * _OFFSETS + start / unit
            keep &= ~tube.pieces_blocked(mid, _OFFSETS.astype(np.float64))
        candidates = np.flatnonzero(keep)
        if candidates.size == 0:
            continue
        samples = here + edge_samples[candidates]
        ok = _valid(geo, samples.reshape(-1, 3), clearance).reshape(len(candidates), n)
        neighbour_poses = samples[:, -1]
        heuristics = h(neighbour_poses)
        for c, e in enumerate(candidates):
            key = keys[e]
            if not ok[c, -1]:
                invalid.add(key)
                continue
            if not ok[c].all():
                continue
            g[key] = float(new_g[e])
            parent[key] = node
            counter += 1
            heapq.heappush(heap, (g[key] + float(heuristics[c]), -g[key], counter, key))
            distance = float(metric(neighbour_poses[c], goal, w))
            if distance < best_h - _TOLERANCE:
                best_node, best_h = key, distance

    if progress is not None and (expansions % PROGRESS_EVERY or expansions == 0):
        progress(expansions)

    def route(node):
        nodes = []
        while node is not None:
            nodes.append(node)
            node = parent[node]
        poses = np.array([pose_of(k) for k in reversed(nodes)])
        poses[0] = start
        return poses

    if outcome == "found" or goal_parent is not None:  # at the limit, a route is still one
        poses = route(goal_parent)
        if np.max(np.abs(poses[-1] - goal)) <= _TOLERANCE:
            poses[-1] = goal
        else:
            poses = np.concatenate([poses, goal[None]])
        return GlobalPath("found", "", poses, goal_cost, expansions, time.perf_counter() - began)

    closest = (
        f"the reached pose closest to the goal, {_show(pose_of(best_node))}, is {best_h:.3g} "
        "m from it in the search metric"
    )
    if outcome == "limit":
        reason = (
            f"gave up after max_expansions={settings.max_expansions} expansions without "
            f"reaching the goal {_show(goal)}; {closest}"
        )
    else:
        reason = (
            f"A* exhausted the free lattice after {expansions} expansions: no valid path from "
            f"{_show(start)} to {_show(goal)} (object clear of obstacles by >= {clearance:g} m, "
            f"every agent within reach, theta within [{theta_low:.4g}, {theta_high:.4g}] rad"
            f"{', avoiding blocked motions' if tube else ''}); {closest}"
        )
    return GlobalPath(
        "failed",
        reason,
        route(best_node),
        float(g[best_node]),
        expansions,
        time.perf_counter() - began,
    )


# --------------------------------------------------------------------------------------
# Shortcutting
# --------------------------------------------------------------------------------------


def shortcut(
    scene: sc.Scene, poses, blocked: Iterable = (), settings: PlannerSettings | None = None
) -> np.ndarray:
    """(M, 3) a subset of ``poses`` (N, 3), first and last kept: greedy farthest-visible
    shortcutting. From each kept pose, the farthest later pose whose straight motion is
    :func:`motion_valid` and not blocked (module docstring) is kept next; when none beyond
    the next one is, the next one is kept (consecutive input poses are taken as valid
    motions, as a :func:`search` path's are). All candidate motions from one pose are
    checked in one batch."""
    settings = scene.planner if settings is None else settings
    poses = np.asarray(poses, np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3 or not np.all(np.isfinite(poses)):
        raise ReconfigError(f"shortcut needs (N, 3) finite poses; got shape {poses.shape}")
    if len(poses) <= 2:
        return poses.copy()
    tube = _Blocked(blocked, settings)
    geo = _geometry(scene)
    kept = [0]
    i = 0
    last = len(poses) - 1
    while i < last:
        targets = np.arange(last, i + 1, -1)  # farthest first
        nxt = i + 1
        if targets.size:
            ok = _motions_valid(
                geo, settings, np.repeat(poses[i][None], targets.size, 0), poses[targets], False
            )
            for j, good in zip(targets, ok, strict=True):
                if good and not tube.motion_blocked(poses[i], poses[j]):
                    nxt = int(j)
                    break
        kept.append(nxt)
        i = nxt
    return poses[kept].copy()
