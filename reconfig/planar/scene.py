"""Planar scenes (``dimension = 2``): the object, environment and arms of FORMATS.md.

:func:`read_world` is the planar world's reader of a scene's ``[object]``,
``[environment]`` and ``[[agents]]`` tables (``reconfig.world.scene_reader``); like the
spatial reader it collects every problem, each naming its key as a dotted path and what
is allowed. Poses are ``(x, y, theta)`` (m, m, rad) in the world plane; polygons are
convex and counter-clockwise. Lengths m, masses kg, angles rad.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reconfig.config.scene import (
    read_joint_limits,
    read_max_torque,
    read_object_table,
    read_world_tables,
)
from reconfig.config.settings import (
    Number,
    Numbers,
    Problems,
    Text,
    index_path,
    key_path,
    read_array_of_tables,
    read_key,
    read_named_tables,
    read_table,
    show,
)

__all__ = [
    "Disc",
    "Ellipse",
    "Environment",
    "PlanarArmSpec",
    "PlanarObject",
    "PolygonObstacle",
    "RoundedPolygon",
    "max_corner_radius",
    "read_world",
]

# --------------------------------------------------------------------------------------
# The planar parts of a scene, as frozen dataclasses
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Disc:
    """A disc centred at the object origin."""

    radius: float
    """m. Radius; > 0."""


@dataclass(frozen=True)
class Ellipse:
    """An ellipse centred at the object origin, axes along the object's x and y."""

    semi_axes: tuple[float, float]
    """m. ``(a, b)``: semi axes along the object's x and y; both > 0."""


@dataclass(frozen=True)
class RoundedPolygon:
    """A convex polygon whose corners are replaced by circular arcs (the shape lies
    inside the polygon). The object frame is the vertices' frame."""

    vertices: tuple[tuple[float, float], ...]
    """m. Polygon vertices ``(x, y)`` in the object frame: at least 3, convex,
    counter-clockwise, no three consecutive ones collinear."""
    corner_radius: float
    """m. Fillet radius at every corner; > 0 and at most :func:`max_corner_radius`."""


Shape = Disc | Ellipse | RoundedPolygon


@dataclass(frozen=True)
class PlanarObject:
    """The rigid object to move, uniform density."""

    shape: Shape
    """Its boundary, in the object frame."""
    mass: float
    """kg. > 0."""
    start: tuple[float, float, float]
    """(m, m, rad). Start pose ``(x, y, theta)`` of the object frame in the world."""
    goal: tuple[float, float, float]
    """(m, m, rad). Goal pose ``(x, y, theta)`` of the object frame in the world."""


@dataclass(frozen=True)
class PolygonObstacle:
    """A static convex obstacle in the plane."""

    vertices: tuple[tuple[float, float], ...]
    """m. World vertices ``(x, y)``: at least 3, convex, counter-clockwise."""


@dataclass(frozen=True)
class Environment:
    """Everything around the object that is not an agent."""

    gravity: tuple[float, float]
    """m/s^2. In-plane gravity ``(g_x, g_y)``; ``(0, 0)`` for a horizontal table."""
    support_friction: float
    """Dimensionless. Friction coefficient mu_O of the object on the plane of motion;
    >= 0, 0 = no support friction (a vertical plane)."""
    obstacles: tuple[PolygonObstacle, ...] = ()
    """Static obstacles, possibly none."""


@dataclass(frozen=True)
class PlanarArmSpec:
    """A planar serial arm of revolute joints ending in a disc fingertip."""

    name: str
    """Unique among the scene's agents; plans refer to the agent by it."""
    base: tuple[float, float, float]
    """(m, m, rad). Base pose ``(x, y, theta)`` in the world."""
    links: tuple[float, ...]
    """m. Link lengths, one per joint, each > 0; the fingertip is centred at the end."""
    joint_limits: tuple[tuple[float, float], ...]
    """rad. ``(lower, upper)`` per joint, lower < upper."""
    tip_radius: float
    """m. Radius of the fingertip disc; > 0."""
    link_radius: float
    """m. Links are capsules of this radius for collision checks; > 0."""
    friction: float
    """Dimensionless. Friction coefficient mu at this agent's contact; >= 0."""
    contact: float
    """Initial contact: the object's boundary parameter (m for a rounded polygon's
    arc length, rad for a disc's or an ellipse's angle t); finite."""
    max_torque: tuple[float, ...] | None = None
    """N m. Optional joint torque limits, one per joint, each > 0; ``None`` = unlimited."""
    kind: str = "planar_arm"
    """The agent kind; always ``"planar_arm"`` for now."""


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------

SHAPE_KEYS = {
    "disc": ("radius",),
    "ellipse": ("semi_axes",),
    "rounded_polygon": ("vertices", "corner_radius"),
}
"""Planar ``object.shape`` values and the keys each one adds to ``[object]``."""
ENVIRONMENT_KEYS = ("gravity", "support_friction", "obstacles")
OBSTACLE_KEYS = ("polygon",)
AGENT_KEYS = ("name", "kind")
AGENT_KIND_KEYS = {
    "planar_arm": (
        "base",
        "links",
        "joint_limits",
        "tip_radius",
        "link_radius",
        "friction",
        "contact",
        "max_torque",
    ),
}
"""Planar agent kinds and the keys each one adds to ``[[agents]]``."""

_LENGTH = Number(gt=0, unit="m")
_FRICTION = Number(ge=0)
_POSE = Numbers(3, what="(x, y, theta): a planar pose (dimension = 2)")
_VERTEX = Numbers(2, what="(x, y)")
_POLYGON_ALLOWED = (
    "at least 3 distinct [x, y] vertices of a convex polygon, counter-clockwise, "
    "no three consecutive ones collinear"
)


def read_world(top: Mapping[str, Any], problems: Problems, base_dir: Path | None) -> dict:
    """``object``, ``environment`` and ``agents`` of a planar scene (``None`` where a
    part had problems, which are in ``problems``); ``base_dir`` is unused (a planar
    scene names no files)."""
    return read_world_tables(top, problems, _read_object, _read_environment, _read_agents)


def _read_object(value: Any, path: str, problems: Problems) -> PlanarObject | None:
    before = len(problems)
    common = read_object_table(value, path, problems, SHAPE_KEYS, _POSE)
    if common is None:
        return None
    table, shape_name, mass, start, goal = common
    shape: Shape | None = None
    if shape_name == "disc":
        radius = read_key(table, "radius", path, _LENGTH, problems)
        shape = Disc(radius)
    elif shape_name == "ellipse":
        semi_axes = read_key(table, "semi_axes", path, Numbers(2, _LENGTH, "(a, b)"), problems)
        shape = Ellipse(semi_axes)
    elif shape_name == "rounded_polygon":
        vertices = read_key(table, "vertices", path, _Polygon(), problems)
        corner_radius = read_key(table, "corner_radius", path, _LENGTH, problems)
        if vertices is not None and corner_radius is not None:
            largest = max_corner_radius(vertices)
            if corner_radius > largest:
                shown = _round_down(largest)  # so that the number shown is accepted
                problems.add(
                    key_path(path, "corner_radius"),
                    f"got {corner_radius:g}, too large for the polygon's edges; allowed: "
                    f"a number > 0 and <= {shown:.6g} (m), the largest radius whose "
                    "fillets fit on every edge",
                )
        shape = RoundedPolygon(vertices, corner_radius)
    if len(problems) > before:
        return None
    return PlanarObject(shape=shape, mass=mass, start=start, goal=goal)


def _read_environment(value: Any, path: str, problems: Problems) -> Environment | None:
    before = len(problems)
    table = read_table(value, path, problems, ENVIRONMENT_KEYS)
    if table is None:
        return None
    gravity = read_key(
        table, "gravity", path, Numbers(2, Number(unit="m/s^2"), "(g_x, g_y)"), problems
    )
    support_friction = read_key(table, "support_friction", path, _FRICTION, problems)
    obstacles = []
    obstacles_path = key_path(path, "obstacles")
    for i, item in enumerate(
        read_array_of_tables(table.get("obstacles", []), obstacles_path, problems) or []
    ):
        item_path = index_path(obstacles_path, i)
        read_table(item, item_path, problems, OBSTACLE_KEYS)
        vertices = read_key(item, "polygon", item_path, _Polygon(), problems)
        obstacles.append(PolygonObstacle(vertices))
    if len(problems) > before:
        return None
    return Environment(gravity, support_friction, tuple(obstacles))


def _read_agents(value: Any, path: str, problems: Problems) -> tuple[PlanarArmSpec, ...] | None:
    return read_named_tables(value, path, problems, _read_agent)


def _read_agent(table: Mapping[str, Any], path: str, problems: Problems) -> PlanarArmSpec | None:
    kind = table.get("kind")
    known = isinstance(kind, str) and kind in AGENT_KIND_KEYS
    allowed = AGENT_KEYS + (AGENT_KIND_KEYS[kind] if known else ())
    if not known:
        allowed += tuple(k for keys in AGENT_KIND_KEYS.values() for k in keys)
    where = f"[[agents]] with kind = {kind!r}" if known else "[[agents]]"
    read_table(table, path, problems, allowed, where)
    name = read_key(table, "name", path, Text(), problems)
    read_key(table, "kind", path, Text(choices=tuple(AGENT_KIND_KEYS)), problems)
    if not known:
        return None
    base = read_key(table, "base", path, _POSE, problems)
    links = read_key(table, "links", path, Numbers(None, _LENGTH, "(link lengths)"), problems)
    count = None if links is None else len(links)
    joint_limits = read_joint_limits(table, path, count, problems, "link")
    tip_radius = read_key(table, "tip_radius", path, _LENGTH, problems)
    link_radius = read_key(table, "link_radius", path, _LENGTH, problems)
    friction = read_key(table, "friction", path, _FRICTION, problems)
    contact = read_key(table, "contact", path, Number(), problems)
    max_torque = read_max_torque(table, path, count, problems, "link", "torque limit")
    return PlanarArmSpec(
        name=name,
        base=base,
        links=links,
        joint_limits=joint_limits,
        tip_radius=tip_radius,
        link_radius=link_radius,
        friction=friction,
        contact=contact,
        max_torque=max_torque,
        kind=kind,
    )


# --------------------------------------------------------------------------------------
# Polygons
# --------------------------------------------------------------------------------------


class _Polygon:
    """Check for a polygon: vertices ``[[x, y], ...]``, convex and counter-clockwise."""

    def describe(self) -> str:
        return _POLYGON_ALLOWED

    def read(self, value: Any, path: str, problems: Problems) -> tuple | None:
        if not isinstance(value, (list, tuple)):
            problems.add(path, f"got {show(value)}; allowed: {_POLYGON_ALLOWED}")
            return None
        before = len(problems)
        vertices = [_VERTEX.read(v, index_path(path, i), problems) for i, v in enumerate(value)]
        if len(problems) > before:
            return None
        problem = _polygon_problem(np.array(vertices, dtype=float).reshape(-1, 2))
        if problem:
            problems.add(path, f"{problem}; allowed: {_POLYGON_ALLOWED}")
            return None
        return tuple(vertices)


def _normalised(P: np.ndarray) -> np.ndarray:
    """``P`` shifted and scaled into [-1, 1]^2, so that products cannot overflow."""
    scale = float(np.max(np.abs(P))) if P.size else 0.0
    if scale == 0.0:
        return np.zeros_like(P)
    P = P / scale
    return P - P.mean(axis=0)


def _corners(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edges ``E[i] = P[i+1] - P[i]``, their lengths, and the signed turning angle at
    each vertex (from edge ``i-1`` to edge ``i``; positive = left turn)."""
    E = np.roll(P, -1, axis=0) - P
    E_in = np.roll(E, 1, axis=0)
    cross = E_in[:, 0] * E[:, 1] - E_in[:, 1] * E[:, 0]
    dot = np.sum(E_in * E, axis=1)
    return E, np.hypot(E[:, 0], E[:, 1]), np.arctan2(cross, dot)


def _polygon_problem(P: np.ndarray) -> str | None:
    """What is wrong with polygon ``P`` (n x 2), or ``None`` if it is convex and CCW."""
    n = len(P)
    if n < 3:
        return f"got {n} vertices"
    P = _normalised(P)
    _, lengths, turning = _corners(P)
    extent = float(np.max(np.ptp(P, axis=0)))
    for i in range(n):
        if lengths[i] <= 1e-9 * extent or extent == 0.0:
            return f"vertices {i} and {(i + 1) % n} are repeated"
    for i in range(n):
        if abs(math.sin(turning[i])) <= 1e-9:
            return f"vertices {(i - 1) % n}, {i} and {(i + 1) % n} are collinear"
    if np.all(turning < 0):
        return "the vertices are clockwise (reverse their order)"
    if np.any(turning < 0):
        return f"not convex: the boundary turns clockwise at vertex {int(np.argmax(turning < 0))}"
    if np.sum(turning) > 2 * math.pi + 1e-6:
        return "the boundary winds around more than once (it crosses itself)"
    return None


def _round_down(x: float, digits: int = 6) -> float:
    """``x > 0`` rounded down to ``digits`` significant digits."""
    exponent = digits - 1 - math.floor(math.log10(x))
    if abs(exponent) > 300:  # no physical size; do not risk an overflow
        return x
    return math.floor(x * 10.0**exponent) / 10.0**exponent


def max_corner_radius(vertices: Any) -> float:
    """Largest fillet radius that fits a convex CCW polygon: at vertex ``i`` with turning
    angle ``a_i`` a fillet of radius ``r`` takes ``r tan(a_i / 2)`` of both adjacent
    edges, and edge ``i`` (from vertex ``i`` to ``i+1``) must hold both of its takes."""
    P = np.asarray(vertices, dtype=float)
    scale = float(np.max(np.abs(P)))
    _, lengths, turning = _corners(_normalised(P))
    take = np.tan(turning / 2)
    return scale * float(np.min(lengths / (take + np.roll(take, -1))))
