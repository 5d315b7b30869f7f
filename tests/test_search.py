"""The shared lattice A* (reconfig.search) on a toy world: an 8-connected integer grid in
the plane with walls, checked against a brute-force Dijkstra; its failure reasons, its
progress calls and the greedy shortcut. Poses (x, y) in m, one lattice unit = 1 m."""

from __future__ import annotations

import heapq
import math
import time

import numpy as np
import pytest

from reconfig import search
from reconfig.errors import ReconfigError

MOVES = [(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0)]


class Grid:
    """An :class:`reconfig.search.AnchoredLattice` over cells ``(i, j)`` of ``0..size-1``
    squared, anchored at ``start``; ``walls``: invalid cells. An edge is valid when both
    its end cells are (its midpoint is not tested)."""

    origin = (0, 0)

    def __init__(self, start, goal, walls=(), size=8, max_expansions=10_000, blocked=()):
        self.start, self.goal = np.asarray(start, float), np.asarray(goal, float)
        self.walls, self.size = set(walls), size
        self.max_expansions = max_expansions
        self.blocked = set(blocked)  # directed edges (cell, cell) that are blocked

    def valid(self, pose) -> bool:
        cell = tuple(int(v) for v in np.rint(pose))
        return all(0 <= v < self.size for v in cell) and cell not in self.walls

    def pose_of(self, node) -> np.ndarray:
        return self.start + np.asarray(node, float)

    def metric(self, a, b):
        d = np.asarray(b, float) - np.asarray(a, float)
        return np.hypot(d[..., 0], d[..., 1])

    def coincide(self, a, b) -> bool:
        return bool(np.max(np.abs(a - b)) <= search.TOLERANCE)

    def near_goal(self, here) -> bool:
        return bool(np.all(np.abs(self.goal - here) <= 1 + search.TOLERANCE))

    def neighbours(self, node, here) -> search.Edges:
        keys = [(node[0] + i, node[1] + j) for i, j in MOVES]
        ends = here + np.asarray(MOVES, float)
        return search.Edges(keys, ends, self.metric(here, ends), np.ones(len(keys), bool))

    def edges_blocked(self, node, here, edges, rows):
        return np.array([(node, edges.keys[r]) in self.blocked for r in rows], bool)

    def motion_blocked(self, a, b) -> bool:
        return False

    def edges_valid(self, here, edges, rows, connect):
        ok = np.array([self.valid(edges.ends[r]) for r in rows], bool)
        return ok, ok.copy(), connect and self.valid(self.goal)

    def exhausted(self, expansions: int) -> str:
        return f"exhausted after {expansions} expansions"


def run(grid: Grid, weight=1.0, progress=None) -> search.GlobalPath:
    return search.astar(grid, grid.start, grid.goal, weight, progress, time.perf_counter())


def dijkstra(grid: Grid) -> float:
    """Cheapest lattice path plus one goal connection, over the explicit grid."""
    distance = {grid.origin: 0.0}
    heap = [(0.0, grid.origin)]
    best = math.inf
    while heap:
        d, node = heapq.heappop(heap)
        if d > distance[node]:
            continue
        here = grid.pose_of(node)
        if grid.near_goal(here):
            best = min(best, d + float(grid.metric(here, grid.goal)))
        for i, j in MOVES:
            other = (node[0] + i, node[1] + j)
            if not grid.valid(grid.pose_of(other)) or (node, other) in grid.blocked:
                continue
            nd = d + math.hypot(i, j)
            if nd < distance.get(other, math.inf) - 1e-12:
                distance[other] = nd
                heapq.heappush(heap, (nd, other))
    return best


WALL = [(3, j) for j in range(0, 7)]  # a wall at x = 3 with a gap at the top


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_astar_cost_equals_dijkstra_around_a_wall(weight):
    grid = Grid((0, 0), (6.0, 0.5), WALL)
    path = run(grid, weight)
    assert path.found and path.reason == ""
    assert path.cost == pytest.approx(dijkstra(grid), abs=1e-12)
    np.testing.assert_array_equal(path.poses[0], grid.start)
    np.testing.assert_array_equal(path.poses[-1], grid.goal)  # off the lattice: appended
    assert all(grid.valid(p) for p in path.poses[:-1])
    steps = np.sum(grid.metric(path.poses[:-1], path.poses[1:]))
    assert steps == pytest.approx(path.cost, abs=1e-12)


def test_dijkstra_expands_more_than_astar():
    grid = Grid((0, 0), (6.0, 0.0), WALL)
    assert run(grid, 1.0).expansions < run(grid, 0.0).expansions


def test_goal_on_the_lattice_is_reached_exactly():
    grid = Grid((0, 0), (5.0, 5.0))
    path = run(grid)
    assert path.cost == pytest.approx(5 * math.sqrt(2), abs=1e-12)
    assert len(path.poses) == 6  # the goal node replaced by the exact goal, not appended


def test_blocked_edges_force_a_detour():
    free = run(Grid((0, 0), (4.0, 0.0)))
    blocked = [((i, 0), (i + 1, 0)) for i in range(4)]
    grid = Grid((0, 0), (4.0, 0.0), blocked=blocked)
    detour = run(grid)
    assert detour.found and detour.cost > free.cost + 0.5
    assert detour.cost == pytest.approx(dijkstra(grid), abs=1e-12)


def test_walled_in_goal_exhausts_and_returns_the_closest_route():
    walls = [(i, 3) for i in range(8)]
    grid = Grid((0, 0), (0.0, 6.0), walls)
    calls = []
    path = run(grid, progress=calls.append)
    assert path.status == "failed" and not path.found
    assert path.expansions == 3 * 8  # every reachable cell
    assert path.reason.startswith(f"exhausted after {path.expansions} expansions; ")
    assert "the reached pose closest to the goal, (0, 2), is 4 m" in path.reason
    np.testing.assert_array_equal(path.poses[-1], [0.0, 2.0])
    assert calls == [path.expansions]


def test_expansion_limit_and_progress():
    grid = Grid((0, 0), (0.0, 6.0), [(i, 3) for i in range(8)], size=2000, max_expansions=1001)
    grid.walls = {(i, 3) for i in range(2000)}
    calls = []
    path = run(grid, 0.0, progress=calls.append)
    assert path.status == "failed" and path.expansions == 1001
    assert "gave up after max_expansions=1001 expansions" in path.reason
    assert calls == [500, 1000, 1001]


def test_heuristic_weight_is_checked():
    assert search.check_heuristic_weight(2) == 2.0
    for bad in (-1.0, math.inf, math.nan, "x", None):
        with pytest.raises(ReconfigError, match="heuristic_weight"):
            search.check_heuristic_weight(bad)


def test_shortcut_keeps_the_farthest_visible_pose():
    poses = np.array([[0.0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [3, 2]])

    def motions_valid(a, b):  # visible when the motion stays on y = 0 or on x = 2
        return (a[:, 1] == b[:, 1]) | ((a[:, 0] == 2) & (b[:, 0] == 2))

    np.testing.assert_array_equal(
        search.shortcut(poses, motions_valid, lambda a, b: False), poses[[0, 2, 4, 5]]
    )
    np.testing.assert_array_equal(
        search.shortcut(poses, lambda a, b: np.ones(len(a), bool), lambda a, b: False),
        poses[[0, 5]],
    )
    # A blocked farthest motion falls back to a nearer one.
    blocked = lambda a, b: bool(b[0] == 3)  # noqa: E731
    kept = search.shortcut(poses, lambda a, b: np.ones(len(a), bool), blocked)
    np.testing.assert_array_equal(kept, poses[[0, 4, 5]])
    np.testing.assert_array_equal(search.shortcut(poses[:2], motions_valid, blocked), poses[:2])
