"""A robot's kinematic tree read from URDF (FORMATS.md, "Robots from URDF").

The URDF is read with ``yourdfpy`` (no XML is parsed here); this module checks what the
planner relies on and turns the robot into plain arrays:

- the links in tree order (every parent before its children), the root first, each with
  the joint that carries it: its ``origin`` (4x4, in the parent link's frame; xyz, then
  rpy as fixed-axis roll-pitch-yaw ``Rz(y) Ry(p) Rx(r)``), its type and unit ``axis``;
- the joint vector: the movable (revolute, continuous, prismatic) joints that are not
  ``mimic``, in the order they appear in the URDF file, with their limits (rad or m;
  continuous joints ``[-inf, inf]``); a ``mimic`` joint takes
  ``multiplier * q_master + offset``;
- collision primitives per link (sphere, capsule, box; a cylinder is kept as the capsule
  that contains it; a mesh becomes the bounding capsule of its vertices, and
  :attr:`RobotTree.approximated` names those links so that ``reconfig check`` can say so).

Every problem is added to a :class:`~reconfig.config.settings.Problems` list under the
scene key that named the file (``robots[0].urdf``): a missing or unreadable file, XML
yourdfpy cannot read, joints naming unknown links, a link with two parents or a loop,
several roots, floating or planar joints, a non-unit axis, a movable joint without
limits, a mimic of an unknown or mimicking joint, a collision geometry yourdfpy does not
read (``<capsule>``: write the cylinder that contains it).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reconfig.config.settings import Problems
from reconfig.errors import SceneError

MOVABLE = ("revolute", "continuous", "prismatic")
SUPPORTED = (*MOVABLE, "fixed")
CAPSULE_PROBLEM = (
    "a collision geometry yourdfpy does not read (<capsule>); allowed: box, cylinder "
    "(checked as the capsule that contains it: write the capsule as a cylinder of its "
    "radius and cylindrical length), sphere, mesh"
)
AXIS_TOLERANCE = 1e-6
"""A joint axis is unit when its norm is within this of 1."""


@dataclass(frozen=True)
class CollisionCapsule:
    """A capsule on link ``link``: the segment ``a``-``b`` (m, link frame) swept by a
    sphere of ``radius`` m (``a == b``: a sphere)."""

    link: int
    a: np.ndarray  # (3,)
    b: np.ndarray  # (3,)
    radius: float
    source: str  # "sphere", "cylinder", "mesh"


@dataclass(frozen=True)
class CollisionBox:
    """A box on link ``link``: centre pose ``origin`` (4x4, link frame), half sizes m."""

    link: int
    origin: np.ndarray  # (4, 4)
    half_sizes: np.ndarray  # (3,)


@dataclass(frozen=True)
class RobotTree:
    """A URDF robot as arrays; ``L`` links in tree order, ``n`` entries in the joint vector."""

    name: str
    links: tuple[str, ...]  # (L,) link names; links[0] is the root
    parents: tuple[int, ...]  # (L,) index of each link's parent link; -1 for the root
    joints: tuple[str, ...]  # (L,) name of the joint carrying each link; "" for the root
    joint_types: tuple[str, ...]  # (L,) "fixed", "revolute", "continuous", "prismatic"
    origins: np.ndarray  # (L, 4, 4) joint origin in the parent link's frame
    axes: np.ndarray  # (L, 3) unit joint axis in the joint frame (zeros when fixed)
    joint_index: tuple[int, ...]  # (L,) entry of q that drives the joint; -1 when fixed
    multipliers: np.ndarray  # (L,) q_joint = multiplier * q[joint_index] + offset
    offsets: np.ndarray  # (L,) rad or m
    joint_names: tuple[str, ...]  # (n,) the joint vector, URDF file order
    lower: np.ndarray  # (n,) rad or m
    upper: np.ndarray  # (n,) rad or m
    capsules: tuple[CollisionCapsule, ...]
    boxes: tuple[CollisionBox, ...]
    approximated: tuple[str, ...]  # links whose mesh collisions are bounding capsules

    def link_index(self, name: str) -> int:
        """Index of link ``name`` (ValueError when it is not in the tree)."""
        return self.links.index(name)


def load_robot_tree(path: str | os.PathLike[str]) -> RobotTree:
    """:func:`read_robot_tree` of one file, raising :class:`SceneError` on any problem."""
    problems = Problems()
    tree = read_robot_tree(Path(path), os.fspath(path), problems)
    if problems:
        raise SceneError(problems.messages, os.fspath(path))
    assert tree is not None
    return tree


def read_robot_tree(path: Path, key: str, problems: Problems) -> RobotTree | None:
    """The robot of the URDF at ``path``; every problem is added under ``key``."""
    import yourdfpy  # imported here: only scenes with robots need it

    if not path.is_file():
        problems.add(key, f"{path}: no such file; allowed: the path of a URDF file")
        return None
    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as e:  # yourdfpy raises many kinds; all mean "not a URDF it reads"
        if "capsule" in str(e):
            problems.add(key, f"{path}: {CAPSULE_PROBLEM}")
        else:
            problems.add(key, f"{path}: not a URDF yourdfpy can read ({e}); allowed: a URDF file")
        return None
    robot = urdf.robot
    before = len(problems)
    order = _tree_order(robot, key, problems)
    if order is None:
        return None
    by_child = {j.child: j for j in robot.joints}
    for j in robot.joints:
        _check_joint(j, key, problems)
    if len(problems) > before:
        return None
    movable = [j for j in robot.joints if j.type in MOVABLE and j.mimic is None]
    joint_names = tuple(j.name for j in movable)
    names = {j.name: j for j in robot.joints}
    for j in robot.joints:
        if j.mimic is None:
            continue
        master = names.get(j.mimic.joint)
        if master is None or master.type not in MOVABLE or master.mimic is not None:
            problems.add(
                key,
                f"joint {j.name!r} mimics {j.mimic.joint!r}, which is not a movable joint "
                "of this URDF that mimics no other; allowed: a mimic of a revolute, "
                "continuous or prismatic joint",
            )
    if len(problems) > before:
        return None

    link_position = {name: i for i, name in enumerate(order)}
    L = len(order)
    parents, joints, types, index = [-1], [""], ["fixed"], [-1]
    origins = np.tile(np.eye(4), (L, 1, 1))
    axes = np.zeros((L, 3))
    multipliers, offsets = np.ones(L), np.zeros(L)
    for i, name in enumerate(order[1:], start=1):
        j = by_child[name]
        parents.append(link_position[j.parent])
        joints.append(j.name)
        types.append(j.type)
        if j.origin is not None:
            origins[i] = np.asarray(j.origin, np.float64)
        if j.type in MOVABLE:
            axes[i] = _axis(j)
            driver = names[j.mimic.joint] if j.mimic is not None else j
            index.append(joint_names.index(driver.name))
            if j.mimic is not None:
                multipliers[i] = 1.0 if j.mimic.multiplier is None else j.mimic.multiplier
                offsets[i] = 0.0 if j.mimic.offset is None else j.mimic.offset
        else:
            index.append(-1)
    lower = np.array([_limits(j)[0] for j in movable], np.float64)
    upper = np.array([_limits(j)[1] for j in movable], np.float64)
    capsules, boxes, approximated = _collisions(robot, link_position, path, key, problems)
    if len(problems) > before:
        return None
    return RobotTree(
        name=robot.name,
        links=tuple(order),
        parents=tuple(parents),
        joints=tuple(joints),
        joint_types=tuple(types),
        origins=origins,
        axes=axes,
        joint_index=tuple(index),
        multipliers=multipliers,
        offsets=offsets,
        joint_names=joint_names,
        lower=lower,
        upper=upper,
        capsules=tuple(capsules),
        boxes=tuple(boxes),
        approximated=tuple(approximated),
    )


def _tree_order(robot, key: str, problems: Problems) -> list[str] | None:
    """The link names, root first, each parent before its children; None on a problem."""
    links = [link.name for link in robot.links]
    known = set(links)
    before = len(problems)
    parent_of: dict[str, str] = {}
    for j in robot.joints:
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in known:
                problems.add(
                    key,
                    f"joint {j.name!r} names {role} link {link!r}, which the URDF does not "
                    f"define; allowed: one of its links ({', '.join(links)})",
                )
        if j.child in parent_of:
            problems.add(
                key,
                f"link {j.child!r} is the child of two joints (its parents "
                f"{parent_of[j.child]!r} and {j.parent!r}): a closed loop; allowed: a tree, "
                "each link the child of at most one joint",
            )
        parent_of.setdefault(j.child, j.parent)
    if len(problems) > before:
        return None
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        what = ", ".join(repr(r) for r in roots) if roots else "none (every link has a parent)"
        problems.add(
            key,
            f"the URDF's links form no single tree: roots {what}; allowed: exactly one link "
            "that is no joint's child",
        )
        return None
    children: dict[str, list[str]] = {}
    for j in robot.joints:  # file order, so siblings keep the URDF's order
        children.setdefault(j.parent, []).append(j.child)
    order, stack = [], [roots[0]]
    while stack:
        name = stack.pop()
        order.append(name)
        stack.extend(reversed(children.get(name, [])))
    if len(order) != len(links):
        cut = sorted(known - set(order))
        problems.add(
            key,
            f"links {', '.join(map(repr, cut))} are not reachable from the root "
            f"{roots[0]!r} (a loop); allowed: a tree",
        )
        return None
    return order


def _check_joint(j, key: str, problems: Problems) -> None:
    if j.type not in SUPPORTED:
        problems.add(
            key,
            f"joint {j.name!r} has type {j.type!r}; allowed: {', '.join(SUPPORTED)}",
        )
        return
    if j.type in MOVABLE:
        axis = [float(x) for x in _axis(j, normalise=False)]
        norm = float(np.linalg.norm(axis))
        if not abs(norm - 1.0) <= AXIS_TOLERANCE:
            problems.add(
                key,
                f"joint {j.name!r} has axis {axis} of norm {norm:.6g}; allowed: a unit vector",
            )
    if j.type in ("revolute", "prismatic") and j.mimic is None:
        limit = j.limit
        lo = None if limit is None else limit.lower
        hi = None if limit is None else limit.upper
        if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            problems.add(
                key,
                f"joint {j.name!r} ({j.type}) has limits [{lo}, {hi}]; allowed: "
                "<limit lower=... upper=...> with finite lower < upper",
            )


def _axis(j, normalise: bool = True) -> np.ndarray:
    axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, np.float64)
    return axis / np.linalg.norm(axis) if normalise else axis


def _limits(j) -> tuple[float, float]:
    if j.type == "continuous":
        return -math.inf, math.inf
    return float(j.limit.lower), float(j.limit.upper)


def _collisions(robot, link_position: dict[str, int], path: Path, key: str, problems: Problems):
    capsules: list[CollisionCapsule] = []
    boxes: list[CollisionBox] = []
    approximated: list[str] = []
    for link in robot.links:
        i = link_position[link.name]
        for c in link.collisions:
            origin = np.eye(4) if c.origin is None else np.asarray(c.origin, np.float64)
            g = c.geometry
            if g is None or not any((g.box, g.cylinder, g.sphere, g.mesh)):
                problems.add(key, f"link {link.name!r} has {CAPSULE_PROBLEM}")
                continue
            if g.sphere is not None:
                centre = origin[:3, 3]
                capsules.append(
                    CollisionCapsule(i, centre, centre.copy(), float(g.sphere.radius), "sphere")
                )
            elif g.cylinder is not None:
                half = 0.5 * float(g.cylinder.length) * origin[:3, 2]
                centre = origin[:3, 3]
                capsules.append(
                    CollisionCapsule(
                        i, centre - half, centre + half, float(g.cylinder.radius), "cylinder"
                    )
                )
            elif g.box is not None:
                boxes.append(CollisionBox(i, origin, 0.5 * np.asarray(g.box.size, np.float64)))
            else:
                capsule = _mesh_capsule(i, g.mesh, origin, path, link.name, key, problems)
                if capsule is not None:
                    capsules.append(capsule)
                    if link.name not in approximated:
                        approximated.append(link.name)
    return capsules, boxes, approximated


def _mesh_capsule(i, mesh, origin, path: Path, link: str, key: str, problems: Problems):
    """The capsule along the principal axis of a mesh's vertices (link frame) that
    contains every vertex."""
    import trimesh

    name = mesh.filename
    for prefix in ("file://", "package://"):
        if name.startswith(prefix):
            name = name[len(prefix) :]
    file = (path.parent / name) if not os.path.isabs(name) else Path(name)
    try:
        loaded = trimesh.load(str(file), force="mesh")
        vertices = np.asarray(loaded.vertices, np.float64)
    except Exception as e:
        problems.add(
            key,
            f"link {link!r}: collision mesh {mesh.filename!r} cannot be read ({e}); "
            "allowed: a mesh file trimesh reads, relative to the URDF",
        )
        return None
    if len(vertices) == 0:
        problems.add(key, f"link {link!r}: collision mesh {mesh.filename!r} has no vertices")
        return None
    scale = 1.0 if mesh.scale is None else np.asarray(mesh.scale, np.float64)
    points = (vertices * scale) @ origin[:3, :3].T + origin[:3, 3]
    return bounding_capsule(i, points)


def bounding_capsule(link: int, points: np.ndarray) -> CollisionCapsule:
    """A capsule containing ``points`` (N, 3) m: its segment on their principal axis
    through their centroid, its ends pulled in from the extreme points by the largest
    distance from that axis, its radius the largest distance of a point from the segment."""
    centre = points.mean(axis=0)
    d = points - centre
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    axis = vt[0]
    along = d @ axis
    radial = float(np.linalg.norm(d - np.outer(along, axis), axis=1).max())
    lo, hi = float(along.min()) + radial, float(along.max()) - radial
    if lo > hi:  # shorter than wide: a sphere
        lo = hi = 0.5 * (lo + hi)
    a, b = centre + lo * axis, centre + hi * axis
    t = np.clip(along, lo, hi)
    radius = float(np.linalg.norm(d - np.outer(t, axis), axis=1).max())
    return CollisionCapsule(link, a, b, radius, "mesh")
