"""The global planner (A* over object poses): paths, optimality, failures, blocked motions.

Clearances are checked with an independent NumPy computation (the ellipse's boundary
sampled densely against the polygon, the screw motion written out again), not with the
code under test.
"""

import dataclasses
import heapq
import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reconfig  # noqa: F401
from reconfig.config.loading import load_scene, parse_scene
from reconfig.errors import ReconfigError
from reconfig.planar import lattice as gp
from tests import scenes
from tests.paths import ROOT

OBSTACLE_EXAMPLE = ROOT / "examples" / "three-arms-ellipse-obstacle.toml"
# The edge check guarantees clearance - s / 2 with s = clearance along every motion (module
# docstring); on the example the path keeps the full clearance, and we allow 10% less.
EDGE_LOSS = 0.1


# --------------------------------------------------------------------------------------
# Independent NumPy references
# --------------------------------------------------------------------------------------


def screw(a, b, fractions):
    """Poses along the planar screw a -> b (constant world twist), NumPy."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    f = np.asarray(fractions, float)[:, None]
    dtheta = b[2] - a[2]
    dp = b[:2] - a[:2]
    if abs(dtheta) < 1e-12:
        xy = a[:2] + f * dp
    else:
        # The pole c is fixed by the motion: R(dtheta) (a - c) + c = b.
        R = np.array([[math.cos(dtheta), -math.sin(dtheta)], [math.sin(dtheta), math.cos(dtheta)]])
        c = np.linalg.solve(np.eye(2) - R, b[:2] - R @ a[:2])
        angle = f[:, 0] * dtheta
        r = a[:2] - c
        xy = c + np.stack(
            [
                np.cos(angle) * r[0] - np.sin(angle) * r[1],
                np.sin(angle) * r[0] + np.cos(angle) * r[1],
            ],
            axis=1,
        )
    return np.concatenate([xy, a[2] + f * dtheta], axis=1)


def ellipse_points(semi_axes, poses, samples=4096):
    """(N, samples, 2) world points of the ellipse boundary at each pose."""
    a, b = semi_axes
    t = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    local = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
    poses = np.atleast_2d(poses)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = poses[:, 0, None] + c[:, None] * local[:, 0] - s[:, None] * local[:, 1]
    y = poses[:, 1, None] + s[:, None] * local[:, 0] + c[:, None] * local[:, 1]
    return np.stack([x, y], axis=-1)


def polygon_signed_distance(polygon, points):
    """Signed distance of points (..., 2) to a convex CCW polygon; negative inside."""
    V = np.asarray(polygon, float)
    E = np.roll(V, -1, axis=0) - V
    rel = points[..., None, :] - V  # (..., V, 2)
    lam = np.clip(np.sum(rel * E, axis=-1) / np.sum(E * E, axis=-1), 0.0, 1.0)
    d = np.linalg.norm(rel - lam[..., None] * E, axis=-1).min(axis=-1)
    inside = np.all(E[:, 0] * rel[..., 1] - E[:, 1] * rel[..., 0] >= 0, axis=-1)
    return np.where(inside, -d, d)


def ellipse_clearance(semi_axes, poses, polygon, samples=1024):
    """(N,) least signed distance of the ellipse's boundary (``samples`` points: within
    about 3e-6 m of the true least value at a few mm) to the polygon: their distance when
    they are disjoint, negative when they overlap, and -inf when a polygon vertex lies
    inside the ellipse."""
    poses = np.atleast_2d(poses)
    d = np.concatenate(
        [
            polygon_signed_distance(polygon, ellipse_points(semi_axes, chunk, samples)).min(1)
            for chunk in np.array_split(poses, max(1, len(poses) // 64))
        ]
    )
    a, b = semi_axes
    V = np.asarray(polygon, float)
    for i, pose in enumerate(poses):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        local = (V - pose[:2]) @ np.array([[c, -s], [s, c]])
        if np.any((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 < 1):
            d[i] = -np.inf
    return d


def path_clearance(scene, poses, per_motion=100):
    """Least independent clearance over every pose along the path's motions."""
    polygons = [o.vertices for o in scene.environment.obstacles]
    semi_axes = scene.object.shape.semi_axes
    dense = np.concatenate(
        [
            screw(a, b, np.linspace(0, 1, per_motion))
            for a, b in zip(poses[:-1], poses[1:], strict=True)
        ]
    )
    return min(ellipse_clearance(semi_axes, dense, p).min() for p in polygons)


def reach_ok(scene, poses, samples=64):
    """(N,) the cheap reach test in NumPy: every agent has a fingertip-centre position
    (boundary point pushed out by tip_radius) within [r_min, r_max] of its base."""
    a, b = scene.object.shape.semi_axes
    t = np.arange(samples) * (2 * np.pi / samples)
    point = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
    normal = np.stack([b * np.cos(t), a * np.sin(t)], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    ok = np.ones(len(poses), bool)
    for agent in scene.agents:
        links = np.asarray(agent.links)
        r_max, r_min = links.sum(), max(0.0, 2 * links.max() - links.sum())
        ring = point + agent.tip_radius * normal
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        x = poses[:, 0, None] + c[:, None] * ring[:, 0] - s[:, None] * ring[:, 1]
        y = poses[:, 1, None] + s[:, None] * ring[:, 0] + c[:, None] * ring[:, 1]
        d = np.hypot(x - agent.base[0], y - agent.base[1])
        ok &= np.any((d >= r_min) & (d <= r_max), axis=1)
    return ok


# --------------------------------------------------------------------------------------
# Scenes and searches shared by several tests
# --------------------------------------------------------------------------------------


@cache
def obstacle_scene():
    return load_scene(OBSTACLE_EXAMPLE)


@cache
def obstacle_path():
    return gp.PlanarLattice(obstacle_scene()).search()


def free_scene(goal=(0.043, 0.321, 1.0)):
    return parse_scene(scenes.with_key(scenes.ellipse_scene(), "object.goal", list(goal)))


def box(x0, y0, x1, y1):
    return {"polygon": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}


def caged_scene():
    """The ellipse in a cage open to nothing: it can shift right by 2 cm at most; the goal
    lies beyond the cage's right wall."""
    data = scenes.ellipse_scene()
    data["object"]["goal"] = [0.16, 0.30, 0.0]
    data["environment"]["obstacles"] = [
        box(-0.1, 0.228, 0.093, 0.248),
        box(-0.1, 0.352, 0.093, 0.372),
        box(-0.1, 0.228, -0.072, 0.372),
        box(0.088, 0.228, 0.093, 0.372),
    ]
    return parse_scene(data)


def coarse(scene):
    """A coarse lattice and long plan steps: few nodes and samples (fast searches)."""
    return dataclasses.replace(
        scene.planner, position_step=0.02, angle_step=math.pi / 8, max_step_rotation=0.2
    )


# --------------------------------------------------------------------------------------
# The obstacle example
# --------------------------------------------------------------------------------------


def test_straight_motion_on_the_obstacle_example_collides():
    # The check below can fail: the straight start -> goal motion sweeps through the box.
    scene = obstacle_scene()
    straight = np.array([scene.object.start, scene.object.goal])
    assert path_clearance(scene, straight) < -0.003
    assert not gp.PlanarLattice(scene).motion_valid(*straight)
    assert gp.PlanarLattice(scene).pose_valid(straight).all()


def test_obstacle_example_path_keeps_clear_of_the_box():
    scene = obstacle_scene()
    result = obstacle_path()
    assert result.found and result.status == "found" and result.reason == ""
    poses = result.poses
    assert poses.shape[1] == 3 and len(poses) >= 3
    np.testing.assert_array_equal(poses[0], scene.object.start)
    np.testing.assert_array_equal(poses[-1], scene.object.goal)
    c = scene.planner.clearance
    semi_axes, box_vertices = scene.object.shape.semi_axes, scene.environment.obstacles[0].vertices
    assert ellipse_clearance(semi_axes, poses, box_vertices).min() >= c - 1e-7
    assert path_clearance(scene, poses) >= c * (1 - EDGE_LOSS) - 1e-7
    assert reach_ok(scene, poses).all()
    cost = np.sum(gp.metric(poses[:-1], poses[1:], scene.planner.rotation_weight))
    assert result.cost == pytest.approx(cost, abs=1e-12)
    assert result.cost >= gp.metric(poses[0], poses[-1], scene.planner.rotation_weight)

    short = gp.PlanarLattice(scene).shortcut(poses)
    assert len(short) < len(poses)
    np.testing.assert_array_equal(short[0], poses[0])
    np.testing.assert_array_equal(short[-1], poses[-1])
    assert all(any(np.array_equal(p, q) for q in poses) for p in short)
    assert all(
        gp.PlanarLattice(scene).motion_valid(a, b)
        for a, b in zip(short[:-1], short[1:], strict=True)
    )
    assert path_clearance(scene, short) >= c * (1 - EDGE_LOSS) - 1e-7


def test_pose_valid_agrees_with_numpy_reference():
    scene = obstacle_scene()
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.uniform(-0.08, 0.08, 400), rng.uniform(0.22, 0.36, 400), rng.uniform(-4, 4, 400)]
    )
    c = scene.planner.clearance
    clearance = ellipse_clearance(
        scene.object.shape.semi_axes, poses, scene.environment.obstacles[0].vertices, 4096
    )
    reference = (clearance >= c) & reach_ok(scene, poses)
    got = gp.PlanarLattice(scene).pose_valid(poses)
    decided = np.abs(clearance - c) > 1e-5
    assert 50 < reference.sum() < 350  # both kinds present
    np.testing.assert_array_equal(got[decided], reference[decided])
    assert not gp.PlanarLattice(scene).pose_valid([[np.nan, 0.3, 0.0]])[0]


def test_pose_valid_does_not_recompile():
    scene = obstacle_scene()
    gp.PlanarLattice(scene).pose_valid(np.zeros((5, 3)) + scene.object.start)
    sizes = gp._cheap._cache_size(), gp._exact._cache_size()
    for n in (1, 7, 30, 64):
        gp.PlanarLattice(scene).pose_valid(np.zeros((n, 3)) + scene.object.start)
    assert (gp._cheap._cache_size(), gp._exact._cache_size()) == sizes


# --------------------------------------------------------------------------------------
# Optimality and the heuristic
# --------------------------------------------------------------------------------------


def test_astar_cost_equals_dijkstra():
    scene = obstacle_scene()
    settings_ = coarse(scene)
    astar = gp.PlanarLattice(scene, settings_).search()
    dijkstra = gp.PlanarLattice(scene, settings_).search(heuristic_weight=0.0)
    assert astar.found and dijkstra.found
    assert astar.cost == pytest.approx(dijkstra.cost, abs=1e-12)
    assert astar.expansions < dijkstra.expansions
    h = gp.metric(scene.object.start, scene.object.goal, settings_.rotation_weight)
    assert h <= astar.cost
    # The detour costs more than the straight line the box blocks.
    assert astar.cost > h + 0.005


def lattice_distances(unit, weight, radius=3):
    """Plain Dijkstra on the obstacle-free 26-connected lattice box |i|, |j|, |k| <= radius,
    from the origin: cost to every node."""
    offsets = [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)]
    offsets.remove((0, 0, 0))
    distance = {(0, 0, 0): 0.0}
    heap = [(0.0, (0, 0, 0))]
    while heap:
        d, node = heapq.heappop(heap)
        if d > distance[node]:
            continue
        for o in offsets:
            nxt = tuple(n + e for n, e in zip(node, o, strict=True))
            if max(map(abs, nxt)) > radius:
                continue
            step = math.hypot(o[0] * unit[0], o[1] * unit[0]) + weight * abs(o[2]) * unit[1]
            if d + step < distance.get(nxt, math.inf) - 1e-15:
                distance[nxt] = d + step
                heapq.heappush(heap, (d + step, nxt))
    return distance


@settings(max_examples=25, deadline=None)
@given(
    dxy=st.floats(0.001, 0.1),
    dtheta=st.floats(0.01, 1.0),
    weight=st.floats(0.0, 1.0),
    data=st.data(),
)
def test_heuristic_is_admissible_and_consistent(dxy, dtheta, weight, data):
    distance = lattice_distances((dxy, dtheta), weight)
    unit = np.array([dxy, dxy, dtheta])
    for _ in range(10):
        node = data.draw(st.tuples(*[st.integers(-3, 3)] * 3))
        h = float(gp.metric(np.zeros(3), np.asarray(node) * unit, weight))
        assert h <= distance[node] * (1 + 1e-12) + 1e-15  # admissible
        # Consistent: h(u) <= cost(u, v) + h(v) for a goal at node and every edge u -> v.
        goal = np.asarray(node) * unit
        u = np.asarray(data.draw(st.tuples(*[st.integers(-3, 3)] * 3))) * unit
        for o in gp._OFFSETS:
            v = u + o * unit
            cost = gp.metric(u, v, weight)
            assert gp.metric(u, goal, weight) <= cost + gp.metric(v, goal, weight) + 1e-15


def test_without_obstacles_cost_is_within_one_step_of_the_heuristic():
    scene = free_scene()
    result = gp.PlanarLattice(scene).search()
    assert result.found
    w = scene.planner.rotation_weight
    h = float(gp.metric(scene.object.start, scene.object.goal, w))
    step = math.sqrt(2) * scene.planner.position_step + w * scene.planner.angle_step
    assert h - 1e-12 <= result.cost <= h + step
    np.testing.assert_array_equal(result.poses[-1], scene.object.goal)
    assert reach_ok(scene, result.poses).all()
    # Without obstacles the whole path shortcuts to the straight motion.
    np.testing.assert_array_equal(
        gp.PlanarLattice(scene).shortcut(result.poses), [scene.object.start, scene.object.goal]
    )


# --------------------------------------------------------------------------------------
# Failures
# --------------------------------------------------------------------------------------


def test_caged_start_exhausts_the_lattice():
    scene = caged_scene()
    calls = []
    result = gp.PlanarLattice(scene).search(progress=calls.append)
    assert result.status == "failed" and not result.found
    assert "exhausted the free lattice" in result.reason
    assert f"after {result.expansions} expansions" in result.reason
    assert calls and calls[-1] == result.expansions
    np.testing.assert_array_equal(result.poses[0], scene.object.start)
    # The cage lets the object shift right by two lattice steps: the closest reached node.
    np.testing.assert_allclose(result.poses[-1], [0.02, 0.30, 0.0], atol=1e-12)
    assert all(
        gp.PlanarLattice(scene).motion_valid(a, b)
        for a, b in zip(result.poses[:-1], result.poses[1:], strict=True)
    )
    polygons = [o.vertices for o in scene.environment.obstacles]
    assert min(ellipse_clearance((0.06, 0.04), result.poses, p).min() for p in polygons) >= 0.005


def test_max_expansions_is_respected_and_reported():
    scene = obstacle_scene()
    limited = dataclasses.replace(scene.planner, max_expansions=5)
    result = gp.PlanarLattice(scene, limited).search()
    assert result.status == "failed"
    assert "max_expansions=5" in result.reason
    assert result.expansions == 5
    np.testing.assert_array_equal(result.poses[0], scene.object.start)
    w = scene.planner.rotation_weight
    assert gp.metric(result.poses[-1], scene.object.goal, w) < gp.metric(
        scene.object.start, scene.object.goal, w
    )


def test_progress_is_reported_every_500_expansions():
    scene = obstacle_scene()
    limited = dataclasses.replace(scene.planner, max_expansions=1001)
    calls = []
    result = gp.PlanarLattice(scene, limited).search(progress=calls.append, heuristic_weight=0.0)
    assert result.expansions == 1001
    assert calls == [500, 1000, 1001]


# --------------------------------------------------------------------------------------
# Blocked motions
# --------------------------------------------------------------------------------------


def tube_violations(poses, blocked, unit, pieces=20):
    """Pieces of the path's motions that advance along the blocked motion within one
    lattice unit of it in every coordinate (the documented rule, written out again)."""
    a, b = blocked
    along = screw(a, b, np.linspace(0, 1, 400)) / unit
    tangent = np.gradient(along, axis=0)
    bad = 0
    for p, q in zip(poses[:-1], poses[1:], strict=True):
        line = screw(p, q, np.linspace(0, 1, pieces + 1)) / unit
        mid = 0.5 * (line[1:] + line[:-1])
        direction = np.diff(line, axis=0)
        near = np.all(np.abs(mid[:, None] - along[None]) <= 1.0, axis=2)
        unit_d = direction / np.linalg.norm(direction, axis=1, keepdims=True)
        unit_t = tangent / np.linalg.norm(tangent, axis=1, keepdims=True)
        forward = unit_d @ unit_t.T > 0.5  # within 60 degrees
        bad += int(np.any(near & forward))
    return bad


def test_blocked_motion_forces_a_different_route():
    scene = free_scene(goal=(0.05, 0.30, 0.0))
    unit = np.array([0.01, 0.01, scene.planner.angle_step])
    first = gp.PlanarLattice(scene).search()
    assert first.found and first.cost == pytest.approx(0.05)
    motion = (first.poses[0], first.poses[-1])
    assert tube_violations(first.poses, motion, unit) > 0  # the check can fail

    second = gp.PlanarLattice(scene).search(blocked=[motion])
    assert second.found
    assert second.cost > first.cost + 0.01
    assert tube_violations(second.poses, motion, unit) == 0
    # The route leaves the blocked motion's tube by more than one lattice step.
    offsets = np.abs(second.poses - [0.0, 0.30, 0.0]) / unit
    assert np.max(np.maximum(offsets[:, 1], offsets[:, 2])) >= 2 - 1e-9
    short = gp.PlanarLattice(scene).shortcut(second.poses, blocked=[motion])
    assert len(short) > 2
    assert tube_violations(short, motion, unit) == 0
    assert (
        len(gp.PlanarLattice(scene).shortcut(second.poses)) == 2
    )  # unblocked: the straight motion


def test_search_can_leave_a_blocked_motion_it_starts_on():
    scene = free_scene(goal=(0.05, 0.30, 0.0))
    motion = (np.array(scene.object.start), np.array(scene.object.goal))
    result = gp.PlanarLattice(scene).search((0.02, 0.30, 0.0), blocked=[motion])
    assert result.found
    unit = np.array([0.01, 0.01, scene.planner.angle_step])
    assert tube_violations(result.poses, motion, unit) == 0


# --------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"start": (np.nan, 0.3, 0.0)}, ["search start", "3 finite numbers"]),
        ({"goal": (0.0, 0.3)}, ["search goal", "3 finite numbers"]),
        ({"start": (0.0, 0.27, 0.0)}, ["search start (0, 0.27, 0) is invalid", "overlaps"]),
        ({"start": (0.0, 0.295, 0.0)}, ["is invalid", "from obstacle 0", "clearance 0.005 m"]),
        ({"goal": (0.5, 0.3, 0.0)}, ["search goal (0.5, 0.3, 0) is invalid", "'left'", "reach"]),
        ({"blocked": [((0, 0.3, 0), (0, 0.3))]}, ["blocked[0]", "pair of finite poses"]),
        ({"heuristic_weight": -1.0}, ["heuristic_weight"]),
    ],
)
def test_bad_input_raises_a_clear_error(kwargs, words):
    with pytest.raises(ReconfigError) as error:
        gp.PlanarLattice(obstacle_scene()).search(**kwargs)
    for word in words:
        assert word in str(error.value)
