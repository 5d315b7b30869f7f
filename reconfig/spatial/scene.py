"""Spatial scenes (``dimension = 3``): the object, obstacles and arms of FORMATS.md.

:func:`read_world` is the spatial world's reader of a scene's ``[object]``,
``[environment]`` and ``[[agents]]`` tables (``reconfig.world.scene_reader``, for a scene
whose ``dimension`` is 3); like the planar reader it collects every problem, each naming
its key as a dotted path and what is allowed. Poses are ``(x, y, z, qw, qx, qy, qz)``
with a unit quaternion (scalar first; ``|q|`` within :data:`UNIT_TOLERANCE` of 1, then
normalised). Lengths m, masses kg, angles rad. A mesh obstacle's path is resolved
against the scene file's folder and the file is checked (readable, a closed triangle
mesh) here, before any planning. ``[[robots]]`` (URDF robots) and ``kind = "robot_tip"``
agents are read by :mod:`reconfig.spatial.robot_specs`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
from reconfig.spatial.pose_checks import POSE, QUATERNION
from reconfig.spatial.robot_specs import check_robot_agents, read_robot_tip, read_robots


@dataclass(frozen=True)
class Sphere:
    radius: float
    """m. > 0."""


@dataclass(frozen=True)
class Ellipsoid:
    semi_axes: tuple[float, float, float]
    """m. ``(a, b, c)`` along the object's x, y, z; each > 0."""


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder about the object's z axis, centred at the origin; contacts lie on
    its lateral surface."""

    radius: float
    """m. > 0."""
    length: float
    """m. Along z; > 0."""


SpatialShape = Sphere | Ellipsoid | Cylinder


@dataclass(frozen=True)
class SpatialObject:
    """The rigid object to move, uniform density; its frame is the shape's centre (COM)."""

    shape: SpatialShape
    mass: float
    """kg. > 0."""
    start: tuple[float, ...]
    """World pose ``(x, y, z, qw, qx, qy, qz)`` of the object frame at the start."""
    goal: tuple[float, ...]
    """World pose at the goal."""


@dataclass(frozen=True)
class BoxObstacle:
    center: tuple[float, float, float]
    """m. World centre."""
    half_extents: tuple[float, float, float]
    """m. Half sizes along the box's own axes; each > 0."""
    quat: tuple[float, float, float, float]
    """The box axes' world orientation (unit quaternion, scalar first)."""


@dataclass(frozen=True)
class SphereObstacle:
    center: tuple[float, float, float]
    """m. World centre."""
    radius: float
    """m. > 0."""


@dataclass(frozen=True)
class MeshObstacle:
    path: str
    """The file name as written in the scene (STL or OBJ)."""
    resolved: Path
    """The file, resolved against the scene's folder."""
    pose: tuple[float, ...]
    """World pose ``(x, y, z, qw, qx, qy, qz)`` of the mesh's frame."""


SpatialObstacle = BoxObstacle | SphereObstacle | MeshObstacle


@dataclass(frozen=True)
class SpatialEnvironment:
    gravity: tuple[float, float, float]
    """m/s^2. World gravity, e.g. ``(0, 0, -9.81)``."""
    obstacles: tuple[SpatialObstacle, ...] = ()


@dataclass(frozen=True)
class SpatialArmSpec:
    """A serial arm of revolute joints from standard DH parameters, spherical fingertip."""

    name: str
    base: tuple[float, ...]
    """World pose of the arm's frame 0 ``(x, y, z, qw, qx, qy, qz)``."""
    dh: tuple[tuple[float, float, float, float], ...]
    """Per joint ``(a m, alpha rad, d m, theta_offset rad)``: joint i contributes
    ``Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``."""
    joint_limits: tuple[tuple[float, float], ...]
    """rad. ``(lower, upper)`` per joint."""
    tip_radius: float
    """m. The fingertip sphere, centred at the last frame's origin."""
    link_radius: float
    """m. Links are capsules between consecutive frame origins."""
    friction: float
    """Dimensionless mu at this agent's contact."""
    contact: tuple[float, float]
    """Initial contact ``(u, v)`` in the object's chart 0 (MODEL.md §3.2)."""
    max_torque: tuple[float, ...] | None = None
    """N m per joint, or ``None``."""
    kind: str = "spatial_arm"

    @property
    def links(self) -> tuple[float, ...]:
        """One entry per joint (so code that counts an agent's joints by ``links`` works
        for both kinds): the DH link's length ``sqrt(a^2 + d^2)``, m."""
        return tuple(math.hypot(a, d) for a, _, d, _ in self.dh)


SHAPE_KEYS = {"sphere": ("radius",), "ellipsoid": ("semi_axes",), "cylinder": ("radius", "length")}
"""Spatial ``object.shape`` values and the keys each one adds to ``[object]``."""
ENVIRONMENT_KEYS = ("gravity", "obstacles")
OBSTACLE_KINDS = {
    "box": ("center", "half_extents", "quat"),
    "sphere": ("center", "radius"),
    "mesh": ("path", "pose"),
}
ARM_KEYS = (
    "name",
    "kind",
    "base",
    "dh",
    "joint_limits",
    "tip_radius",
    "link_radius",
    "friction",
    "contact",
    "max_torque",
)

_LENGTH = Number(gt=0, unit="m")
_POINT = Numbers(3, Number(unit="m"), "(x, y, z)")


def read_world(top: Mapping[str, Any], problems: Problems, base_dir: Path | None) -> dict:
    """``object``, ``environment``, ``agents`` and ``robots`` of a spatial scene (``None``
    where a part had problems, which are in ``problems``; ``robots`` is ``()`` when the
    scene has no ``[[robots]]``); mesh obstacles' and URDFs' paths are resolved against
    ``base_dir`` (the scene file's folder; ``None``: the working directory). The
    ``robot_tip`` agents are checked against the robots
    (:func:`reconfig.spatial.robot_specs.check_robot_agents`) when both read cleanly."""

    def read_environment(value: Any, path: str, problems: Problems):
        return _read_environment(value, path, problems, base_dir)

    out = read_world_tables(top, problems, _read_object, read_environment, _read_agents)
    robots: tuple | None = ()
    if "robots" in top:
        robots = read_robots(top["robots"], "robots", problems, base_dir)
    if robots is not None and out["agents"] is not None:
        check_robot_agents(robots, out["agents"], problems)
    out["robots"] = robots
    return out


def _read_object(value: Any, path: str, problems: Problems) -> SpatialObject | None:
    before = len(problems)
    common = read_object_table(value, path, problems, SHAPE_KEYS, POSE)
    if common is None:
        return None
    table, shape_name, mass, start, goal = common
    shape: SpatialShape | None = None
    if shape_name == "sphere":
        shape = Sphere(read_key(table, "radius", path, _LENGTH, problems))
    elif shape_name == "ellipsoid":
        axes = read_key(table, "semi_axes", path, Numbers(3, _LENGTH, "(a, b, c)"), problems)
        shape = Ellipsoid(axes)
    elif shape_name == "cylinder":
        radius = read_key(table, "radius", path, _LENGTH, problems)
        length = read_key(table, "length", path, _LENGTH, problems)
        shape = Cylinder(radius, length)
    if len(problems) > before:
        return None
    return SpatialObject(shape=shape, mass=mass, start=start, goal=goal)


def _read_environment(
    value: Any, path: str, problems: Problems, base_dir: Path | None
) -> SpatialEnvironment | None:
    before = len(problems)
    table = read_table(value, path, problems, ENVIRONMENT_KEYS)
    if table is None:
        return None
    gravity = read_key(
        table, "gravity", path, Numbers(3, Number(unit="m/s^2"), "(g_x, g_y, g_z)"), problems
    )
    obstacles = []
    obstacles_path = key_path(path, "obstacles")
    items = read_array_of_tables(table.get("obstacles", []), obstacles_path, problems) or []
    for i, item in enumerate(items):
        obstacle = _read_obstacle(item, index_path(obstacles_path, i), problems, base_dir)
        if obstacle is not None:
            obstacles.append(obstacle)
    if len(problems) > before:
        return None
    return SpatialEnvironment(gravity, tuple(obstacles))


def _read_obstacle(item: Mapping, path: str, problems: Problems, base_dir: Path | None):
    kinds = [k for k in OBSTACLE_KINDS if k in item]
    allowed = ", ".join(OBSTACLE_KINDS)
    read_table(item, path, problems, OBSTACLE_KINDS)
    if len(kinds) != 1:
        problems.add(
            path, f"got {len(kinds)} obstacle kinds; allowed: exactly one key of {allowed}"
        )
        return None
    kind = kinds[0]
    spec_path = key_path(path, kind)
    spec = read_table(item[kind], spec_path, problems, OBSTACLE_KINDS[kind], f"{kind} obstacle")
    if spec is None:
        return None
    before = len(problems)
    if kind == "box":
        center = read_key(spec, "center", spec_path, _POINT, problems)
        half = read_key(spec, "half_extents", spec_path, Numbers(3, _LENGTH), problems)
        quat = read_key(spec, "quat", spec_path, QUATERNION, problems, (1.0, 0.0, 0.0, 0.0))
        return None if len(problems) > before else BoxObstacle(center, half, quat)
    if kind == "sphere":
        center = read_key(spec, "center", spec_path, _POINT, problems)
        radius = read_key(spec, "radius", spec_path, _LENGTH, problems)
        return None if len(problems) > before else SphereObstacle(center, radius)
    name = read_key(spec, "path", spec_path, Text(), problems)
    pose = read_key(spec, "pose", spec_path, POSE, problems, (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    if name is None or pose is None:
        return None
    resolved = Path(name) if base_dir is None else Path(base_dir) / name
    problem = mesh_problem(resolved)
    if problem:
        problems.add(
            key_path(spec_path, "path"),
            f"{name!r}: {problem}; allowed: the path, relative to the scene file, of a closed "
            "triangle mesh (STL or OBJ)",
        )
        return None
    return MeshObstacle(name, resolved, pose)


def mesh_problem(path: Path) -> str:
    """What is wrong with a mesh obstacle's file ("" when it loads as a closed mesh)."""
    from reconfig.errors import SceneError
    from reconfig.spatial.mesh import load_mesh  # trimesh loads lazily

    try:
        load_mesh(path.name, path.parent)
    except SceneError as e:
        return "; ".join(e.problems)
    return ""


AGENT_KINDS = ("spatial_arm", "robot_tip")
"""The spatial ``[[agents]]`` kinds: DH arms, and fingertips on a robot from URDF
(``reconfig.spatial.robot_specs``)."""


def _read_agents(value: Any, path: str, problems: Problems) -> tuple | None:
    return read_named_tables(value, path, problems, _read_agent)


def _read_agent(table: Mapping[str, Any], path: str, problems: Problems):
    """One ``[[agents]]`` table, read by the reader of its ``kind``."""

    kind = read_key(table, "kind", path, Text(choices=AGENT_KINDS), problems)
    if kind == "spatial_arm":
        return _read_arm(table, path, problems)
    if kind == "robot_tip":
        return read_robot_tip(table, path, problems)
    return None


def _read_arm(table: Mapping[str, Any], path: str, problems: Problems) -> SpatialArmSpec | None:
    read_table(table, path, problems, ARM_KEYS, "[[agents]] with kind = 'spatial_arm'")
    before = len(problems)
    name = read_key(table, "name", path, Text(), problems)
    read_key(table, "kind", path, Text(choices=("spatial_arm",)), problems)
    base = read_key(table, "base", path, POSE, problems)
    dh = _read_dh(table, path, problems)
    joints = len(dh) if dh else None
    limits = read_joint_limits(table, path, joints, problems, "joint")
    tip_radius = read_key(table, "tip_radius", path, _LENGTH, problems)
    link_radius = read_key(table, "link_radius", path, _LENGTH, problems)
    friction = read_key(table, "friction", path, Number(ge=0), problems)
    contact = read_key(table, "contact", path, Numbers(2, Number(), "(u, v)"), problems)
    max_torque = read_max_torque(table, path, joints, problems, "joint")
    if len(problems) > before:
        return None
    return SpatialArmSpec(
        name, base, dh, limits, tip_radius, link_radius, friction, contact, max_torque
    )


def _read_dh(table: Mapping[str, Any], path: str, problems: Problems):
    path = key_path(path, "dh")
    allowed = "a list of [a, alpha, d, theta_offset] rows (m, rad, m, rad), one per joint"
    value = table.get("dh")
    if "dh" not in table:
        problems.add(path, f"missing required key; allowed: {allowed}")
        return None
    if not isinstance(value, (list, tuple)) or not value:
        problems.add(path, f"got {show(value)}; allowed: {allowed}")
        return None
    before = len(problems)
    rows = [
        Numbers(4, Number(), "[a, alpha, d, theta_offset]").read(row, index_path(path, i), problems)
        for i, row in enumerate(value)
    ]
    return None if len(problems) > before else tuple(rows)
