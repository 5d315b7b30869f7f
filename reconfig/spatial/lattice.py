"""The spatial global planner: A* over a lattice of spatial object poses (MODEL.md §8).

Poses are 7-vectors ``(x, y, z, qw, qx, qy, qz)`` of the object frame in the world:
position in m, then a unit quaternion, scalar first (as in ``kernels.lie.se3``). The search
loop and the shortcut are the shared ones of :mod:`reconfig.search` (the result a
:class:`reconfig.search.GlobalPath`, its poses (N, 7)); this module is the spatial lattice
behind them, :class:`SpatialLattice`. The lattice knows nothing of the scene's geometry:
validity is a callback ``pose_valid(poses (N, 7)) -> (N,) bool``: for a scene the jitted
:func:`pose_validity`, built once per lattice; :meth:`SpatialLattice.over` takes any other
(synthetic worlds in tests).

Settings. Any object with the attributes ``position_step`` (m), ``rotation_step`` (rad,
in ``(0, pi)``; when it has none, its ``angle_step`` is used, so
:class:`reconfig.config.settings.PlannerSettings` works as it is), ``rotation_weight`` (m/rad,
>= 0), ``max_expansions`` (integer >= 1), ``max_step_translation`` (m) and
``max_step_rotation`` (rad).

Metric. ``metric(a, b) = |p_b - p_a| + rotation_weight * angle(q_a, q_b)`` (m), with the
rotation angle in ``[0, pi]`` (q and -q are the same rotation). Both terms are metrics
(Euclidean distance; the geodesic distance of SO(3)), so their weighted sum is one and
satisfies the triangle inequality.

Lattice. Anchored at the start. A node is ``(i, j, k, o)``: position ``p_start + (i, j, k)
position_step`` and orientation class ``o``. Orientations are a grid in exponential
coordinates of the start's body frame: grid point ``g`` (3 integers) is the orientation
``q_start exp(rotation_step g)`` (rotation vector in the start's body axes, right-multiplied),
for every ``g`` with ``rotation_step |g| <= pi + rotation_step``. The ball of radius ``pi``
already covers SO(3); the rim of one more step puts a grid point within ``rotation_step``
(angle) of every orientation, so that every goal orientation has nodes to connect from.
Orientations are deduplicated by a quantised key, the rotation matrix rounded to
:data:`ORIENTATION_KEY_TOLERANCE` (a sign-free form of the quaternion: ``q`` and ``-q``
share it): grid points of the same rotation (``r`` and ``r - 2 pi r / |r|``, near the rim)
form one class, whose neighbours are those of all its grid points. Each node's neighbours
are the 26 position moves ``{-1, 0, 1}^3 - 0`` at the same orientation and the rotation
moves ``g +- e_x, e_y, e_z`` at the same position (no combined moves: one costs no less in
the metric than its two parts done one after the other). Quarter turns about a start body
axis (with ``rotation_step = pi / 2 / k``) are grid points, so such goals lie on the
lattice.

Why not steps right-multiplied at each node (body axes of the current orientation): two
body-axis rotations other than quarter or half turns generate a dense, infinite subgroup
of SO(3), so deduplication almost never merges and the orientations reached within ``n``
rotation moves grow exponentially in ``n``; A* then drowns in orientations whenever a
detour costs more than a few rotation moves. The exponential-coordinate grid is finite
(about ``4.2 (pi / rotation_step + 1)^3`` classes) and its rotation moves commute.

Bounds. Orientations are finite (above); positions are bounded only where ``pose_valid``
bounds them. The search ends when the goal is popped, when no node is left (the valid
lattice is exhausted, possible only in a bounded world), or after ``max_expansions``
expansions.

Heuristic. ``h(n) = metric(n, goal)`` is admissible and consistent: every edge (lattice
or goal connection) costs the metric of its own pose difference, so the triangle
inequality gives ``h(u) <= cost(u, v) + h(v)`` along every edge and, summed along a path,
``h(n) <=`` the cost of any path from ``n`` to the goal.

Goal. A node within one ``position_step`` of the goal position in every coordinate and
within ``rotation_step`` (angle) of the goal orientation connects to the exact goal by a
straight motion when that motion is valid and not blocked; it costs the metric too. The
search ends when the goal is popped from the queue, so the returned cost is optimal over
lattice paths plus one final connection.

Motions. The motion ``a -> b`` is ``kernels.lie.se3.interpolate``: position linear, rotation by
slerp on the short arc (computed here in NumPy, with the same formulas). It is sampled at
fractions ``k / n`` with ``n`` the least count for which, between consecutive samples,
the origin moves at most ``max_step_translation``, the object turns at most
``max_step_rotation``, and every object point moves at most ``point_step``: the bound used
is ``|delta_p| + point_radius * angle`` per unit fraction (the rotation is about a fixed
axis at constant rate, and a chord is shorter than its arc), ``point_radius`` being the
object's radius about its frame origin. So every pose along an accepted motion has every
object point within ``point_step / 2`` of its place in a sampled, valid pose. A* checks the
samples of all candidate edges of an expansion (and of its goal connection) in ONE call of
``pose_valid``; every call pads its batch (repeating its first pose) to a power of two,
at least :data:`MIN_BATCH`, so a jitted callback compiles for a few sizes only.

Blocked motions. ``blocked`` lists motions ``(pose_a, pose_b)`` that the local planner
failed on. In lattice units (positions divided by ``position_step``, angles by
``rotation_step``) a blocked motion is sampled every :data:`BLOCKED_SAMPLE` unit of its
length ``|delta_p| / position_step + angle / rotation_step``; its direction is the 6-vector
``(delta_p / position_step, omega_world / rotation_step)``, ``omega_world`` its (constant)
world rotation vector. A lattice edge (or a piece, at most :data:`MOTION_PIECE` unit long,
of any other motion) is *blocked* when its midpoint lies within one unit of some sample
(each position coordinate within 1, the rotation between them within 1) and its direction
is within 60 degrees of the blocked motion's (``reconfig.search.BLOCKED_COSINE``). So no
route advances along a blocked motion within one lattice step of it; moves across it
(more than 60 degrees off it) stay usable, so a search started on it can leave it.
Zero-length blocked motions block nothing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels.spatial.energy import object_clearance
from reconfig import search as lattice_search
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.search import (
    BLOCKED_SAMPLE,
    CUBE_MOVES,
    MOTION_PIECE,
    PROGRESS_EVERY,
    TOLERANCE,
    GlobalPath,
    show,
)
from reconfig.spatial import model as sg
from reconfig.spatial.robot_model import scene_robots

__all__ = [
    "BLOCKED_SAMPLE",
    "GlobalPath",
    "MIN_BATCH",
    "MOTION_PIECE",
    "ORIENTATION_KEY_TOLERANCE",
    "POINT_STEP",
    "PROGRESS_EVERY",
    "SpatialLattice",
    "interpolate",
    "metric",
    "pose_validity",
]

PoseValid = Callable[[np.ndarray], np.ndarray]

ORIENTATION_KEY_TOLERANCE = 1e-6
"""Rotation-matrix entries are rounded to this for the orientation key (dimensionless)."""
MIN_BATCH = 32
"""Smallest padded batch of a ``pose_valid`` call; batches are padded to powers of two."""
UNIT_TOLERANCE = 1e-6
"""Largest accepted ``| |q| - 1 |`` of an input quaternion (it is then normalised)."""

_GRID_STEPS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))


# --------------------------------------------------------------------------------------
# Quaternions (NumPy, batched over leading axes; scalar first)
# --------------------------------------------------------------------------------------


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a b`` (rotation b, then a), (..., 4)."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + np.cross(av, bv)
    return np.concatenate([w, v], axis=-1)


def _quat_conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _exp_quat(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation vectors (..., 3), rad (``se3.exp_quat``)."""
    angle2 = np.sum(rotvec * rotvec, axis=-1, keepdims=True)
    small = angle2 < 1e-16
    angle = np.sqrt(np.where(small, 1.0, angle2))
    scale = np.where(small, 0.5 - angle2 / 48.0, np.sin(0.5 * angle) / angle)
    w = np.where(small, 1.0 - angle2 / 8.0, np.cos(0.5 * angle))
    return np.concatenate([w, scale * rotvec], axis=-1)


def _log_quat(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3), angle in ``[0, pi]``, of unit quaternions (``se3.log_quat``)."""
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    small = s < 1e-12
    scale = np.where(small, 2.0 / np.where(small, q[..., :1], 1.0), angle / np.where(small, 1.0, s))
    return scale * q[..., 1:]


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad, in ``[0, pi]``) of the rotation from quaternions ``a`` to ``b`` (...,)."""
    relative = _quat_multiply(_quat_conjugate(a), b)
    return 2.0 * np.arctan2(np.linalg.norm(relative[..., 1:], axis=-1), np.abs(relative[..., 0]))


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of one unit quaternion."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _orientation_key(q: np.ndarray) -> tuple[int, ...]:
    """The dedup key of an orientation: its rotation matrix rounded (sign-free)."""
    entries = np.rint(_quat_to_matrix(q).ravel() / ORIENTATION_KEY_TOLERANCE)
    return tuple(int(v) for v in entries)


def interpolate(a, b, fraction) -> np.ndarray:
    """Poses (M, 7) between ``a`` (M, 7) and ``b`` (M, 7) at ``fraction`` (M,): position
    linear, rotation by slerp on the short arc; NumPy twin of ``kernels.lie.se3.interpolate``."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    f = np.asarray(fraction, np.float64)[..., None]
    qa, qb = a[..., 3:], b[..., 3:]
    qb = np.where(np.sum(qa * qb, axis=-1, keepdims=True) < 0, -qb, qb)
    delta = _log_quat(_quat_multiply(_quat_conjugate(qa), qb))
    q = _quat_multiply(qa, _exp_quat(f * delta))
    return np.concatenate([a[..., :3] + f * (b[..., :3] - a[..., :3]), q], axis=-1)


def metric(a, b, rotation_weight: float) -> np.ndarray:
    """``|p_b - p_a| + rotation_weight * angle(q_a, q_b)`` (m; angle in rad, ``[0, pi]``)
    for poses (..., 7): the edge cost and the heuristic."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    translation = np.linalg.norm(b[..., :3] - a[..., :3], axis=-1)
    return translation + rotation_weight * _rotation_angle(a[..., 3:], b[..., 3:])


# --------------------------------------------------------------------------------------
# Arguments
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Steps:
    """The checked numbers the planner runs on."""

    position_step: float  # m
    rotation_step: float  # rad
    rotation_weight: float  # m/rad
    max_expansions: int
    max_step_translation: float  # m
    max_step_rotation: float  # rad
    point_radius: float  # m
    point_step: float  # m


def _setting(settings, name: str, low: float, strict: bool, high: float = math.inf) -> float:
    if not hasattr(settings, name):
        raise ReconfigError(f"settings has no attribute {name!r} (the spatial planner needs it)")
    return _number(getattr(settings, name), f"settings.{name}", low, strict, high)


def _number(value, name: str, low: float, strict: bool, high: float = math.inf) -> float:
    """``value`` as a float checked to lie above ``low`` (and below ``high``)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    above = number > low if strict else number >= low
    if not (above and number < high and math.isfinite(number)):
        bound = f"> {low:g}" if strict else f">= {low:g}"
        upper = f" and < {high:g}" if math.isfinite(high) else ""
        raise ReconfigError(f"{name} must be a finite number {bound}{upper}; got {value!r}")
    return number


def _steps(settings, point_radius, point_step) -> _Steps:
    """Checked settings; raises :class:`ReconfigError` naming the bad one."""
    rotation_name = "rotation_step" if hasattr(settings, "rotation_step") else "angle_step"
    if not hasattr(settings, rotation_name):
        raise ReconfigError("settings has neither 'rotation_step' nor 'angle_step' (rad)")
    expansions = getattr(settings, "max_expansions", None)
    if isinstance(expansions, bool) or not isinstance(expansions, (int, np.integer)):
        raise ReconfigError(f"settings.max_expansions must be an integer >= 1; got {expansions!r}")
    if expansions < 1:
        raise ReconfigError(f"settings.max_expansions must be >= 1; got {expansions!r}")
    return _Steps(
        position_step=_setting(settings, "position_step", 0.0, True),
        rotation_step=_setting(settings, rotation_name, 0.0, True, math.pi),
        rotation_weight=_setting(settings, "rotation_weight", 0.0, False),
        max_expansions=int(expansions),
        max_step_translation=_setting(settings, "max_step_translation", 0.0, True),
        max_step_rotation=_setting(settings, "max_step_rotation", 0.0, True),
        point_radius=_number(point_radius, "point_radius", 0.0, False),
        point_step=_number(point_step, "point_step", 0.0, True),
    )


def _poses_argument(value, what: str) -> np.ndarray:
    """(N, 7) finite poses with unit quaternions (normalised), or ReconfigError."""
    try:
        poses = np.array(value, np.float64)
    except (TypeError, ValueError):
        poses = None
    if poses is None or poses.ndim != 2 or poses.shape[1] != 7:
        shape = None if poses is None else poses.shape
        raise ReconfigError(
            f"{what} must be poses (N, 7) = (x, y, z, qw, qx, qy, qz); got shape {shape}"
        )
    if not np.all(np.isfinite(poses)):
        raise ReconfigError(f"{what} must be finite; got a NaN or infinity")
    norms = np.linalg.norm(poses[:, 3:], axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > UNIT_TOLERANCE)
    if bad.size:
        raise ReconfigError(
            f"{what}: the quaternion of row {int(bad[0])} has norm {norms[bad[0]]:.6g}; "
            f"a unit quaternion (norm within {UNIT_TOLERANCE:g} of 1) is needed"
        )
    poses[:, 3:] /= norms[:, None]
    return poses


def _pose_argument(value, what: str) -> np.ndarray:
    try:
        pose = np.array(value, np.float64)
    except (TypeError, ValueError):
        pose = None
    if pose is None or pose.shape != (7,):
        shape = None if pose is None else pose.shape
        raise ReconfigError(
            f"{what} must be one pose (7,) = (x, y, z, qw, qx, qy, qz); got shape {shape}"
        )
    return _poses_argument(pose[None], what)[0]


# --------------------------------------------------------------------------------------
# Validity
# --------------------------------------------------------------------------------------


def _bucket(n: int) -> int:
    """Padded size of a batch of ``n``: a power of two, at least MIN_BATCH."""
    return max(MIN_BATCH, 1 << max(0, n - 1).bit_length())


def _check_poses(pose_valid: PoseValid, poses: np.ndarray) -> np.ndarray:
    """(N,) ``pose_valid`` of poses (N, 7), in one call padded to a bucketed size."""
    n = len(poses)
    if n == 0:
        return np.zeros(0, bool)
    padded = np.repeat(poses[:1], _bucket(n), axis=0)
    padded[:n] = poses
    result = np.asarray(pose_valid(padded))
    if result.shape != (len(padded),):
        raise ReconfigError(
            f"pose_valid must return one bool per pose, shape ({len(padded)},); "
            f"got shape {result.shape}"
        )
    return result[:n].astype(bool)


def _sample_counts(a: np.ndarray, b: np.ndarray, steps: _Steps) -> np.ndarray:
    """(M,) sample intervals ``n`` of motions a -> b (module docstring), >= 1."""
    translation = np.linalg.norm(b[:, :3] - a[:, :3], axis=1)
    angle = _rotation_angle(a[:, 3:], b[:, 3:])
    n = np.maximum.reduce(
        [
            np.ones(len(a)),
            np.ceil(translation / steps.max_step_translation - TOLERANCE),
            np.ceil(angle / steps.max_step_rotation - TOLERANCE),
            np.ceil((translation + steps.point_radius * angle) / steps.point_step - TOLERANCE),
        ]
    )
    return n.astype(np.int64)


def _motion_samples(a, b, steps: _Steps, include_start: bool):
    """``(poses (K, 7), owner (K,))``: the samples of motions a_i -> b_i (M, 7), fraction 1
    included, fraction 0 when ``include_start``; ``owner`` is the motion of each."""
    counts = _sample_counts(a, b, steps)
    first = 0 if include_start else 1
    per = counts + 1 - first
    owner = np.repeat(np.arange(len(a)), per)
    offsets = np.concatenate([[0], np.cumsum(per)[:-1]])
    k = np.arange(owner.size) - offsets[owner] + first
    return interpolate(a[owner], b[owner], k / counts[owner]), owner


def _motions_ok(pose_valid, a, b, steps: _Steps, include_start: bool) -> np.ndarray:
    """(M,) whether every sample of each motion a_i -> b_i is valid, in one call."""
    if len(a) == 0:
        return np.zeros(0, bool)
    samples, owner = _motion_samples(a, b, steps, include_start)
    ok = _check_poses(pose_valid, samples)
    bad = np.zeros(len(a), bool)
    np.logical_or.at(bad, owner, ~ok)
    return ~bad


# --------------------------------------------------------------------------------------
# Blocked motions
# --------------------------------------------------------------------------------------


def _directions(a: np.ndarray, b: np.ndarray, steps: _Steps) -> np.ndarray:
    """(M, 6) lattice-unit directions ``(delta_p / position_step, omega_world /
    rotation_step)`` of motions a -> b."""
    qb = np.where(np.sum(a[:, 3:] * b[:, 3:], axis=1, keepdims=True) < 0, -b[:, 3:], b[:, 3:])
    omega_world = _log_quat(_quat_multiply(qb, _quat_conjugate(a[:, 3:])))
    return np.concatenate(
        [(b[:, :3] - a[:, :3]) / steps.position_step, omega_world / steps.rotation_step], axis=1
    )


def _span(a: np.ndarray, b: np.ndarray, steps: _Steps) -> np.ndarray:
    """(M,) length of motions in lattice units."""
    translation = np.linalg.norm(b[:, :3] - a[:, :3], axis=1)
    return translation / steps.position_step + _rotation_angle(a[:, 3:], b[:, 3:]) / (
        steps.rotation_step
    )


class _Tube:
    """The spatial :class:`reconfig.search.TubeGeometry` (module docstring): sample points
    are ``(p / position_step, q)`` (7,), directions 6-vectors."""

    def __init__(self, steps: _Steps):
        self.steps = steps

    def pair(self, motion, index: int):
        try:
            pair = np.array(motion, np.float64)
        except (TypeError, ValueError):
            pair = None
        if pair is None or pair.shape != (2, 7):
            raise ReconfigError(f"blocked[{index}] must be a pair of poses (2, 7); got {motion!r}")
        a, b = _poses_argument(pair, f"blocked[{index}]")
        if _span(a[None], b[None], self.steps)[0] <= TOLERANCE:
            return None
        return a, b

    def span(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _span(a, b, self.steps)

    def interpolate(self, a: np.ndarray, b: np.ndarray, f: np.ndarray) -> np.ndarray:
        return interpolate(a, b, f)

    def samples(self, poses: np.ndarray, a: np.ndarray, b: np.ndarray):
        points = np.concatenate([poses[:, :3] / self.steps.position_step, poses[:, 3:]], axis=1)
        return points, np.repeat(_directions(a[None], b[None], self.steps), len(poses), 0)

    def near(self, midpoints: np.ndarray, points: np.ndarray) -> np.ndarray:
        units = midpoints[:, None, :3] / self.steps.position_step - points[None, :, :3]
        near = np.all(np.abs(units) <= 1.0 + TOLERANCE, axis=2)
        angles = _rotation_angle(midpoints[:, None, 3:], points[None, :, 3:])
        return near & (angles <= self.steps.rotation_step * (1.0 + TOLERANCE))

    def pieces(self, a: np.ndarray, b: np.ndarray):
        return interpolate(a, b, np.full(len(a), 0.5)), _directions(a, b, self.steps)


# --------------------------------------------------------------------------------------
# A*
# --------------------------------------------------------------------------------------


class _Orientations:
    """The orientation classes of the lattice (module docstring): grid points ``g`` (3
    ints), rotation vectors ``r = rotation_step g`` in the start's body frame with ``|r| <=
    pi + rotation_step``, orientation ``q_start exp(r)``; grid points of the same rotation
    (only possible for ``|r| >= pi - rotation_step``) form one class."""

    def __init__(self, start_quaternion: np.ndarray, rotation_step: float):
        self.start = start_quaternion
        self.step = rotation_step
        self.radius = math.pi + rotation_step
        self.quaternions: list[np.ndarray] = []
        self.grid_points: list[list[tuple[int, int, int]]] = []
        self.index: dict[tuple[int, ...], int] = {}
        self.neighbours: dict[int, list[int]] = {}
        self.of_grid((0, 0, 0))

    def _inside(self, g) -> bool:
        return self.step * math.sqrt(g[0] ** 2 + g[1] ** 2 + g[2] ** 2) <= self.radius + 1e-12

    def of_grid(self, g: tuple[int, int, int]) -> int:
        """The class number of grid point ``g`` (inside the ball)."""
        q = _quat_multiply(self.start, _exp_quat(self.step * np.asarray(g, np.float64)))
        key = _orientation_key(q)
        found = self.index.get(key)
        if found is not None:
            return found
        q = q / np.linalg.norm(q)
        self.quaternions.append(-q if q[0] < 0 else q)
        self.grid_points.append(self._aliases(q))
        self.index[key] = len(self.quaternions) - 1
        return len(self.quaternions) - 1

    def _aliases(self, q: np.ndarray) -> list[tuple[int, int, int]]:
        """Every grid point in the ball whose orientation is ``q``: ``r = (theta + 2 pi m) u``
        for the relative rotation's angle ``theta`` and axis ``u``, m = 0 or -1."""
        relative = _log_quat(_quat_multiply(_quat_conjugate(self.start), q))
        theta = float(np.linalg.norm(relative))
        if theta < 1e-12:
            return [(0, 0, 0)]
        axis = relative / theta
        points = []
        for angle in (theta, theta - 2 * math.pi):
            units = angle * axis / self.step
            g = tuple(int(v) for v in np.rint(units))
            if np.max(np.abs(units - g)) < 1e-6 and self._inside(g):
                points.append(g)
        return points

    def of(self, number: int) -> list[int]:
        """Class numbers of the neighbours of class ``number``: the grid points one step
        along +-x, +-y, +-z (start body axes) from any of its grid points, inside the ball."""
        found = self.neighbours.get(number)
        if found is None:
            found = []
            for g in self.grid_points[number]:
                for d in _GRID_STEPS:
                    h = (g[0] + d[0], g[1] + d[1], g[2] + d[2])
                    if self._inside(h):
                        n = self.of_grid(h)
                        if n != number and n not in found:
                            found.append(n)
            self.neighbours[number] = found
        return found


class _Anchored:
    """One search's lattice (module docstring), a :class:`reconfig.search.AnchoredLattice`:
    node ``(i, j, k, o)`` is the position ``p_start + (i, j, k) position_step`` with
    orientation class ``o``."""

    origin = (0, 0, 0, 0)

    def __init__(
        self,
        world: SpatialLattice,
        start: np.ndarray,
        goal: np.ndarray,
        tube: lattice_search.Blocked,
    ):
        self.world, self.steps, self.tube = world, world.steps, tube
        self.start, self.goal = start, goal
        self.max_expansions = world.steps.max_expansions
        self.orientations = _Orientations(start[3:], world.steps.rotation_step)
        self.step_lengths = world.steps.position_step * np.linalg.norm(CUBE_MOVES, axis=1)

    def pose_of(self, node) -> np.ndarray:
        position = self.start[:3] + self.steps.position_step * np.asarray(node[:3], np.float64)
        return np.concatenate([position, self.orientations.quaternions[node[3]]])

    def metric(self, a, b) -> np.ndarray:
        return metric(a, b, self.steps.rotation_weight)

    def coincide(self, a: np.ndarray, b: np.ndarray) -> bool:
        return float(metric(a, b, 1.0)) <= TOLERANCE

    def near_goal(self, here: np.ndarray) -> bool:
        goal, steps = self.goal, self.steps
        near = np.all(np.abs(goal[:3] - here[:3]) <= steps.position_step + TOLERANCE)
        return bool(near and _rotation_angle(here[3:], goal[3:]) <= steps.rotation_step + TOLERANCE)

    def neighbours(self, node, here: np.ndarray) -> lattice_search.Edges:
        """The 26 position moves, then the rotations (6, or up to 12 for a class of two
        grid points, fewer at the ball's rim)."""
        i, j, k, o = node
        keys = [(i + int(a), j + int(b), k + int(c), o) for a, b, c in CUBE_MOVES]
        keys += [(i, j, k, int(n)) for n in self.orientations.of(o)]
        targets = np.empty((len(keys), 7))
        targets[:26, :3] = here[:3] + self.steps.position_step * CUBE_MOVES
        targets[:26, 3:] = here[3:]
        targets[26:, :3] = here[:3]
        if len(keys) > 26:
            targets[26:, 3:] = [self.orientations.quaternions[key[3]] for key in keys[26:]]
        turns = self.steps.rotation_weight * _rotation_angle(here[3:], targets[26:, 3:])
        costs = np.concatenate([self.step_lengths, turns])
        return lattice_search.Edges(keys, targets, costs, np.ones(len(keys), bool))

    def edges_blocked(
        self, node, here: np.ndarray, edges: lattice_search.Edges, rows
    ) -> np.ndarray:
        if not self.tube:
            return np.zeros(len(rows), bool)
        a = np.repeat(here[None], len(rows), 0)
        return self.tube.pieces_blocked(*self.tube.geometry.pieces(a, edges.ends[rows]))

    def motion_blocked(self, a: np.ndarray, b: np.ndarray) -> bool:
        return self.tube.motion_blocked(a, b)

    def edges_valid(self, here: np.ndarray, edges: lattice_search.Edges, rows, connect: bool):
        """All the samples of the edges and of the goal connection in ONE ``pose_valid``
        call."""
        ends = edges.ends[rows]
        if connect:
            ends = np.concatenate([ends, self.goal[None]])
        samples, owner = _motion_samples(
            np.repeat(here[None], len(ends), 0), ends, self.steps, include_start=False
        )
        ok = _check_poses(self.world.valid, samples)
        motion_ok = np.ones(len(ends), bool)
        np.logical_and.at(motion_ok, owner, ok)
        end_ok = ok[np.flatnonzero(np.diff(np.append(owner, len(ends))))]  # last sample each
        goal_ok = connect and bool(motion_ok[-1])
        return end_ok[: len(rows)], motion_ok[: len(rows)], goal_ok

    def exhausted(self, expansions: int) -> str:
        return (
            f"A* exhausted the valid lattice after {expansions} expansions: no valid path from "
            f"{show(self.start)} to {show(self.goal)}"
            f"{' avoiding blocked motions' if self.tube else ''}"
        )


# --------------------------------------------------------------------------------------
# The scene's validity test
# --------------------------------------------------------------------------------------

POINT_STEP = 0.005  # m: how far any object point moves between A* validity samples


def pose_validity(scene: sc.Scene):
    """``valid(poses (N, 7)) -> (N,) bool``: the object clears every obstacle by
    ``planner.clearance`` and every arm's base is within its reach (plus the object's
    radius and the tip's) of the object's centre (``SceneRobots.tip_reach``: a DH arm's
    ``sum hypot(a, d)``, a URDF robot's joint origins along the path to the tip)."""
    obstacles = sg.obstacles(scene)
    points = jnp.asarray(sg.object_points(scene.object.shape))
    robots = scene_robots(scene)
    tips = [robots.tip_reach(i) for i in range(len(scene.agents))]
    bases = jnp.asarray(np.stack([root for root, _ in tips]))
    reach = jnp.asarray(
        [
            r + a.tip_radius + sg.bounding_radius(scene.object.shape)
            for (_, r), a in zip(tips, scene.agents, strict=True)
        ]
    )
    clearance = scene.planner.clearance

    @jax.jit
    def valid(poses):
        clear = jax.vmap(lambda T: object_clearance(obstacles, points, T))(poses)
        centres = poses[:, :3]
        near = jnp.linalg.norm(centres[:, None] - bases[None], axis=2) <= reach[None]
        return (clear >= clearance) & jnp.all(near, axis=1)

    return lambda poses: np.asarray(valid(jnp.asarray(poses, jnp.float64)))


# --------------------------------------------------------------------------------------
# The spatial world's lattice
# --------------------------------------------------------------------------------------


class SpatialLattice:
    """The spatial world's pose lattice for one scene: A* search and shortcutting (module
    docstring) with :func:`pose_validity` (compiled once here), the object's
    ``sg.bounding_radius`` as ``point_radius`` and :data:`POINT_STEP`. ``settings``
    defaults to ``scene.planner``; :meth:`over` builds one on a synthetic world.

    Raises :class:`ReconfigError` for bad settings."""

    def __init__(self, scene: sc.Scene, settings=None):
        settings = scene.planner if settings is None else settings
        valid = pose_validity(scene)
        self._configure(scene, valid, settings, sg.bounding_radius(scene.object.shape), POINT_STEP)

    @classmethod
    def over(cls, pose_valid: PoseValid, settings, point_radius, point_step) -> SpatialLattice:
        """A lattice without a scene: ``pose_valid(poses (N, 7)) -> (N,) bool``;
        ``point_radius`` (m): the object's radius about its frame origin; ``point_step``
        (m): how far any object point may move between validity samples. Its searches
        need an explicit start and goal."""
        lattice = cls.__new__(cls)
        lattice._configure(None, pose_valid, settings, point_radius, point_step)
        return lattice

    def _configure(self, scene, pose_valid: PoseValid, settings, point_radius, point_step):
        self.steps = _steps(settings, point_radius, point_step)
        self.scene = scene
        self.valid = pose_valid

    def pose_valid(self, poses) -> np.ndarray:
        """(N,) bool for poses (N, 7) (or one pose (7,)): the validity test, in one padded
        call."""
        return _check_poses(self.valid, np.asarray(poses, np.float64).reshape(-1, 7))

    def motion_valid(self, a, b) -> bool:
        """Whether the straight motion ``a -> b`` (poses (7,), ``kernels.lie.se3.interpolate``)
        is valid: the validity test at every sample (module docstring), both ends included.
        Raises :class:`ReconfigError` for bad poses."""
        a = _pose_argument(a, "motion_valid start")
        b = _pose_argument(b, "motion_valid end")
        return bool(_motions_ok(self.valid, a[None], b[None], self.steps, True)[0])

    def search(
        self,
        start=None,
        goal=None,
        blocked: Iterable = (),
        progress: Callable[[int], object] | None = None,
        *,
        heuristic_weight: float = 1.0,
    ) -> GlobalPath:
        """A* from ``start`` to ``goal`` (poses (7,); default: the scene object's) over the
        spatial pose lattice (module docstring).

        ``blocked``: motions ``(pose_a, pose_b)`` no route may run along.
        ``progress(expansions)`` is called every :data:`PROGRESS_EVERY` expansions and once
        at the end. ``heuristic_weight`` scales the heuristic: 1 is A* (optimal), 0 is
        Dijkstra, above 1 weighted A* (faster, not optimal; in 6 dimensions plain A*
        expands every node cheaper than the optimum, which is many when rotations are cheap
        in the metric).

        Raises :class:`ReconfigError` for bad input (a pose that is not 7 finite numbers
        with a unit quaternion, a malformed blocked motion) before calling the validity
        test. A search that fails returns ``status = "failed"`` with its reason (start or
        goal invalid, the valid lattice exhausted, the expansion limit) and the route to the
        reached node closest to the goal in the metric. If the limit comes after a route to
        the goal was found but before it was proven shortest, that route is returned as
        found.
        """
        began = time.perf_counter()
        if start is None and self.scene is not None:
            start = self.scene.object.start
        if goal is None and self.scene is not None:
            goal = self.scene.object.goal
        start = _pose_argument(start, "search start")
        goal = _pose_argument(goal, "search goal")
        tube = lattice_search.Blocked(blocked, _Tube(self.steps))
        heuristic_weight = lattice_search.check_heuristic_weight(heuristic_weight)
        ends_valid = _check_poses(self.valid, np.stack([start, goal]))
        for pose, what, ok in ((start, "start", ends_valid[0]), (goal, "goal", ends_valid[1])):
            if not ok:
                reason = f"the search {what} {show(pose)} is invalid (pose_valid is false there)"
                seconds = time.perf_counter() - began
                return GlobalPath("failed", reason, start[None].copy(), 0.0, 0, seconds)
        lattice = _Anchored(self, start, goal, tube)
        return lattice_search.astar(lattice, start, goal, heuristic_weight, progress, began)

    def shortcut(self, poses, blocked: Iterable = ()) -> np.ndarray:
        """(M, 7) a subset of ``poses`` (N, 7), first and last kept: the greedy
        farthest-visible shortcut of :func:`reconfig.search.shortcut`, motions checked as
        :meth:`motion_valid` and not blocked; all candidate motions from one pose in one
        call of the validity test. By the triangle inequality the result is never longer in
        the metric."""
        poses = _poses_argument(poses, "shortcut poses")
        tube = lattice_search.Blocked(blocked, _Tube(self.steps))

        def motions_valid(a, b):
            return _motions_ok(self.valid, a, b, self.steps, False)

        return lattice_search.shortcut(poses, motions_valid, tube.motion_blocked)
