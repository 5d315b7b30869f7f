"""The global planner: A* over a lattice of planar object poses (MODEL.md §8).

:class:`PlanarLattice` is the planar lattice behind the shared search loop and shortcut of
:mod:`reconfig.search` (the result a :class:`reconfig.search.GlobalPath`, its poses (N, 3)).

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
ball of radius 1) and its direction is within 60 degrees of that sample's direction
(``reconfig.search.BLOCKED_COSINE``). So no route can advance along a blocked motion
anywhere within one lattice step of it, in any coordinate: edges crossing its tube
(more than 60 degrees off it) stay usable, so a search started on it can leave, but the
new route has to run at least one step beside it. Zero-length blocked motions block
nothing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se2
from kernels.planar import arm as planar_arm
from kernels.planar import collision as planar_collision
from kernels.planar import shapes as planar_shapes
from reconfig import search as lattice_search
from reconfig.config import scene as sc
from reconfig.config.settings import PlannerSettings
from reconfig.errors import ReconfigError
from reconfig.planar import model as geometry
from reconfig.search import CUBE_MOVES, PROGRESS_EVERY, TOLERANCE, GlobalPath, show

__all__ = [
    "GlobalPath",
    "MIN_POINT_STEP",
    "PROGRESS_EVERY",
    "THETA_MARGIN",
    "PlanarLattice",
    "metric",
    "motion_valid",
    "pose_valid",
]

THETA_MARGIN = math.pi
"""rad. Lattice nodes keep theta within this much beyond [min, max] of start and goal."""
MIN_POINT_STEP = 5e-4
"""m. Floor of the per-sample point displacement ``s`` when ``clearance`` is smaller."""
REACH_SAMPLES = 64
"""Boundary parameters of the cheap reach test."""
SAT_DIRECTIONS = 32
"""Uniform directions of the cheap separating-axis lower bound on clearance."""
_EXACT_CHUNK = 16  # (pose, obstacle) pairs per call of the exact distance
_CHEAP_SMALL = 64  # poses per call of the cheap tests, small batches
_CHEAP_CHUNK = 256  # poses per call of the cheap tests (and of interpolation), large batches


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
                np.ceil(length / settings.max_step_translation - TOLERANCE),
                np.ceil(turn / (0.5 * settings.max_step_rotation) - TOLERANCE),
                np.ceil((length + radius * turn) / point_step - TOLERANCE),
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


class _Tube:
    """The planar :class:`reconfig.search.TubeGeometry`: lattice units are x and y over
    ``position_step``, theta over ``angle_step`` (module docstring)."""

    def __init__(self, settings: PlannerSettings):
        self.unit = np.array([settings.position_step, settings.position_step, settings.angle_step])

    def pair(self, motion, index: int):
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
            return None
        if not np.isfinite(float(_arc_length(a[None], b[None])[0])):
            raise ReconfigError(
                f"blocked[{index}]: the screw from {show(a)} to {show(b)} is undefined "
                "(a whole number of turns together with a translation)"
            )
        return a, b

    def span(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _arc_length(a, b) / self.unit[0] + np.abs(b[:, 2] - a[:, 2]) / self.unit[2]

    def interpolate(self, a: np.ndarray, b: np.ndarray, f: np.ndarray) -> np.ndarray:
        return _interpolate_many(a, b, f)

    def samples(self, poses: np.ndarray, a: np.ndarray, b: np.ndarray):
        lattice = poses / self.unit
        return lattice, np.gradient(lattice, axis=0)

    def near(self, midpoints: np.ndarray, points: np.ndarray) -> np.ndarray:
        return np.all(np.abs(midpoints[:, None, :] - points[None]) <= 1.0 + TOLERANCE, axis=2)

    def pieces(self, a: np.ndarray, b: np.ndarray):
        la, lb = a / self.unit, b / self.unit
        return 0.5 * (lb + la), lb - la


# --------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------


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

_OFFSETS = CUBE_MOVES  # (i, j, k) moves of the 26 neighbours


class _Anchored:
    """One search's lattice (module docstring), a :class:`reconfig.search.AnchoredLattice`:
    node ``(i, j, k)`` is the pose ``start + (i dxy, j dxy, k dtheta)``."""

    origin = (0, 0, 0)

    def __init__(
        self,
        world: PlanarLattice,
        start: np.ndarray,
        goal: np.ndarray,
        tube: lattice_search.Blocked,
    ):
        settings = world.settings
        self.geo, self.settings, self.tube = world.geometry, settings, tube
        self.start, self.goal = start, goal
        self.max_expansions = settings.max_expansions
        self.weight = settings.rotation_weight
        self.unit = np.array([settings.position_step, settings.position_step, settings.angle_step])
        self.theta_low = min(start[2], goal[2]) - THETA_MARGIN
        self.theta_high = max(start[2], goal[2]) + THETA_MARGIN
        steps = _OFFSETS * self.unit
        self.edge_cost = metric(np.zeros(3), steps, self.weight)
        counts = _sample_counts(np.zeros((26, 3)), steps, settings, self.geo.radius)
        n = int(counts.max())
        f = np.arange(1, n + 1) / n
        self.edge_samples = _interpolate_many(
            np.zeros((26 * n, 3)), np.repeat(steps, n, axis=0), np.tile(f, 26)
        ).reshape(26, n, 3)

    def pose_of(self, node) -> np.ndarray:
        return self.start + np.asarray(node) * self.unit

    def metric(self, a, b) -> np.ndarray:
        return metric(a, b, self.weight)

    def coincide(self, a: np.ndarray, b: np.ndarray) -> bool:
        return bool(np.max(np.abs(a - b)) <= TOLERANCE)

    def near_goal(self, here: np.ndarray) -> bool:
        return bool(np.all(np.abs(self.goal - here) <= self.unit + TOLERANCE))

    def neighbours(self, node, here: np.ndarray) -> lattice_search.Edges:
        index = np.asarray(node) + _OFFSETS
        theta = here[2] + _OFFSETS[:, 2] * self.unit[2]
        inside = (theta >= self.theta_low - TOLERANCE) & (theta <= self.theta_high + TOLERANCE)
        keys = [tuple(int(v) for v in row) for row in index]
        return lattice_search.Edges(keys, here + self.edge_samples[:, -1], self.edge_cost, inside)

    def edges_blocked(
        self, node, here: np.ndarray, edges: lattice_search.Edges, rows
    ) -> np.ndarray:
        if not self.tube:
            return np.zeros(len(rows), bool)
        mid = np.asarray(node) + 0.5 * _OFFSETS + self.start / self.unit
        return self.tube.pieces_blocked(mid, _OFFSETS.astype(np.float64))[rows]

    def motion_blocked(self, a: np.ndarray, b: np.ndarray) -> bool:
        return self.tube.motion_blocked(a, b)

    def edges_valid(self, here: np.ndarray, edges: lattice_search.Edges, rows, connect: bool):
        goal_ok = connect and bool(
            _motions_valid(self.geo, self.settings, here[None], self.goal[None], False)[0]
        )
        if len(rows) == 0:
            return np.zeros(0, bool), np.zeros(0, bool), goal_ok
        samples = here + self.edge_samples[rows]
        n = samples.shape[1]
        ok = _valid(self.geo, samples.reshape(-1, 3), self.settings.clearance).reshape(len(rows), n)
        return ok[:, -1], ok.all(axis=1), goal_ok

    def exhausted(self, expansions: int) -> str:
        return (
            f"A* exhausted the free lattice after {expansions} expansions: no valid path from "
            f"{show(self.start)} to {show(self.goal)} (object clear of obstacles by >= "
            f"{self.settings.clearance:g} m, every agent within reach, theta within "
            f"[{self.theta_low:.4g}, {self.theta_high:.4g}] rad"
            f"{', avoiding blocked motions' if self.tube else ''})"
        )


class PlanarLattice:
    """The planar world's pose lattice for one scene: A* search and shortcutting with the
    validity tests of the module docstring, built once (the scene's arrays, the compiled
    kernels are shared by every scene of the same structure).

    ``settings`` defaults to ``scene.planner``."""

    def __init__(self, scene: sc.Scene, settings: PlannerSettings | None = None):
        self.scene = scene
        self.settings = scene.planner if settings is None else settings
        self.geometry = _geometry(scene)

    def pose_valid(self, poses) -> np.ndarray:
        """(N,) bool for poses (N, 3) (or one pose (3,)): :func:`pose_valid` with
        ``settings.clearance``."""
        return _valid(self.geometry, poses, self.settings.clearance)

    def motion_valid(self, a, b) -> bool:
        """Whether the straight motion ``a -> b`` is valid (:func:`motion_valid`)."""
        return bool(_motions_valid(self.geometry, self.settings, a, b)[0])

    def search(
        self,
        start=None,
        goal=None,
        blocked: Iterable = (),
        progress: Callable[[int], object] | None = None,
        *,
        heuristic_weight: float = 1.0,
    ) -> GlobalPath:
        """A* from ``start`` to ``goal`` (default: the scene object's) over the pose lattice.

        ``blocked``: motions ``(pose_a, pose_b)`` no route may run along (module
        docstring). ``progress(expansions)`` is called every :data:`PROGRESS_EVERY`
        expansions and once at the end. ``heuristic_weight`` scales the heuristic: 1 is A*
        (optimal), 0 is Dijkstra, above 1 weighted A* (not optimal).

        Raises :class:`ReconfigError` for bad input (a start or goal that is not 3 finite
        numbers or is not a valid pose, a malformed blocked motion) before searching. A
        search that fails returns ``status = "failed"`` with its reason and the route to
        the reached node closest to the goal. At most ``settings.max_expansions`` nodes
        are expanded; if the limit comes after a route to the goal was found but before it
        was proven shortest, that route is returned as found (valid, though possibly not
        the cheapest).
        """
        began = time.perf_counter()
        scene = self.scene
        start = _pose_argument(scene.object.start if start is None else start, "search start")
        goal = _pose_argument(scene.object.goal if goal is None else goal, "search goal")
        heuristic_weight = lattice_search.check_heuristic_weight(heuristic_weight)
        tube = lattice_search.Blocked(blocked, _Tube(self.settings))
        clearance = self.settings.clearance
        for pose, what in ((start, "start"), (goal, "goal")):
            if not _valid(self.geometry, pose[None], clearance)[0]:
                why = _why_invalid(self.geometry, scene, pose, clearance)
                raise ReconfigError(f"search {what} {show(pose)} is invalid: {why}")
        lattice = _Anchored(self, start, goal, tube)
        return lattice_search.astar(lattice, start, goal, heuristic_weight, progress, began)

    def shortcut(self, poses, blocked: Iterable = ()) -> np.ndarray:
        """(M, 3) a subset of ``poses`` (N, 3), first and last kept: the greedy
        farthest-visible shortcut of :func:`reconfig.search.shortcut`, motions checked as
        :meth:`motion_valid` and not blocked (module docstring)."""
        poses = np.asarray(poses, np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3 or not np.all(np.isfinite(poses)):
            raise ReconfigError(f"shortcut needs (N, 3) finite poses; got shape {poses.shape}")
        if len(poses) <= 2:
            return poses.copy()
        tube = lattice_search.Blocked(blocked, _Tube(self.settings))

        def motions_valid(a, b):
            return _motions_valid(self.geometry, self.settings, a, b, False)

        return lattice_search.shortcut(poses, motions_valid, tube.motion_blocked)
