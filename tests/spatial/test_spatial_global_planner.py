"""Tests of reconfig.spatial.lattice: A* over spatial object poses on synthetic
worlds (pose_valid callbacks), checked against SciPy rotations, dense resampling of the
returned paths, and a brute-force Dijkstra over an explicitly enumerated lattice.

Positions in m, poses (x, y, z, qw, qx, qy, qz) in the world frame.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import jax
import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import reconfig  # noqa: F401  (turns on float64)
from kernels.lie import se3
from reconfig.config.settings import PlannerSettings
from reconfig.errors import ReconfigError
from reconfig.spatial import lattice as sgp


@dataclass(frozen=True)
class Steps:
    position_step: float = 0.05
    rotation_step: float = math.pi / 8
    rotation_weight: float = 1.0
    max_expansions: int = 20000
    max_step_translation: float = 0.02
    max_step_rotation: float = 0.2


RADIUS = 0.1  # m, the synthetic object's radius about its origin
POINT_STEP = 0.02  # m
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def pose(position, rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    q = Rotation.from_rotvec(rotvec).as_quat(scalar_first=True)
    return np.concatenate([np.asarray(position, np.float64), q])


def reference_metric(a, b, weight) -> float:
    """Translation + weight * rotation angle, by SciPy."""
    ra = Rotation.from_quat(a[3:], scalar_first=True)
    rb = Rotation.from_quat(b[3:], scalar_first=True)
    return float(np.linalg.norm(b[:3] - a[:3]) + weight * (ra.inv() * rb).magnitude())


def path_cost(poses, weight) -> float:
    return sum(reference_metric(a, b, weight) for a, b in zip(poses[:-1], poses[1:], strict=True))


def dense(poses, per_edge=120) -> np.ndarray:
    """Poses along the path's se3 interpolation (SciPy Slerp), many per edge."""
    out = []
    f = np.linspace(0.0, 1.0, per_edge)
    for a, b in zip(poses[:-1], poses[1:], strict=True):
        rotations = Rotation.from_quat(np.stack([a[3:], b[3:]]), scalar_first=True)
        q = Slerp([0.0, 1.0], rotations)(f).as_quat(scalar_first=True)
        out.append(np.concatenate([a[:3] + f[:, None] * (b[:3] - a[:3]), q], axis=1))
    return np.concatenate(out)


class Counting:
    """A pose_valid wrapper that records its calls' batch sizes."""

    def __init__(self, test):
        self.test = test
        self.sizes: list[int] = []

    def __call__(self, poses):
        assert poses.ndim == 2 and poses.shape[1] == 7
        self.sizes.append(len(poses))
        return self.test(poses)


def free(poses):
    return np.ones(len(poses), bool)


def wall_world(shrink=0.0):
    """Invalid in the slab 0.15 < x < 0.35 unless z > 0.3 (the slab shrunk by ``shrink``)."""

    def valid(poses):
        p = poses[:, :3]
        inside = (p[:, 0] > 0.15 + shrink) & (p[:, 0] < 0.35 - shrink) & (p[:, 2] < 0.3 - shrink)
        return ~inside

    return valid


# --------------------------------------------------------------------------------------
# Kernels twins
# --------------------------------------------------------------------------------------


def test_interpolate_and_metric_agree_with_se3_and_scipy():
    rng = np.random.default_rng(0)
    a = np.concatenate([rng.normal(size=(50, 3)), Rotation.random(50, rng).as_quat()], axis=1)
    b = np.concatenate([rng.normal(size=(50, 3)), Rotation.random(50, rng).as_quat()], axis=1)
    f = rng.uniform(size=50)
    expected = np.asarray(jax.vmap(se3.interpolate)(a, b, f))
    np.testing.assert_allclose(sgp.interpolate(a, b, f), expected, atol=1e-12)
    flipped = b.copy()
    flipped[:, 3:] *= -1
    for i in range(50):
        m = reference_metric(a[i], b[i], 0.3)
        assert sgp.metric(a[i], b[i], 0.3) == pytest.approx(m, abs=1e-12)
        assert sgp.metric(a[i], flipped[i], 0.3) == pytest.approx(m, abs=1e-12)


# --------------------------------------------------------------------------------------
# Searches
# --------------------------------------------------------------------------------------


def test_free_world_takes_the_straight_route_at_metric_cost_in_power_of_two_batches():
    start, goal = pose([0, 0, 0]), pose([0.2, 0.2, 0.2])
    valid = Counting(free)
    path = sgp.SpatialLattice.over(valid, Steps(), RADIUS, POINT_STEP).search(start, goal)
    assert path.found and path.reason == ""
    assert path.cost == pytest.approx(0.2 * math.sqrt(3), abs=1e-12)
    assert path_cost(path.poses, 1.0) == pytest.approx(path.cost, abs=1e-12)
    np.testing.assert_array_equal(path.poses[0], start)
    np.testing.assert_array_equal(path.poses[-1], goal)
    # One batched call per expansion (plus the start/goal check), padded to powers of two.
    assert len(valid.sizes) <= path.expansions + 1
    assert all(n >= sgp.MIN_BATCH and n & (n - 1) == 0 for n in valid.sizes)
    short = sgp.SpatialLattice.over(free, Steps(), RADIUS, POINT_STEP).shortcut(path.poses)
    np.testing.assert_array_equal(short, np.stack([start, goal]))


def test_wall_is_routed_around_and_every_pose_along_path_and_shortcut_is_valid():
    start, goal = pose([0, 0, 0]), pose([0.5, 0, 0])
    wall = sgp.SpatialLattice.over(wall_world(), Steps(), RADIUS, POINT_STEP)
    path = wall.search(start, goal)
    assert path.found
    np.testing.assert_array_equal(path.poses[-1], goal)
    assert path.cost > 0.5 + 0.3  # it must climb over z = 0.3
    assert path_cost(path.poses, 1.0) == pytest.approx(path.cost, abs=1e-9)
    # Samples are at most POINT_STEP apart: every pose in between is valid in the slab
    # shrunk by POINT_STEP / 2 (and the lattice poses themselves in the full slab).
    guaranteed = wall_world(shrink=POINT_STEP / 2)
    assert wall_world()(path.poses).all()
    assert guaranteed(dense(path.poses)).all()
    short = wall.shortcut(path.poses)
    np.testing.assert_array_equal(short[[0, -1]], path.poses[[0, -1]])
    assert len(short) < len(path.poses)
    assert guaranteed(dense(short)).all()
    assert path_cost(short, 1.0) <= path_cost(path.poses, 1.0) + 1e-12
    # The straight motion is invalid, the shortcut's first one valid.
    assert not wall.motion_valid(start, goal)
    assert wall.motion_valid(short[0], short[1])


def test_quarter_turn_about_horizontal_axis_is_reached_exactly():
    start = pose([0, 0, 0])
    goal = pose([0.2, 0, 0], [math.pi / 2, 0, 0])
    settings = Steps(rotation_weight=0.1)
    path = sgp.SpatialLattice.over(free, settings, RADIUS, POINT_STEP).search(start, goal)
    assert path.found
    np.testing.assert_array_equal(path.poses[-1], goal)
    assert path.cost == pytest.approx(reference_metric(start, goal, 0.1), abs=1e-12)
    # The turn is made in lattice steps of pi/8.
    steps = [
        reference_metric(a, b, 1.0) for a, b in zip(path.poses[:-1], path.poses[1:], strict=True)
    ]
    assert sum(abs(s - math.pi / 8) < 1e-9 for s in steps) == 4


def test_off_lattice_goal_orientation_is_reached_by_the_goal_connection():
    start = pose([0, 0, 0])
    goal = pose([0.2, 0, 0], [0, math.radians(50), 0])
    settings = Steps(rotation_weight=0.1)
    path = sgp.SpatialLattice.over(free, settings, RADIUS, POINT_STEP).search(start, goal)
    assert path.found
    np.testing.assert_array_equal(path.poses[-1], goal)
    assert path.cost == pytest.approx(reference_metric(start, goal, 0.1), abs=1e-12)
    last = reference_metric(path.poses[-2], goal, 1.0)
    assert 0 < last <= math.pi / 8 + 0.05 + 1e-9  # one lattice cell away


# --------------------------------------------------------------------------------------
# Optimality against a brute-force Dijkstra
# --------------------------------------------------------------------------------------

GATE_STEP = 0.1
GATE_WEIGHT = 0.045


def gate_world(poses):
    """Box of lattice points (0..4, 0..2, 0..1) * 0.1 m; the plane x = 0.2 is a wall
    (cubes of half-width 0.04 m about its lattice points) except the gate points (0.2, 0.1,
    z), passable only with the object's body x axis vertical, and the gap (0.2, 0.2, 0.1),
    open to any orientation but a little longer a way round."""
    p = poses[:, :3] / GATE_STEP
    in_box = np.all((p > -0.5) & (p < np.array([4.5, 2.5, 1.5])), axis=1)
    near = np.rint(p)
    in_cube = np.all(np.abs(p - near) <= 0.4, axis=1) & (near[:, 0] == 2)
    gate = in_cube & (near[:, 1] == 1)
    gap = in_cube & (near[:, 1] == 2) & (near[:, 2] == 1)
    body_x = Rotation.from_quat(poses[:, 3:], scalar_first=True).as_matrix()[:, :, 0]
    vertical = np.abs(body_x[:, 2]) > 0.99
    return in_box & ~(in_cube & ~gate & ~gap) & ~(gate & ~vertical)


def dijkstra_cost(start, goal, step, rotation_step, weight) -> float:
    """Shortest path over the lattice enumerated explicitly: positions (0..4, 0..2, 0..1),
    orientation classes of the exponential-coordinate grid (|g| rotation_step <= pi +
    rotation_step, merged by rotation), lattice edges valid when both ends are (true of
    this world), plus goal connections from nodes within one cell of the goal."""
    limit = (math.pi + rotation_step) / rotation_step
    span = int(math.floor(limit))
    grid = [
        g
        for g in itertools.product(range(-span, span + 1), repeat=3)
        if math.sqrt(sum(v * v for v in g)) <= limit + 1e-12
    ]
    rotations = Rotation.from_rotvec(rotation_step * np.array(grid, np.float64))
    keys = [tuple(np.rint(m.ravel() * 1e6).astype(int)) for m in rotations.as_matrix()]
    class_of = {}
    quats = []
    for key, q in zip(keys, rotations.as_quat(scalar_first=True), strict=True):
        if key not in class_of:
            class_of[key] = len(quats)
            quats.append(q)
    grid_class = {g: class_of[k] for g, k in zip(grid, keys, strict=True)}
    rotation_edges = {c: set() for c in range(len(quats))}
    for g in grid:
        for axis, sign in itertools.product(range(3), (1, -1)):
            h = list(g)
            h[axis] += sign
            h = tuple(h)
            if h in grid_class and grid_class[h] != grid_class[g]:
                rotation_edges[grid_class[g]].add(grid_class[h])
    positions = list(itertools.product(range(5), range(3), range(2)))

    def pose_of(node):
        return np.concatenate([step * np.array(node[:3], np.float64), quats[node[3]]])

    nodes = [(*p, c) for p in positions for c in range(len(quats))]
    ok = dict(zip(nodes, gate_world(np.stack([pose_of(n) for n in nodes])), strict=True))
    source = (0, 0, 0, class_of[keys[grid.index((0, 0, 0))]])
    distance = {source: 0.0}
    heap = [(0.0, source)]
    best = math.inf
    while heap:
        d, node = heapq.heappop(heap)
        if d > distance[node] or d >= best:
            continue
        here = pose_of(node)
        if np.all(np.abs(here[:3] - goal[:3]) <= step + 1e-9):
            if reference_metric(here, goal, 1.0) - np.linalg.norm(here[:3] - goal[:3]) <= (
                rotation_step + 1e-9
            ):
                best = min(best, d + reference_metric(here, goal, weight))
        neighbours = []
        for offset in itertools.product((-1, 0, 1), repeat=3):
            if offset != (0, 0, 0):
                neighbours.append(
                    (*(a + b for a, b in zip(node[:3], offset, strict=True)), node[3])
                )
        neighbours += [(*node[:3], c) for c in rotation_edges[node[3]]]
        for other in neighbours:
            if not ok.get(other, False):
                continue
            nd = d + reference_metric(here, pose_of(other), weight)
            if nd < distance.get(other, math.inf) - 1e-12:
                distance[other] = nd
                heapq.heappush(heap, (nd, other))
    return best


def test_astar_cost_equals_brute_force_dijkstra_through_a_gate():
    settings = Steps(
        position_step=GATE_STEP,
        rotation_step=math.pi / 2,
        rotation_weight=GATE_WEIGHT,
        max_step_translation=0.05,
        max_step_rotation=0.4,
    )
    start, goal = pose([0, 0, 0]), pose([0.4, 0, 0])
    path = sgp.SpatialLattice.over(gate_world, settings, 0.05, 0.03).search(start, goal)
    assert path.found
    expected = dijkstra_cost(start, goal, GATE_STEP, math.pi / 2, GATE_WEIGHT)
    assert path.cost == pytest.approx(expected, abs=1e-9)
    assert path_cost(path.poses, GATE_WEIGHT) == pytest.approx(path.cost, abs=1e-9)
    # The optimum tilts the body x axis up for the gate and back (two quarter turns),
    # 0.005 m cheaper than the gap, which weighted A* (heuristic x 3) picks instead.
    assert path.cost == pytest.approx(0.2 + 0.2 * math.sqrt(2) + GATE_WEIGHT * math.pi, abs=1e-12)
    body_x = Rotation.from_quat(path.poses[:, 3:], scalar_first=True).as_matrix()[:, :, 0]
    assert np.any(np.abs(body_x[:, 2]) > 0.99)
    assert gate_world(path.poses).all()
    greedy = sgp.SpatialLattice.over(gate_world, settings, 0.05, 0.03).search(
        start, goal, heuristic_weight=3.0
    )
    assert greedy.found and greedy.cost > expected + 1e-3


# --------------------------------------------------------------------------------------
# Failures
# --------------------------------------------------------------------------------------


def enclosed_world(poses):
    """Box of lattice points (0..6)^3 * 0.1 m, only the start orientation valid; the goal
    (0.3, 0.3, 0.3) walled in by a closed Chebyshev shell 0.05..0.14 m about it."""
    p = poses[:, :3]
    in_box = np.all((p > -0.05) & (p < 0.65), axis=1)
    chebyshev = np.max(np.abs(p - 0.3), axis=1)
    shell = (chebyshev >= 0.05) & (chebyshev <= 0.14)
    upright = np.abs(poses[:, 3]) > 0.999
    return in_box & ~shell & upright


def test_enclosed_goal_exhausts_the_lattice_and_returns_the_route_to_the_closest_node():
    settings = Steps(position_step=0.1, max_step_translation=0.05)
    start, goal = pose([0, 0, 0]), pose([0.3, 0.3, 0.3])
    path = sgp.SpatialLattice.over(enclosed_world, settings, 0.05, 0.05).search(start, goal)
    assert path.status == "failed" and "exhausted" in path.reason
    # Independent flood fill over the valid positions reachable from the start.
    valid = {
        p
        for p in itertools.product(range(7), repeat=3)
        if enclosed_world(pose(np.array(p) * 0.1)[None])[0]
    }
    seen, frontier = {(0, 0, 0)}, [(0, 0, 0)]
    while frontier:
        here = frontier.pop()
        for offset in itertools.product((-1, 0, 1), repeat=3):
            there = tuple(a + b for a, b in zip(here, offset, strict=True))
            if there in valid and there not in seen:
                seen.add(there)
                frontier.append(there)
    assert path.expansions == len(seen)
    closest = min(np.linalg.norm(np.array(p) * 0.1 - 0.3) for p in seen)
    np.testing.assert_array_equal(path.poses[0], start)
    assert reference_metric(path.poses[-1], goal, 1.0) == pytest.approx(closest, abs=1e-12)
    assert enclosed_world(dense(path.poses)).all()
    assert path_cost(path.poses, 1.0) == pytest.approx(path.cost, abs=1e-9)


def test_expansion_limit_fails_cleanly_and_progress_is_reported():
    reported = []
    start, goal = pose([0, 0, 0]), pose([1.0, 0, 0])
    path = sgp.SpatialLattice.over(free, Steps(max_expansions=5), RADIUS, POINT_STEP).search(
        start, goal, progress=reported.append
    )
    assert path.status == "failed" and "max_expansions=5" in path.reason
    assert path.expansions == 5 and reported == [5]
    np.testing.assert_array_equal(path.poses[0], start)
    assert reference_metric(path.poses[-1], goal, 1.0) < 1.0


def test_invalid_start_or_goal_fails_with_reason():
    start, goal = pose([0.25, 0, 0]), pose([0.5, 0, 0])
    path = sgp.SpatialLattice.over(wall_world(), Steps(), RADIUS, POINT_STEP).search(start, goal)
    assert path.status == "failed" and "start" in path.reason and "invalid" in path.reason
    path = sgp.SpatialLattice.over(wall_world(), Steps(), RADIUS, POINT_STEP).search(goal, start)
    assert path.status == "failed" and "goal" in path.reason and "invalid" in path.reason


@pytest.mark.parametrize(
    ("start", "settings", "words"),
    [
        ([0, 0, 0, 1.0, 0.1, 0, 0], Steps(), "unit quaternion"),
        ([0, 0, 0, 1.0, 0, 0], Steps(), "shape"),
        ([0, 0, math.nan, 1.0, 0, 0, 0], Steps(), "finite"),
        ([0, 0, 0, 1.0, 0, 0, 0], Steps(position_step=-1.0), "position_step"),
        ([0, 0, 0, 1.0, 0, 0, 0], Steps(rotation_step=4.0), "rotation_step"),
        ([0, 0, 0, 1.0, 0, 0, 0], Steps(max_expansions=0), "max_expansions"),
    ],
)
def test_bad_input_raises_before_searching(start, settings, words):
    valid = Counting(free)
    with pytest.raises(ReconfigError, match=words):
        sgp.SpatialLattice.over(valid, settings, RADIUS, POINT_STEP).search(
            start, pose([0.2, 0, 0])
        )
    assert valid.sizes == []
    with pytest.raises(ReconfigError, match="point_step"):
        sgp.SpatialLattice.over(valid, Steps(), RADIUS, 0.0).search(
            pose([0, 0, 0]), pose([0.2, 0, 0])
        )
    with pytest.raises(ReconfigError, match="blocked"):
        sgp.SpatialLattice.over(valid, Steps(), RADIUS, 0.02).search(
            pose([0, 0, 0]), pose([0.2, 0, 0]), blocked=[(1, 2)]
        )
    assert valid.sizes == []


# --------------------------------------------------------------------------------------
# Blocked motions
# --------------------------------------------------------------------------------------


def test_blocked_motion_is_avoided_by_search_and_shortcut():
    settings = Steps()
    start, goal = pose([0, 0, 0]), pose([0.3, 0, 0])
    lattice = sgp.SpatialLattice.over(free, settings, RADIUS, POINT_STEP)
    straight = lattice.search(start, goal)
    assert straight.cost == pytest.approx(0.3, abs=1e-12)
    blocked = [(start, goal)]
    path = lattice.search(start, goal, blocked=blocked)
    assert path.found and path.cost > 0.3 + 1e-9
    np.testing.assert_array_equal(path.poses[-1], goal)
    # No piece of the route advances along +x within one lattice step of the blocked
    # segment (checked on short pieces of the densely resampled route).
    samples = dense(path.poses, per_edge=40)
    mid = 0.5 * (samples[1:, :3] + samples[:-1, :3])
    advance = np.diff(samples[:, 0]) > 1e-12
    beside = (np.abs(mid[:, 1]) < 0.05 - 1e-6) & (np.abs(mid[:, 2]) < 0.05 - 1e-6)
    along = (mid[:, 0] > -0.05 + 1e-6) & (mid[:, 0] < 0.35 - 1e-6)
    assert not np.any(advance & beside & along)
    short = lattice.shortcut(path.poses, blocked=blocked)
    assert len(short) > 2  # the straight start -> goal motion is blocked
    assert path_cost(short, 1.0) <= path_cost(path.poses, 1.0) + 1e-12
    assert len(lattice.shortcut(path.poses)) == 2


def test_planner_settings_work_through_their_angle_step():
    settings = PlannerSettings(position_step=0.05, angle_step=math.pi / 4)
    start, goal = pose([0, 0, 0]), pose([0.1, 0, 0], [0, 0, math.pi / 2])
    path = sgp.SpatialLattice.over(free, settings, RADIUS, POINT_STEP).search(start, goal)
    assert path.found
    np.testing.assert_array_equal(path.poses[-1], goal)
    assert path.cost == pytest.approx(reference_metric(start, goal, 0.05), abs=1e-12)
    # Samples honour max_step_rotation = 0.05 rad: a quarter turn takes >= 32 of them.
    valid = Counting(free)
    assert sgp.SpatialLattice.over(valid, settings, RADIUS, POINT_STEP).motion_valid(start, goal)
    assert valid.sizes == [64]
