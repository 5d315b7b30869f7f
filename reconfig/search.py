"""The lattice A* search and the greedy shortcut, for every world (MODEL.md §8).

Dimension-free: a world (planar, spatial) anchors its pose lattice at the search's start
and goal and hands it to :func:`astar` as an :class:`AnchoredLattice`; it knows its poses
(``(d,)`` arrays in the world frame), nodes (hashable keys), edges, metric and validity.
This module owns what both worlds share: the A* loop (the queue, closed and invalid sets,
the goal connection, progress callbacks, the expansion limit), the failure reasons and the
route to the reached node closest to the goal, and the farthest-visible shortcut.

Queue order. Entries are ``(f, -g, counter, node)``: lowest ``f = g + heuristic_weight
h`` first, among equal ``f`` the deepest, then the oldest. The goal is the node ``None``,
pushed with ``f = g`` once a connection to it is valid; the search ends when it is popped,
so with ``heuristic_weight = 1`` and a consistent heuristic the returned cost is optimal
over lattice paths plus one final connection.

Units: costs and heuristics are in the world's metric (m); times in s.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from reconfig.errors import ReconfigError

__all__ = [
    "BLOCKED_SAMPLE",
    "CUBE_MOVES",
    "MOTION_PIECE",
    "PROGRESS_EVERY",
    "TOLERANCE",
    "AnchoredLattice",
    "Blocked",
    "Edges",
    "GlobalPath",
    "TubeGeometry",
    "astar",
    "check_heuristic_weight",
    "show",
    "shortcut",
]

PROGRESS_EVERY = 500
"""Expansions between calls of ``search``'s ``progress``."""
BLOCKED_SAMPLE = 0.25
"""Lattice units between the samples of a blocked motion."""
MOTION_PIECE = 0.5
"""Lattice units: longest piece of a motion tested against blocked motions."""
BLOCKED_COSINE = 0.5
"""A piece runs along a blocked motion when their directions (lattice units) are within
60 degrees. (Any positive dot product, 90 degrees, blocks half of all directions per
failed motion: two or three failures from one pose left A* no way out at all.)"""
CUBE_MOVES = np.array(
    [
        (i, j, k)
        for i in (-1, 0, 1)
        for j in (-1, 0, 1)
        for k in (-1, 0, 1)
        if (i, j, k) != (0, 0, 0)
    ]
)
"""(26, 3) the moves ``{-1, 0, 1}^3 - 0`` of a three-coordinate lattice, in this order."""
TOLERANCE = 1e-9
"""Slack of the search's comparisons (m in costs, lattice units in positions)."""


# --------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GlobalPath:
    """What a lattice search found, or how far it got."""

    status: str
    """``"found"`` or ``"failed"``."""
    reason: str
    """``""`` when found; otherwise why the search failed."""
    poses: np.ndarray = field(repr=False)
    """(N, d) world poses: from the exact start to the exact goal when found; when failed,
    from the start to the reached node closest to the goal (in the metric)."""
    cost: float
    """Path cost in the world's metric (translation + rotation_weight * rotation), m."""
    expansions: int
    """Nodes expanded."""
    seconds: float
    """Wall time of the search, s."""

    @property
    def found(self) -> bool:
        return self.status == "found"


# --------------------------------------------------------------------------------------
# The lattice interface
# --------------------------------------------------------------------------------------


class Edges(NamedTuple):
    """The lattice edges out of one node."""

    keys: list
    """(E,) hashable keys of the neighbours."""
    ends: np.ndarray
    """(E, d) end pose of each edge; the heuristic is measured from it."""
    costs: np.ndarray
    """(E,) edge costs in the metric, m."""
    inside: np.ndarray
    """(E,) bool: the neighbour lies within the lattice's bounds."""


class AnchoredLattice(Protocol):
    """One search's pose lattice, anchored at its start and goal (poses ``(d,)``),
    together with the blocked motions the search must avoid."""

    origin: Hashable
    """Key of the start node."""
    max_expansions: int
    """Expansion limit, >= 1."""

    def pose_of(self, node) -> np.ndarray:
        """(d,) world pose of a node."""
        ...

    def metric(self, a, b) -> np.ndarray:
        """The edge cost and heuristic between poses ``(..., d)``, m."""
        ...

    def coincide(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether poses ``a`` and ``b`` are the same pose (within ``TOLERANCE``)."""
        ...

    def near_goal(self, here: np.ndarray) -> bool:
        """Whether a node at ``here`` may connect to the exact goal."""
        ...

    def neighbours(self, node, here: np.ndarray) -> Edges:
        """The edges out of ``node`` (at pose ``here``)."""
        ...

    def edges_blocked(self, node, here: np.ndarray, edges: Edges, rows) -> np.ndarray:
        """(len(rows),) whether edges ``rows`` run along a blocked motion."""
        ...

    def motion_blocked(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight motion ``a -> b`` runs along a blocked motion."""
        ...

    def edges_valid(self, here: np.ndarray, edges: Edges, rows, connect: bool):
        """``(end_ok (C,), motion_ok (C,), goal_ok)`` for the ``C`` edges ``rows`` and, when
        ``connect``, the straight motion ``here -> goal`` (``goal_ok`` False otherwise):
        whether the end pose is valid, whether every sample after ``here`` is."""
        ...

    def exhausted(self, expansions: int) -> str:
        """The first part of the failure reason when no node is left to expand."""
        ...


# --------------------------------------------------------------------------------------
# Blocked motions
# --------------------------------------------------------------------------------------


class TubeGeometry(Protocol):
    """How a world measures motions in lattice units for :class:`Blocked`."""

    def pair(self, motion, index: int):
        """``(a, b)`` the checked poses (d,) of ``blocked[index]``, or None when it is of
        zero length (it blocks nothing); raises :class:`ReconfigError` for a bad one."""
        ...

    def span(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(M,) length of the motions ``a_i -> b_i`` in lattice units (inf: undefined)."""
        ...

    def interpolate(self, a: np.ndarray, b: np.ndarray, f: np.ndarray) -> np.ndarray:
        """(M, d) poses at fractions ``f_i`` of the motions ``a_i -> b_i``."""
        ...

    def samples(self, poses: np.ndarray, a: np.ndarray, b: np.ndarray):
        """``(points (K, U), directions (K, D))``: the samples ``poses`` (K, d) of the
        blocked motion ``a -> b`` as :meth:`near` takes them, and the motion's direction at
        each, in lattice units."""
        ...

    def near(self, midpoints: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(m, S) whether each piece's midpoint lies within one lattice unit of each
        sample point."""
        ...

    def pieces(self, a: np.ndarray, b: np.ndarray):
        """``(midpoints (M, ...), directions (M, D))`` of the short motions ``a_i -> b_i``
        as :meth:`near` and the dot product with sample directions take them."""
        ...


class Blocked:
    """Motions no route may run along, sampled every :data:`BLOCKED_SAMPLE` lattice unit:
    a piece of motion (a lattice edge, or a piece at most :data:`MOTION_PIECE` unit long of
    any other motion) is blocked when its midpoint is near a sample (``geometry.near``)
    and its direction is within 60 degrees of the blocked motion's there (cosine above
    :data:`BLOCKED_COSINE`)."""

    def __init__(self, motions, geometry: TubeGeometry):
        self.geometry = geometry
        points, directions = [], []
        for index, motion in enumerate(motions):
            pair = geometry.pair(motion, index)
            if pair is None:
                continue  # zero-length: blocks nothing
            a, b = pair
            n = max(1, math.ceil(geometry.span(a[None], b[None])[0] / BLOCKED_SAMPLE))
            f = np.linspace(0.0, 1.0, n + 1)
            poses = geometry.interpolate(
                np.repeat(a[None], n + 1, 0), np.repeat(b[None], n + 1, 0), f
            )
            sampled, tangent = geometry.samples(poses, a, b)
            points.append(sampled)
            directions.append(tangent)
        self.points = np.concatenate(points) if points else np.zeros((0, 0))
        self.directions = _unit_rows(np.concatenate(directions)) if directions else np.zeros((0, 0))
        """(S, D) unit directions of the blocked motions at their samples."""

    def __bool__(self) -> bool:
        return len(self.points) > 0

    def pieces_blocked(self, midpoints: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(m,) whether each piece (midpoint and direction, as ``geometry.pieces`` gives
        them) is blocked."""
        if not self or len(midpoints) == 0:
            return np.zeros(len(midpoints), bool)
        near = self.geometry.near(midpoints, self.points)
        forward = _unit_rows(directions) @ self.directions.T > BLOCKED_COSINE
        return np.any(near & forward, axis=1)

    def motion_blocked(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the motion a -> b has a blocked piece (pieces <= MOTION_PIECE units);
        an undefined motion (infinite span) counts as blocked."""
        if not self:
            return False
        span = self.geometry.span(a[None], b[None])[0]
        if not np.isfinite(span):
            return True
        poses = _along(self.geometry, a, b, max(1, math.ceil(span / MOTION_PIECE)))
        return bool(np.any(self.pieces_blocked(*self.geometry.pieces(poses[:-1], poses[1:]))))


def _unit_rows(directions: np.ndarray) -> np.ndarray:
    """Each row scaled to unit length (a zero row stays zero: it runs along nothing)."""
    norms = np.linalg.norm(directions, axis=1, keepdims=True)
    return np.divide(directions, norms, out=np.zeros_like(directions), where=norms > TOLERANCE)


def _along(geometry: TubeGeometry, a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, d) poses at fractions ``k / n``, ``k = 0..n``, of the motion ``a -> b``."""
    f = np.linspace(0.0, 1.0, n + 1)
    return geometry.interpolate(np.repeat(a[None], n + 1, 0), np.repeat(b[None], n + 1, 0), f)


# --------------------------------------------------------------------------------------
# Arguments and messages
# --------------------------------------------------------------------------------------


def show(pose) -> str:
    """A pose for messages: ``(v0, v1, ...)`` with 4 significant digits."""
    return "(" + ", ".join(f"{float(v):.4g}" for v in pose) + ")"


def check_heuristic_weight(value) -> float:
    """``value`` as a float >= 0, or :class:`ReconfigError`."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (number >= 0 and math.isfinite(number)):
        raise ReconfigError(f"heuristic_weight must be a finite number >= 0; got {value!r}")
    return number


# --------------------------------------------------------------------------------------
# A*
# --------------------------------------------------------------------------------------


def astar(
    lattice: AnchoredLattice,
    start: np.ndarray,
    goal: np.ndarray,
    heuristic_weight: float,
    progress: Callable[[int], object] | None,
    began: float,
) -> GlobalPath:
    """A* from ``start`` to ``goal`` over ``lattice`` (module docstring); both poses
    already checked valid. ``progress(expansions)`` is called every
    :data:`PROGRESS_EVERY` expansions and once at the end; ``began`` is the
    ``time.perf_counter()`` the reported time counts from.

    A search that fails returns ``status = "failed"`` with its reason and the route to the
    reached node closest to the goal. At most ``lattice.max_expansions`` nodes are
    expanded; if the limit comes after a route to the goal was found but before it was
    proven shortest, that route is returned as found (valid, though possibly not the
    cheapest)."""
    origin = lattice.origin
    g = {origin: 0.0}
    parent: dict = {origin: None}
    closed: set = set()
    invalid: set = set()
    best_node, best_h = origin, float(lattice.metric(start, goal))
    counter = 0
    heap = [(heuristic_weight * best_h, 0.0, counter, origin)]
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
        if expansions >= lattice.max_expansions:
            outcome = "limit"
            break
        closed.add(node)
        expansions += 1
        if progress is not None and expansions % PROGRESS_EVERY == 0:
            progress(expansions)
        here = lattice.pose_of(node)
        g_here = g[node]

        # The connection to the exact goal.
        connect = False
        if lattice.near_goal(here):
            total = g_here + float(lattice.metric(here, goal))
            connect = total < goal_cost - TOLERANCE and not lattice.motion_blocked(here, goal)

        # Neighbours worth checking.
        edges = lattice.neighbours(node, here)
        new_g = g_here + edges.costs
        keep = np.array(edges.inside, bool)
        for e, key in enumerate(edges.keys):
            if keep[e] and (key in closed or key in invalid or g.get(key, math.inf) <= new_g[e]):
                keep[e] = False
        if keep.any():
            rows = np.flatnonzero(keep)
            keep[rows] &= ~lattice.edges_blocked(node, here, edges, rows)
        candidates = np.flatnonzero(keep)
        if candidates.size == 0 and not connect:
            continue
        end_ok, motion_ok, goal_ok = lattice.edges_valid(here, edges, candidates, connect)

        if connect and goal_ok:
            goal_cost, goal_parent = total, node
            counter += 1
            heapq.heappush(heap, (total, -total, counter, None))
        distances = lattice.metric(edges.ends[candidates], goal)
        for c, e in enumerate(candidates):
            key = edges.keys[e]
            if not end_ok[c]:
                invalid.add(key)
                continue
            if not motion_ok[c]:
                continue
            g[key] = float(new_g[e])
            parent[key] = node
            counter += 1
            heapq.heappush(
                heap, (g[key] + heuristic_weight * float(distances[c]), -g[key], counter, key)
            )
            if distances[c] < best_h - TOLERANCE:
                best_node, best_h = key, float(distances[c])

    if progress is not None and (expansions % PROGRESS_EVERY or expansions == 0):
        progress(expansions)

    def route(last) -> np.ndarray:
        nodes = []
        while last is not None:
            nodes.append(last)
            last = parent[last]
        poses = np.array([lattice.pose_of(n) for n in reversed(nodes)])
        poses[0] = start
        return poses

    if outcome == "found" or goal_parent is not None:  # at the limit, a route is still one
        poses = route(goal_parent)
        if lattice.coincide(poses[-1], goal):
            poses[-1] = goal
        else:
            poses = np.concatenate([poses, goal[None]])
        return GlobalPath("found", "", poses, goal_cost, expansions, time.perf_counter() - began)

    closest = (
        f"the reached pose closest to the goal, {show(lattice.pose_of(best_node))}, is "
        f"{best_h:.3g} m from it in the search metric"
    )
    if outcome == "limit":
        reason = (
            f"gave up after max_expansions={lattice.max_expansions} expansions without "
            f"reaching the goal {show(goal)}; {closest}"
        )
    else:
        reason = f"{lattice.exhausted(expansions)}; {closest}"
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
    poses: np.ndarray,
    motions_valid: Callable[[np.ndarray, np.ndarray], np.ndarray],
    motion_blocked: Callable[[np.ndarray, np.ndarray], bool],
) -> np.ndarray:
    """(M, d) a subset of checked ``poses`` (N, d), first and last kept: greedy
    farthest-visible shortcutting. From each kept pose, the farthest later pose whose
    straight motion is valid and not blocked is kept next; when none beyond the next one
    is, the next one is kept (consecutive input poses are taken as valid motions, as a
    search path's are). ``motions_valid(a (M, d), b (M, d)) -> (M,) bool`` checks all the
    candidate motions from one pose in one batch (their start poses excluded);
    ``motion_blocked(a, b)`` tells a blocked one."""
    if len(poses) <= 2:
        return poses.copy()
    kept = [0]
    i = 0
    last = len(poses) - 1
    while i < last:
        targets = np.arange(last, i + 1, -1)  # farthest first
        nxt = i + 1
        if targets.size:
            ok = motions_valid(np.repeat(poses[i][None], targets.size, 0), poses[targets])
            for j, good in zip(targets, ok, strict=True):
                if good and not motion_blocked(poses[i], poses[j]):
                    nxt = int(j)
                    break
        kept.append(nxt)
        i = nxt
    return poses[kept].copy()
