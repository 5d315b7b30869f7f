"""Scenes: read a scene TOML file (FORMATS.md), validate its structure, hold it.

The dimension-free part: :class:`Scene`, the top-level keys and the reading helpers
both worlds' readers use. The world tables (``[object]``, ``[environment]``,
``[[agents]]``) are read by the reader of the scene's world (``reconfig.planar.scene`` for
``dimension = 2``, ``reconfig.spatial.scene`` for 3); :mod:`reconfig.config.loading`
reads a whole file. Validation collects every problem
before failing with one :class:`~reconfig.errors.SceneError`; each message names the
key as a dotted path (``agents[1].joint_limits[0]``) and says what is allowed. Checks
that need geometry or kinematics (start or goal in collision, reachability, whether
the initial contacts can hold the object) belong to later stages.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass

from reconfig.config.settings import (
    SETTINGS_TABLES,
    AnnealerSettings,
    ForceSettings,
    Number,
    Numbers,
    PlannerSettings,
    Problems,
    Text,
    index_path,
    key_path,
    read_key,
    read_table,
    show,
)

__all__ = [
    "OBJECT_KEYS",
    "SCENE_KEYS",
    "Scene",
    "present",
    "read_joint_limits",
    "read_max_torque",
    "read_object_table",
    "read_world_tables",
]

# --------------------------------------------------------------------------------------
# The scene, as a frozen dataclass
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """A validated scene file."""

    name: str
    """Scene name, copied into plans."""
    dimension: int
    """2 (planar) or 3 (spatial: ``reconfig.spatial.scene``'s types)."""
    object: Any
    """The object to move (the world's: ``reconfig.planar.scene.PlanarObject``,
    ``reconfig.spatial.scene.SpatialObject``)."""
    environment: Any
    """Gravity, support friction (planar), obstacles (the world's ``Environment``,
    ``SpatialEnvironment``)."""
    agents: tuple
    """At least one agent, names unique (the world's ``PlanarArmSpec``,
    ``SpatialArmSpec``, ``reconfig.spatial.robot_specs.RobotTipSpec``)."""
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    """The ``[planner]`` table (defaults when absent)."""
    annealer: AnnealerSettings = field(default_factory=AnnealerSettings)
    """The ``[annealer]`` table (defaults when absent)."""
    forces: ForceSettings = field(default_factory=ForceSettings)
    """The ``[forces]`` table (defaults when absent)."""
    robots: tuple = ()
    """Robots loaded from URDF (spatial scenes, ``reconfig.spatial.robot_specs.RobotSpec``);
    empty otherwise."""
    source: str | None = None
    """Path of the scene file (or any label given to the parser); ``None`` if unknown."""
    sha256: str = ""
    """Hex SHA-256 of the scene file's bytes (plans record it); "" when parsed from a
    dict."""
    base_dir: Path | None = None
    """Directory that relative paths in the scene are resolved against (the file's);
    ``None`` when there is no file."""


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------

SCENE_KEYS = ("name", "dimension", "object", "environment", "agents", "robots", *SETTINGS_TABLES)
"""Top-level keys of a scene; ``robots`` only where the world reads it (spatial scenes)."""
OBJECT_KEYS = ("shape", "mass", "start", "goal")
"""Keys of ``[object]`` in both worlds; each shape adds its own (the world's
``SHAPE_KEYS``)."""


# --------------------------------------------------------------------------------------
# Reading helpers of both worlds' readers
# --------------------------------------------------------------------------------------


def present(table: Mapping[str, Any], key: str, problems: Problems, allowed: str) -> bool:
    """Whether ``table`` has ``key``; if not, a "missing required key" problem."""
    if key not in table:
        problems.add(key, f"missing required key; allowed: {allowed}")
        return False
    return True


def read_world_tables(
    top: Mapping[str, Any],
    problems: Problems,
    read_object: Callable,
    read_environment: Callable,
    read_agents: Callable,
) -> dict:
    """``{"object", "environment", "agents"}`` read from the scene's top-level table by
    the world's readers, each called as ``read(value, path, problems)``; ``None`` for a
    part that is missing or has problems (which are in ``problems``)."""
    out: dict[str, Any] = {"object": None, "environment": None, "agents": None}
    if present(top, "object", problems, "a table [object]"):
        out["object"] = read_object(top["object"], "object", problems)
    if present(top, "environment", problems, "a table [environment]"):
        out["environment"] = read_environment(top["environment"], "environment", problems)
    if present(top, "agents", problems, "an array of tables [[agents]], at least one"):
        out["agents"] = read_agents(top["agents"], "agents", problems)
    return out


def read_object_table(
    value: Any,
    path: str,
    problems: Problems,
    shape_keys: Mapping[str, tuple[str, ...]],
    pose: Any,
) -> tuple[Mapping[str, Any], Any, Any, Any, Any] | None:
    """The ``[object]`` table's keys common to both worlds: ``(table, shape name, mass
    kg, start, goal)``, ``None`` when it is no table. ``shape_keys``: the world's shape
    names and the keys each adds; ``pose``: the world's check of a pose. The keys of
    the shape itself are the caller's to read."""
    shape_name = value.get("shape") if isinstance(value, Mapping) else None
    known = isinstance(shape_name, str) and shape_name in shape_keys
    allowed = OBJECT_KEYS + (shape_keys[shape_name] if known else ())
    if not known:  # do not also call the keys of the intended shape unknown
        allowed += tuple(dict.fromkeys(k for keys in shape_keys.values() for k in keys))
    where = f"[{path}] with shape = {shape_name!r}" if known else f"[{path}]"
    table = read_table(value, path, problems, allowed, where)
    if table is None:
        return None
    read_key(table, "shape", path, Text(choices=tuple(shape_keys)), problems)
    mass = read_key(table, "mass", path, Number(gt=0, unit="kg"), problems)
    start = read_key(table, "start", path, pose, problems)
    goal = read_key(table, "goal", path, pose, problems)
    return table, shape_name, mass, start, goal


def read_joint_limits(
    table: Mapping[str, Any], path: str, count: int | None, problems: Problems, per: str
) -> tuple[tuple[float, float], ...] | None:
    """An agent's ``joint_limits``: one ``[lower, upper]`` pair (rad, lower < upper) per
    ``per`` (``"link"`` or ``"joint"``), ``count`` of them (``None``: not known)."""
    path = key_path(path, "joint_limits")
    shown = f" ({count})" if count is not None else ""
    allowed = f"one [lower, upper] pair (rad, lower < upper) per {per}{shown}"
    if "joint_limits" not in table:
        problems.add(path, f"missing required key; allowed: {allowed}")
        return None
    value = table["joint_limits"]
    if not isinstance(value, (list, tuple)) or not value:
        problems.add(path, f"got {show(value)}; allowed: {allowed}")
        return None
    if count is not None and len(value) != count:
        problems.add(path, f"got {len(value)} pairs for {count} {per}s; allowed: {allowed}")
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


def read_max_torque(
    table: Mapping[str, Any],
    path: str,
    count: int | None,
    problems: Problems,
    per: str,
    limit: str = "limit",
) -> tuple[float, ...] | None:
    """An agent's optional ``max_torque``: one ``limit`` > 0 (N m) per ``per``
    (``"link"`` or ``"joint"``), ``count`` of them (``None``: not known); ``None``
    when absent."""
    torque = Numbers(None, Number(gt=0, unit="N m"), f"(one per {per})")
    max_torque = read_key(table, "max_torque", path, torque, problems, default=None)
    if max_torque is not None and count is not None and len(max_torque) != count:
        problems.add(
            key_path(path, "max_torque"),
            f"got {len(max_torque)} numbers for {count} {per}s; allowed: one {limit} > 0 "
            f"(N m) per {per} ({count})",
        )
    return max_torque
