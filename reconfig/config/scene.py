"""Scenes: read a scene TOML file (FORMATS.md), validate its structure, hold it.

Planar scenes (``dimension = 2``) here; spatial ones (``dimension = 3``) are read by
:mod:`reconfig.spatial.scene` into the same :class:`Scene`. Validation collects every problem
before failing with one :class:`~reconfig.errors.SceneError`; each message names the
key as a dotted path (``agents[1].joint_limits[0]``) and says what is allowed. Checks
that need geometry or kinematics (start or goal in collision, reachability, whether
the initial contacts can hold the object) belong to later stages.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from reconfig.config.settings import (
    SETTINGS_TABLES,
    AnnealerSettings,
    ForceSettings,
    Number,
    Numbers,
    PlannerSettings,
    Problems,
    Text,
    apply_overrides,
    index_path,
    key_path,
    read_array_of_tables,
    read_key,
    read_named_tables,
    read_settings,
    read_table,
    show,
)
from reconfig.errors import SceneError
from reconfig.spatial.scene import (
    SpatialArmSpec,
    SpatialEnvironment,
    SpatialObject,
    read_spatial,
)

__all__ = [
    "Disc",
    "Ellipse",
    "Environment",
    "PlanarArmSpec",
    "PlanarObject",
    "PolygonObstacle",
    "RoundedPolygon",
    "Scene",
    "load_scene",
    "max_corner_radius",
    "override_settings",
    "parse_scene",
    "parse_scene_text",
]

# --------------------------------------------------------------------------------------
# The scene, as frozen dataclasses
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


@dataclass(frozen=True)
class Scene:
    """A validated scene file."""

    name: str
    """Scene name, copied into plans."""
    dimension: int
    """2 (planar) or 3 (spatial: ``reconfig.spatial.scene``'s types)."""
    object: PlanarObject | SpatialObject
    """The object to move."""
    environment: Environment | SpatialEnvironment
    """Gravity, support friction (planar), obstacles."""
    agents: tuple[PlanarArmSpec, ...] | tuple[SpatialArmSpec, ...]
    """At least one agent, names unique."""
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    """The ``[planner]`` table (defaults when absent)."""
    annealer: AnnealerSettings = field(default_factory=AnnealerSettings)
    """The ``[annealer]`` table (defaults when absent)."""
    forces: ForceSettings = field(default_factory=ForceSettings)
    """The ``[forces]`` table (defaults when absent)."""
    source: str | None = None
    """Path of the scene file (or any label given to the parser); ``None`` if unknown."""
    sha256: str = ""
    """Hex SHA-256 of the scene file's bytes (plans record it); "" when parsed from a
    dict."""
    base_dir: Path | None = None
    """Directory that relative paths in the scene are resolved against (the file's);
    ``None`` when there is no file."""


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read, hash (SHA-256 of the bytes), decode (UTF-8) and validate a scene file."""
    source = os.fspath(path)
    try:
        data = Path(source).read_bytes()
    except FileNotFoundError:
        raise SceneError(
            [f"{source}: file not found; allowed: the path of an existing scene file (TOML)"],
            source,
        ) from None
    except OSError as e:
        raise SceneError(
            [
                f"{source}: cannot read the file ({e.strerror or e}); allowed: a readable "
                "regular file"
            ],
            source,
        ) from e
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise SceneError(
            [f"{source}: not valid UTF-8 (byte {e.start}: {e.reason}); allowed: a UTF-8 text file"],
            source,
        ) from None
    return _parse_text(text, source, hashlib.sha256(data).hexdigest())


def parse_scene_text(text: str, source: str | None = None) -> Scene:
    """Parse and validate scene TOML text; ``sha256`` is that of the text's UTF-8 bytes."""
    if not isinstance(text, str):
        raise SceneError([f"got {show(text)}; allowed: TOML text (a str)"], source)
    digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()
    return _parse_text(text, source, digest)


def _parse_text(text: str, source: str | None, sha256: str) -> Scene:
    where = source or "scene text"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(
            [f"{where}: TOML syntax error: {e}; allowed: TOML 1.0 (https://toml.io)"], source
        ) from None
    except RecursionError:
        raise SceneError(
            [f"{where}: TOML nested too deeply to read; allowed: a scene as in FORMATS.md"],
            source,
        ) from None
    return parse_scene(data, source, sha256)


def parse_scene(data: Mapping[str, Any], source: str | None = None, sha256: str = "") -> Scene:
    """Validate a scene given as a dict (parsed TOML). Raises :class:`SceneError` with
    every problem found."""
    problems = Problems()
    scene = _read_scene(data, problems, source, sha256)
    if problems or scene is None:
        raise SceneError(problems.messages or ["scene: invalid"], source)
    return scene


def override_settings(scene: Scene, overrides: Mapping[str, Any]) -> Scene:
    """``scene`` with settings replaced: ``overrides`` maps ``"planner.position_step"``
    style keys to values (see :func:`reconfig.config.settings.parse_override`). Every override is
    validated like the scene's own tables; bad ones raise :class:`SceneError`."""
    by_table: dict[str, dict[str, Any]] = {}
    unknown = []
    for dotted, value in overrides.items():
        table, _, key = str(dotted).partition(".")
        if table not in SETTINGS_TABLES or not key:
            unknown.append(
                f"{dotted}: unknown setting; allowed: TABLE.KEY with TABLE one of "
                + ", ".join(SETTINGS_TABLES)
            )
        else:
            by_table.setdefault(table, {})[key] = value
    if unknown:
        raise SceneError(unknown, "(command-line overrides)")
    changes = {
        table: apply_overrides(getattr(scene, table), values, table)
        for table, values in by_table.items()
    }
    return dataclasses.replace(scene, **changes)


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------

SCENE_KEYS = ("name", "dimension", "object", "environment", "agents", *SETTINGS_TABLES)
OBJECT_KEYS = ("shape", "mass", "start", "goal")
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


def _read_scene(data: Any, problems: Problems, source: str | None, sha256: str) -> Scene | None:
    top = read_table(data, "", problems, SCENE_KEYS)
    if top is None:
        return None
    name = read_key(top, "name", "", Text(), problems)
    dimension = _read_dimension(top, problems)
    base_dir = Path(source).parent if source else None
    obj = environment = agents = None
    if dimension == 3:
        parts = read_spatial(top, problems, base_dir)
        obj, environment, agents = parts["object"], parts["environment"], parts["agents"]
    elif dimension == 2:
        if _present(top, "object", problems, "a table [object]"):
            obj = _read_object(top["object"], "object", problems)
        if _present(top, "environment", problems, "a table [environment]"):
            environment = _read_environment(top["environment"], "environment", problems)
        if _present(top, "agents", problems, "an array of tables [[agents]], at least one"):
            agents = _read_agents(top["agents"], "agents", problems)
    settings = {
        table: read_settings(cls, top.get(table), table, problems)
        for table, cls in SETTINGS_TABLES.items()
    }
    if problems:
        return None
    return Scene(
        name=name,
        dimension=dimension,
        object=obj,
        environment=environment,
        agents=agents,
        source=source,
        sha256=sha256,
        base_dir=base_dir,
        **settings,
    )


def _read_dimension(top: Mapping[str, Any], problems: Problems) -> int | None:
    """``dimension``: 2 (planar) or 3 (spatial)."""
    allowed = "2 (planar) or 3 (spatial)"
    if "dimension" not in top:
        problems.add("dimension", f"missing required key; allowed: {allowed}")
        return None
    value = top["dimension"]
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if not is_int or value not in (2, 3):
        problems.add("dimension", f"got {show(value)}; allowed: {allowed}")
        return None
    return value


def _present(table: Mapping[str, Any], key: str, problems: Problems, allowed: str) -> bool:
    if key not in table:
        problems.add(key, f"missing required key; allowed: {allowed}")
        return False
    return True


def _read_object(value: Any, path: str, problems: Problems) -> PlanarObject | None:
    before = len(problems)
    shape_name = value.get("shape") if isinstance(value, Mapping) else None
    known = isinstance(shape_name, str) and shape_name in SHAPE_KEYS
    allowed = OBJECT_KEYS + (SHAPE_KEYS[shape_name] if known else ())
    if not known:  # do not also call the keys of the intended shape unknown
        allowed += tuple(k for keys in SHAPE_KEYS.values() for k in keys)
    where = f"[{path}] with shape = {shape_name!r}" if known else f"[{path}]"
    table = read_table(value, path, problems, allowed, where)
    if table is None:
        return None
    read_key(table, "shape", path, Text(choices=tuple(SHAPE_KEYS)), problems)
    mass = read_key(table, "mass", path, Number(gt=0, unit="kg"), problems)
    start = read_key(table, "start", path, _POSE, problems)
    goal = read_key(table, "goal", path, _POSE, problems)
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
    joint_limits = _read_joint_limits(table, path, links, problems)
    tip_radius = read_key(table, "tip_radius", path, _LENGTH, problems)
    link_radius = read_key(table, "link_radius", path, _LENGTH, problems)
    friction = read_key(table, "friction", path, _FRICTION, problems)
    contact = read_key(table, "contact", path, Number(), problems)
    torque = Numbers(None, Number(gt=0, unit="N m"), "(one per link)")
    max_torque = read_key(table, "max_torque", path, torque, problems, default=None)
    if max_torque is not None and links is not None and len(max_torque) != len(links):
        problems.add(
            key_path(path, "max_torque"),
            f"got {len(max_torque)} numbers for {len(links)} links; allowed: one torque "
            f"limit > 0 (N m) per link ({len(links)})",
        )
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


def _read_joint_limits(
    table: Mapping[str, Any], path: str, links: tuple[float, ...] | None, problems: Problems
) -> tuple[tuple[float, float], ...] | None:
    path = key_path(path, "joint_limits")
    count = f" ({len(links)})" if links is not None else ""
    allowed = f"one [lower, upper] pair (rad, lower < upper) per link{count}"
    if "joint_limits" not in table:
        problems.add(path, f"missing required key; allowed: {allowed}")
        return None
    value = table["joint_limits"]
    if not isinstance(value, (list, tuple)) or not value:
        problems.add(path, f"got {show(value)}; allowed: {allowed}")
        return None
    if links is not None and len(value) != len(links):
        problems.add(path, f"got {len(value)} pairs for {len(links)} links; allowed: {allowed}")
    before = len(problems)
    limits = []
    for i, pair in enumerate(value):
        item_path = index_path(path, i)
        checked = Numbers(2, Number(unit="rad"), "[lower, upper]").read(pair, item_path, problems)
        if checked is not None and not checked[0] < checked[1]:
            problems.add(
                item_path,
                f"lower limit {checked[0]:g} is not below upper limit {checked[1]:g}; "
                "allowed: [lower, upper] with lower < upper (rad)",
            )
        limits.append(checked)
    return None if len(problems) > before else tuple(limits)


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
