"""Tiny named planar scenes shared by tests.

Each builder returns a fresh, valid scene as a dict, the way ``tomllib`` parses it;
:func:`toml_text` writes such a dict as TOML text. Tests break one key at a time with
:func:`with_key` and :func:`without_key`, which take dotted key paths like the error
messages use (``agents[1].joint_limits[0]``). :func:`boundary_point` is a plain NumPy
reference of FORMATS.md's planar boundary parameter, for checks on shipped examples.
"""

from __future__ import annotations

import copy
import math
import re
from typing import Any

import numpy as np

LINKS = [0.15, 0.12, 0.04]


def arm(name: str, angle_degrees: float, centre=(0.0, 0.30), distance: float = 0.23) -> dict:
    """A 3R arm whose base sits at ``angle_degrees`` around ``centre``, facing it; its
    contact parameter is that angle (right for a disc, close for other shapes)."""
    angle = math.radians(angle_degrees)
    x = centre[0] + distance * math.cos(angle)
    y = centre[1] + distance * math.sin(angle)
    return {
        "name": name,
        "kind": "planar_arm",
        "base": [round(x, 6), round(y, 6), round(angle - math.pi, 6)],
        "links": list(LINKS),
        "joint_limits": [[-2.8, 2.8] for _ in LINKS],
        "tip_radius": 0.012,
        "link_radius": 0.008,
        "friction": 0.6,
        "contact": round(math.atan2(math.sin(angle), math.cos(angle)), 6),
    }


def _scene(name: str, obj: dict, gravity=(0.0, 0.0), support_friction: float = 0.3) -> dict:
    return {
        "name": name,
        "dimension": 2,
        "object": obj,
        "environment": {"gravity": list(gravity), "support_friction": support_friction},
        "agents": [arm("top", 90), arm("left", 210), arm("right", 330)],
    }


def ellipse_scene() -> dict:
    """Three arms around an ellipse on a table, no obstacle."""
    obj = {
        "shape": "ellipse",
        "semi_axes": [0.06, 0.04],
        "mass": 0.4,
        "start": [0.0, 0.30, 0.0],
        "goal": [0.05, 0.30, 1.5707963],
    }
    return _scene("tiny-ellipse", obj)


def disc_scene() -> dict:
    """A disc in a vertical plane (gravity, no support friction); arm 0 has max_torque."""
    obj = {"shape": "disc", "radius": 0.05, "mass": 0.2, "start": [0.0, 0.30, 0.0]}
    obj["goal"] = [0.03, 0.32, 1.0]
    scene = _scene("tiny-disc", obj, gravity=(0.0, -9.81), support_friction=0.0)
    scene["agents"][0]["max_torque"] = [2.0, 1.5, 0.5]
    return scene


PENTAGON = [[0.0, -0.05], [0.04755, -0.01545], [0.02939, 0.04045], [-0.02939, 0.04045],
            [-0.04755, -0.01545]]  # fmt: skip
"""A regular pentagon (circumradius 0.05 m, counter-clockwise, top edge horizontal)."""


def rounded_polygon_scene() -> dict:
    """A rounded pentagon (corner radius 1 cm) on a table."""
    obj = {
        "shape": "rounded_polygon",
        "vertices": copy.deepcopy(PENTAGON),
        "corner_radius": 0.01,
        "mass": 0.3,
        "start": [0.0, 0.30, 0.0],
        "goal": [0.05, 0.32, 1.2],
    }
    scene = _scene("tiny-rounded-polygon", obj)
    for agent, contact in zip(scene["agents"], (0.1483, 0.2439, 0.0527), strict=True):
        agent["contact"] = contact
    return scene


def obstacle_scene() -> dict:
    """The ellipse scene with one box obstacle below the object, and every optional
    table (``[planner]``, ``[annealer]``, ``[forces]``) present."""
    scene = ellipse_scene()
    scene["name"] = "tiny-obstacle"
    box = [[-0.035, 0.215], [0.015, 0.215], [0.015, 0.252], [-0.035, 0.252]]
    scene["environment"]["obstacles"] = [{"polygon": box}]
    scene["planner"] = {"position_step": 0.02, "max_expansions": 1000}
    scene["annealer"] = {"chains": 8, "parallel_tempering": True, "seed": 7}
    scene["forces"] = {"cone": "pyramid", "max_normal_force": 20}
    return scene


SCENES = {
    "ellipse": ellipse_scene,
    "disc": disc_scene,
    "rounded_polygon": rounded_polygon_scene,
    "obstacle": obstacle_scene,
}
"""Builder by short name."""


# --------------------------------------------------------------------------------------
# Breaking one key at a time
# --------------------------------------------------------------------------------------

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_path(path: str) -> list[str | int]:
    """``"agents[1].joint_limits[0]"`` -> ``["agents", 1, "joint_limits", 0]``."""
    return [int(index) if index else key for key, index in _TOKEN.findall(path)]


def _parent(scene: dict, path: str, create: bool = False) -> tuple[Any, str | int]:
    *head, last = parse_path(path)
    node = scene
    for part in head:
        node = node.setdefault(part, {}) if create and isinstance(part, str) else node[part]
    return node, last


def with_key(scene: dict, path: str, value: Any) -> dict:
    """A deep copy of ``scene`` with ``path`` set to ``value`` (created if absent, with
    the tables above it)."""
    scene = copy.deepcopy(scene)
    node, last = _parent(scene, path, create=True)
    node[last] = value
    return scene


def without_key(scene: dict, path: str) -> dict:
    """A deep copy of ``scene`` with ``path`` removed."""
    scene = copy.deepcopy(scene)
    node, last = _parent(scene, path)
    del node[last]
    return scene


# --------------------------------------------------------------------------------------
# Writing TOML (the subset scenes use)
# --------------------------------------------------------------------------------------


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        escaped = "".join(
            c if c >= " " and c not in '"\\\x7f' else f"\\u{ord(c):04x}" for c in value
        )
        return f'"{escaped}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _value(key)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def toml_text(scene: dict, _prefix: str = "") -> str:
    """``scene`` as TOML: scalars and inline arrays first, then ``[tables]`` and
    ``[[arrays of tables]]``, recursively."""
    lines = []
    for key, value in scene.items():
        if not isinstance(value, dict) and not _is_table_array(value):
            lines.append(f"{_key(key)} = {_value(value)}")
    for key, value in scene.items():
        name = f"{_prefix}{_key(key)}"
        if isinstance(value, dict):
            lines += ["", f"[{name}]", toml_text(value, name + ".")]
        elif _is_table_array(value):
            for item in value:
                lines += ["", f"[[{name}]]", toml_text(item, name + ".")]
    return "\n".join(lines).strip("\n") + "\n"


# --------------------------------------------------------------------------------------
# Boundary parameter (NumPy reference of FORMATS.md)
# --------------------------------------------------------------------------------------


def boundary_point(shape: Any, parameter: float) -> tuple[np.ndarray, np.ndarray]:
    """Point and outward unit normal, in the object frame, at a boundary parameter:
    the angle ``t`` of ``(a cos t, b sin t)`` for a disc or an ellipse; for a rounded
    polygon the arc length counter-clockwise from where vertex 0's fillet meets the edge
    arriving at vertex 0."""
    if hasattr(shape, "radius"):
        a = b = shape.radius
    elif hasattr(shape, "semi_axes"):
        a, b = shape.semi_axes
    else:
        return _rounded_polygon_point(np.asarray(shape.vertices), shape.corner_radius, parameter)
    t = parameter
    normal = np.array([b * math.cos(t), a * math.sin(t)])
    return np.array([a * math.cos(t), b * math.sin(t)]), normal / np.linalg.norm(normal)


def _rounded_polygon_point(V: np.ndarray, r: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    n = len(V)
    E = np.roll(V, -1, axis=0) - V
    lengths = np.linalg.norm(E, axis=1)
    E_in = np.roll(E, 1, axis=0)
    turning = np.arctan2(E_in[:, 0] * E[:, 1] - E_in[:, 1] * E[:, 0], np.sum(E_in * E, axis=1))
    take = r * np.tan(turning / 2)
    straight = lengths - take - np.roll(take, -1)
    s = s % (straight.sum() + r * turning.sum())
    for i in range(n):
        u_in, u_out = E_in[i] / lengths[i - 1], E[i] / lengths[i]
        normal_in = np.array([u_in[1], -u_in[0]])
        if s <= r * turning[i]:  # on the fillet at vertex i
            centre = V[i] - take[i] * u_in - r * normal_in
            angle = math.atan2(normal_in[1], normal_in[0]) + s / r
            normal = np.array([math.cos(angle), math.sin(angle)])
            return centre + r * normal, normal
        s -= r * turning[i]
        if s <= straight[i]:  # on the straight part of edge i
            return V[i] + (take[i] + s) * u_out, np.array([u_out[1], -u_out[0]])
        s -= straight[i]
    raise AssertionError("unreachable: s was reduced modulo the perimeter")
