"""Robots from URDF in spatial scenes (FORMATS.md, "Robots from URDF"): the ``[[robots]]``
tables, the ``kind = "robot_tip"`` agents that sit on them, and the checks between the two.

:func:`read_robots` reads ``[[robots]]`` (each URDF with
:func:`reconfig.robots.urdf_tree.read_robot_tree`, its path relative to the scene file's
folder); :func:`read_robot_tip` reads one ``robot_tip`` agent; :func:`check_robot_agents`
checks that every tip names a robot and a link of it, that no two tips share a link and
that every robot carries a tip. Like the rest of the scene reader they collect every
problem, each naming its key as a dotted path (``robots[0].q_init.panda_joint4``) and what
is allowed. Joint values are rad (revolute, continuous) or m (prismatic), in the robot's
joint-vector order (:attr:`RobotTree.joint_names`: its movable, non-mimic joints in URDF
file order).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reconfig.config.settings import (
    Number,
    Numbers,
    Problems,
    Text,
    key_path,
    read_key,
    read_named_tables,
    read_table,
    show,
)
from reconfig.robots.urdf_tree import RobotTree, read_robot_tree
from reconfig.spatial.pose_checks import POSE

__all__ = [
    "ROBOT_KEYS",
    "ROBOT_TIP_KEYS",
    "RobotSpec",
    "RobotTipSpec",
    "check_robot_agents",
    "read_robot_tip",
    "read_robots",
]


@dataclass(frozen=True)
class RobotSpec:
    """A robot loaded from a URDF file (``[[robots]]``)."""

    name: str
    urdf: str
    """The URDF's path as written in the scene."""
    resolved: Path
    """The URDF, resolved against the scene file's folder."""
    tree: RobotTree = field(compare=False, repr=False)
    """The kinematic tree read from the URDF."""
    base: tuple[float, ...]
    """World pose ``(x, y, z, qw, qx, qy, qz)`` of the URDF's root link (unit quaternion,
    normalised)."""
    joint_limits: tuple[tuple[float, float], ...]
    """``(lower, upper)`` rad or m per joint-vector entry (``tree.joint_names`` order):
    the URDF's, or the scene's tighter ones; continuous joints ``(-inf, inf)``."""
    q_init: tuple[float, ...]
    """Initial guess per joint-vector entry: the scene's value, else the midpoint of
    finite limits, else 0.0."""
    max_torque: tuple[float, ...] | None
    """N m (N for a prismatic joint) per joint-vector entry, ``math.inf`` for joints the
    scene does not name; ``None`` when the scene gives no ``max_torque``."""


@dataclass(frozen=True)
class RobotTipSpec:
    """A fingertip sphere centred at the origin of link ``tip_link`` of robot ``robot``."""

    name: str
    robot: str
    """A ``robots[].name``."""
    tip_link: str
    """A link of that robot's tree."""
    tip_radius: float
    """m. > 0."""
    friction: float
    """Dimensionless mu at this agent's contact; >= 0."""
    contact: tuple[float, float]
    """Initial contact ``(u, v)`` in the object's chart 0 (MODEL.md §3.2)."""
    kind: str = "robot_tip"


ROBOT_KEYS = ("name", "urdf", "base", "q_init", "joint_limits", "max_torque")
"""Keys of a ``[[robots]]`` table."""
ROBOT_TIP_KEYS = ("name", "kind", "robot", "tip_link", "tip_radius", "friction", "contact")
"""Keys of an ``[[agents]]`` table with ``kind = "robot_tip"``."""
FROM_URDF = {
    "link_radius": "a robot's collision bodies come from the URDF's <collision> geometry",
    "base": "the tip's pose comes from the URDF (the robot's base is robots[].base)",
    "dh": "the kinematics come from the URDF",
    "joint_limits": "joint limits come from the URDF (tighten them with robots[].joint_limits)",
    "max_torque": "torque limits are per robot joint, not taken from the URDF: "
    "robots[].max_torque = { joint_name = N m }",
}
"""Keys of other agent kinds that a ``robot_tip`` refuses, and why."""
SHOWN_NAMES = 10
"""Most names listed in full in a message; longer lists are abbreviated."""

_LENGTH = Number(gt=0, unit="m")
_PAIR = "[lower, upper]"


def listing(names: Sequence[str], most: int = SHOWN_NAMES) -> str:
    """``names`` for a message, comma-separated; when there are more than ``most``, the
    first ``most - 1``, an ellipsis and the last, with the count."""
    if not names:
        return "(none)"
    if len(names) <= most:
        return ", ".join(names)
    return f"{', '.join(names[: most - 1])}, ..., {names[-1]} ({len(names)} in all)"


# --------------------------------------------------------------------------------------
# [[robots]]
# --------------------------------------------------------------------------------------


def read_robots(
    value: Any, path: str, problems: Problems, base_dir: Path | None
) -> tuple[RobotSpec, ...] | None:
    """The ``[[robots]]`` tables (at least one, names unique); URDF paths are resolved
    against ``base_dir`` (the scene file's folder; ``None``: the working directory).
    ``None`` on any problem (each is in ``problems``)."""

    def read_one(table: Mapping[str, Any], item_path: str, problems: Problems):
        return _read_robot(table, item_path, problems, base_dir)

    return read_named_tables(value, path, problems, read_one)


def _read_robot(
    table: Mapping[str, Any], path: str, problems: Problems, base_dir: Path | None
) -> RobotSpec | None:
    read_table(table, path, problems, ROBOT_KEYS, "[[robots]]")
    before = len(problems)
    name = read_key(table, "name", path, Text(), problems)
    urdf = read_key(table, "urdf", path, Text(), problems)
    base = read_key(table, "base", path, POSE, problems)
    tree = None
    resolved = None
    if urdf is not None:
        resolved = Path(urdf) if base_dir is None else Path(base_dir) / urdf
        tree = read_robot_tree(resolved, key_path(path, "urdf"), problems)
    q_given = _read_joint_table(table, "q_init", path, problems, tree, _read_q)
    limits_given = _read_joint_table(table, "joint_limits", path, problems, tree, _read_pair)
    torque_given = _read_joint_table(table, "max_torque", path, problems, tree, _read_torque)
    if tree is None:
        return None
    limits_path = key_path(path, "joint_limits")
    limits, refused = _tightened_limits(tree, limits_given or {}, limits_path, problems)
    written = table.get("joint_limits")
    refused |= set(written) - set(limits_given or {}) if isinstance(written, Mapping) else set()
    q_init = []
    for j, joint in enumerate(tree.joint_names):
        lower, upper = limits[j]
        if q_given and joint in q_given:
            q = q_given[joint]
            if joint not in refused and not lower <= q <= upper:
                source = (
                    f"tightened by {limits_path}" if joint in (limits_given or {}) else "the URDF's"
                )
                problems.add(
                    key_path(key_path(path, "q_init"), joint),
                    f"got {q:g}, outside the joint's limits [{lower:g}, {upper:g}] ({source}); "
                    f"allowed: a value within them ({_unit(tree, joint)})",
                )
        elif math.isfinite(lower) and math.isfinite(upper):
            q = 0.5 * (lower + upper)
        else:
            q = 0.0
        q_init.append(q)
    if len(problems) > before:
        return None
    max_torque = None
    if torque_given is not None:
        max_torque = tuple(torque_given.get(joint, math.inf) for joint in tree.joint_names)
    return RobotSpec(
        name=name,
        urdf=urdf,
        resolved=resolved,
        tree=tree,
        base=base,
        joint_limits=limits,
        q_init=tuple(q_init),
        max_torque=max_torque,
    )


def _read_q(value: Any, path: str, problems: Problems, unit: str) -> float | None:
    return Number(unit=unit).read(value, path, problems)


def _read_pair(value: Any, path: str, problems: Problems, unit: str):
    pair = Numbers(2, Number(unit=unit), _PAIR).read(value, path, problems)
    if pair is not None and not pair[0] < pair[1]:
        problems.add(
            path,
            f"lower limit {pair[0]:g} is not below upper limit {pair[1]:g}; allowed: "
            f"{_PAIR} with lower < upper ({unit})",
        )
        return None
    return pair


def _read_torque(value: Any, path: str, problems: Problems, unit: str) -> float | None:
    return Number(gt=0, unit="N" if unit == "m" else "N m").read(value, path, problems)


_JOINT_TABLES = {
    "q_init": "a table of joint name = value (rad, or m for a prismatic joint)",
    "joint_limits": "a table of joint name = [lower, upper] (rad, or m for a prismatic "
    "joint), within the URDF's limits",
    "max_torque": "a table of joint name = limit > 0 (N m, or N for a prismatic joint)",
}


def _read_joint_table(
    table: Mapping[str, Any],
    key: str,
    path: str,
    problems: Problems,
    tree: RobotTree | None,
    read_value,
) -> dict[str, Any] | None:
    """The optional table ``key`` of joint name -> value, each value read by
    ``read_value(value, path, problems, unit)``; names must be in ``tree``'s joint vector
    (not checked when ``tree`` is ``None``). The entries that read cleanly (a problem for
    each other one); ``None`` when absent or not a table."""
    if key not in table:
        return None
    path = key_path(path, key)
    value = table[key]
    if not isinstance(value, Mapping):
        problems.add(path, f"got {show(value)}; allowed: {_JOINT_TABLES[key]}")
        return None
    out = {}
    for joint, item in value.items():
        item_path = key_path(path, joint)
        if tree is not None and joint not in tree.joint_names:
            problems.add(item_path, _not_in_joint_vector(tree, joint))
            continue
        unit = _unit(tree, joint) if tree is not None else "rad or m"
        checked = read_value(item, item_path, problems, unit)
        if checked is not None:
            out[joint] = checked
    return out


def _not_in_joint_vector(tree: RobotTree, joint: str) -> str:
    allowed = f"allowed: a joint of the robot's joint vector ({listing(tree.joint_names)})"
    if joint in tree.joints:
        link = tree.joints.index(joint)
        if tree.joint_types[link] == "fixed":
            return f"{joint!r} is a fixed joint, not in the joint vector; {allowed}"
        master = tree.joint_names[tree.joint_index[link]]
        return (
            f"{joint!r} is a mimic joint (it follows {master!r}), not in the joint vector; "
            f"{allowed}"
        )
    return f"unknown joint {joint!r}: no joint of the URDF has this name; {allowed}"


def _unit(tree: RobotTree, joint: str) -> str:
    """The unit of a joint-vector entry: m for a prismatic joint, rad otherwise."""
    return "m" if tree.joint_types[tree.joints.index(joint)] == "prismatic" else "rad"


def _tightened_limits(
    tree: RobotTree, given: Mapping[str, tuple[float, float]], path: str, problems: Problems
) -> tuple[tuple[tuple[float, float], ...], set[str]]:
    """Per joint-vector entry the URDF's limits, or the scene's where it gives them within
    the URDF's; and the joints whose given limits are wider (a problem each; the URDF's
    kept for them)."""
    limits, refused = [], set()
    for j, joint in enumerate(tree.joint_names):
        urdf = (float(tree.lower[j]), float(tree.upper[j]))
        if joint not in given:
            limits.append(urdf)
            continue
        lower, upper = given[joint]
        if lower < urdf[0] or upper > urdf[1]:
            problems.add(
                key_path(path, joint),
                f"got [{lower:g}, {upper:g}], wider than the URDF's limits "
                f"[{urdf[0]:g}, {urdf[1]:g}]; allowed: limits within the URDF's (the scene "
                f"may only tighten them, {_unit(tree, joint)})",
            )
            refused.add(joint)
            limits.append(urdf)
        else:
            limits.append((lower, upper))
    return tuple(limits), refused


# --------------------------------------------------------------------------------------
# [[agents]] with kind = "robot_tip"
# --------------------------------------------------------------------------------------


def read_robot_tip(table: Mapping[str, Any], path: str, problems: Problems) -> RobotTipSpec | None:
    """One ``[[agents]]`` table with ``kind = "robot_tip"``; ``None`` on a problem. That
    ``robot`` and ``tip_link`` exist is :func:`check_robot_agents`'s to check."""
    where = "[[agents]] with kind = 'robot_tip'"
    before = len(problems)
    listed = ", ".join(sorted(ROBOT_TIP_KEYS))
    for key in table:
        if key in FROM_URDF:
            problems.add(
                key_path(path, key),
                f"not a key of kind = 'robot_tip': {FROM_URDF[key]}; allowed keys in "
                f"{where}: {listed}",
            )
    others = {k: v for k, v in table.items() if k not in FROM_URDF}
    read_table(others, path, problems, ROBOT_TIP_KEYS, where)
    name = read_key(table, "name", path, Text(), problems)
    read_key(table, "kind", path, Text(choices=("robot_tip",)), problems)
    robot = read_key(table, "robot", path, Text(), problems)
    tip_link = read_key(table, "tip_link", path, Text(), problems)
    tip_radius = read_key(table, "tip_radius", path, _LENGTH, problems)
    friction = read_key(table, "friction", path, Number(ge=0), problems)
    contact = read_key(table, "contact", path, Numbers(2, Number(), "(u, v)"), problems)
    if len(problems) > before:
        return None
    return RobotTipSpec(name, robot, tip_link, tip_radius, friction, contact)


def check_robot_agents(
    robots: Sequence[RobotSpec], agents: Sequence[Any], problems: Problems, path: str = "agents"
) -> None:
    """Problems between ``robots`` and the ``robot_tip`` agents among ``agents`` (their
    ``[[agents]]`` indices give the key paths): a tip's ``robot`` names no robot, its
    ``tip_link`` is no link of that robot, two tips on one link, a robot without a tip."""
    by_name = {robot.name: robot for robot in robots}
    names = listing([repr(name) for name in by_name])
    carried: set[str] = set()
    first_on: dict[tuple[str, str], int] = {}
    for i, agent in enumerate(agents):
        if not isinstance(agent, RobotTipSpec):
            continue
        agent_path = f"{path}[{i}]"
        robot = by_name.get(agent.robot)
        if robot is None:
            allowed = "the name of a [[robots]] table " + (
                f"({names})" if by_name else "(this scene has none)"
            )
            problems.add(
                key_path(agent_path, "robot"),
                f"got {agent.robot!r}, which names no robot; allowed: {allowed}",
            )
            continue
        carried.add(robot.name)
        links = robot.tree.links
        if agent.tip_link not in links:
            shown = listing(list(links[-SHOWN_NAMES:]), SHOWN_NAMES)
            more = "" if len(links) <= SHOWN_NAMES else f" (the last {SHOWN_NAMES} of {len(links)})"
            problems.add(
                key_path(agent_path, "tip_link"),
                f"got {agent.tip_link!r}, which is not a link of robot {robot.name!r}; "
                f"allowed: a link of its URDF, e.g. {shown}{more}",
            )
            continue
        key = (robot.name, agent.tip_link)
        if key in first_on:
            problems.add(
                key_path(agent_path, "tip_link"),
                f"link {agent.tip_link!r} of robot {robot.name!r} already carries agent "
                f"{path}[{first_on[key]}]; allowed: one agent per tip link",
            )
        else:
            first_on[key] = i
    for j, robot in enumerate(robots):
        if robot.name not in carried:
            problems.add(
                f"robots[{j}]",
                f"robot {robot.name!r} carries no agent: nothing sits on it; allowed: a robot "
                "with at least one [[agents]] table of kind = 'robot_tip' whose robot = "
                f"{robot.name!r}",
            )
