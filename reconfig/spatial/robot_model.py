"""A spatial scene's agents as robots: one kinematic tree for the kernels, and the map
between its joint vector and the plan file's joints.

Every agent is a fingertip on a robot (MODEL.md §9). A ``spatial_arm`` agent is a robot
of its own, its DH chain written as a tree by :func:`dh_tree`; ``robot_tip`` agents sit
on the scene's ``[[robots]]`` (URDF trees, ``reconfig.spatial.robot_specs``), several
on one robot when they share its joints. :func:`scene_robots` joins all robots under one
world root (``kernels.spatial.robots``): the joint vector ``q`` (J,) is every robot's
joint vector in turn, robots in the order of their first agent (a DH arm at its agent's
place, a URDF robot at its first ``robot_tip`` agent's).

Bodies (capsules on links; ``kernels.spatial.robots``):

- DH arm: link ``i``'s capsule of ``link_radius`` between the origins of DH frames
  ``i - 1`` and ``i`` (zero-length links have none), the last one stopping a tip radius
  short of the fingertip centre against the object; no self-collision pairs (as for
  ``spatial_arm`` agents always);
- URDF robot: its ``<collision>`` capsules, spheres and boxes (a box as a row of capsules that
  contains it); pairs of its own bodies on links that are not adjacent (joined by one
  joint, fixed together, or joined through links without collision geometry);
- every fingertip: a sphere of ``tip_radius`` at its tip link's origin, exempt against
  the object; bodies of different robots are all checked against each other.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from kernels.spatial import robots as kr
from kernels.spatial.robot_tree import TreeArrays, TreeStructure
from reconfig.config import scene as sc
from reconfig.robots.tree_arrays import KIND
from reconfig.robots.urdf_tree import CollisionCapsule, RobotTree
from reconfig.spatial import scene as sp


def _dh_fixed(a: float, alpha: float, d: float) -> np.ndarray:
    """(4, 4) ``Tz(d) Tx(a) Rx(alpha)``."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1, 0, 0, a], [0, c, -s, 0], [0, s, c, d], [0, 0, 0, 1]], np.float64)


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def dh_tree(agent: sp.SpatialArmSpec) -> RobotTree:
    """The DH arm of a ``spatial_arm`` agent as a tree: links ``base`` (DH frame 0),
    ``link1`` .. ``linkL`` and ``tip`` (DH frame L, the fingertip centre). Link ``i``
    is frame ``i - 1`` turned by joint ``i`` (``Rz(q_i + theta_offset_i)``); DH frame
    ``i`` is ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` in it, so the next joint's origin is that
    times ``Rz(theta_offset_i+1)``, and link ``i`` carries the capsule from its origin to
    frame ``i``'s."""
    L = len(agent.dh)
    names = ("base", *(f"link{i + 1}" for i in range(L)), "tip")
    origins = np.tile(np.eye(4), (L + 2, 1, 1))
    axes = np.zeros((L + 2, 3))
    fixed = [_dh_fixed(a, alpha, d) for a, alpha, d, _ in agent.dh]
    capsules = []
    for i, (_, _, _, offset) in enumerate(agent.dh):
        previous = fixed[i - 1] if i else np.eye(4)
        origins[i + 1] = previous @ _rz(offset)
        axes[i + 1] = (0.0, 0.0, 1.0)
        end = fixed[i][:3, 3]
        if np.linalg.norm(end) > 0:
            capsules.append(
                CollisionCapsule(i + 1, np.zeros(3), end.copy(), agent.link_radius, "dh")
            )
    origins[L + 1] = fixed[-1]
    limits = np.asarray(agent.joint_limits, np.float64)
    return RobotTree(
        name=agent.name,
        links=names,
        parents=(-1, *range(L + 1)),
        joints=("", *(f"joint{i + 1}" for i in range(L)), "tip"),
        joint_types=("fixed", *("revolute",) * L, "fixed"),
        origins=origins,
        axes=axes,
        joint_index=(-1, *range(L), -1),
        multipliers=np.ones(L + 2),
        offsets=np.zeros(L + 2),
        joint_names=tuple(f"joint{i + 1}" for i in range(L)),
        lower=limits[:, 0],
        upper=limits[:, 1],
        capsules=tuple(capsules),
        boxes=(),
        approximated=(),
    )


def box_capsules(box) -> list[CollisionCapsule]:
    """Capsules that together contain a collision box (m, link frame): ``k`` parallel
    strips along its longest axis, side by side along its second, ``k`` the second half
    size over the smallest (rounded up), each of radius ``hypot(h3, h2 / k) <= sqrt(2) h3``
    and as long as the box (its caps overhang the ends by the radius). A plate becomes
    a row of thin capsules, not one capsule as thick as the plate is wide."""
    half = np.asarray(box.half_sizes, np.float64)
    first, second, third = np.argsort(half)[::-1]
    h1, h2, h3 = half[first], half[second], half[third]
    k = max(1, math.ceil(h2 / max(h3, 1e-12) - 1e-9))
    radius = float(np.hypot(h3, h2 / k))
    R, centre = box.origin[:3, :3], box.origin[:3, 3]
    along, across = R[:, first] * h1, R[:, second]
    out = []
    for j in range(k):
        offset = centre + across * (-h2 + (2 * j + 1) * h2 / k)
        out.append(CollisionCapsule(box.link, offset - along, offset + along, radius, "box"))
    return out


@dataclass(frozen=True)
class RobotEntry:
    """One robot of the scene, in the joined tree."""

    name: str
    tree: RobotTree
    from_urdf: bool
    """True for a ``[[robots]]`` entry (the plan's ``robots`` key carries its joints);
    False for a DH arm (its agent's ``contacts[].q``)."""
    joints: slice
    """Its entries of the joined joint vector."""
    link_offset: int
    """Index of its root in the joined tree."""


@dataclass(frozen=True)
class SceneRobots:
    """Every robot of a spatial scene as one tree (module docstring)."""

    robots: tuple[RobotEntry, ...]
    agent_robot: tuple[int, ...]
    """(n,) the robot each agent sits on."""
    kernel: kr.Robots
    """The kernels' arrays (float64)."""
    q_init: np.ndarray
    """(J,) the initial guess: URDF robots' ``q_init``, zeros (clipped) for DH arms."""
    max_torque: np.ndarray | None
    """(J,) N m per joint (inf where unlimited); None when no agent or robot has one."""
    body_names: tuple[str, ...]
    """(B,) each body as reports name it ("link 2 of agent 'a'", "link 'f1_distal' of
    robot 'hand'", "the fingertip of agent 'thumb'")."""

    prismatic: np.ndarray
    """(J,) bool: prismatic joints (their steps are in m)."""
    levers: np.ndarray
    """(B, J) m per rad (1 per m on prismatic joints): no point of body ``b``'s axis
    moves more than ``sum_j levers[b, j] |dq_j|`` when the joints move by ``dq``
    (:func:`_levers`)."""

    @property
    def joints(self) -> int:
        return self.kernel.joints

    def joint_name(self, j: int) -> tuple[str, str]:
        """``(whose, joint name)`` of entry ``j`` of the joint vector: "agent 'a'" for a
        DH arm, "robot 'hand'" for a URDF robot."""
        for entry in self.robots:
            if entry.joints.start <= j < entry.joints.stop:
                whose = "robot" if entry.from_urdf else "agent"
                return f"{whose} {entry.name!r}", entry.tree.joint_names[j - entry.joints.start]
        raise IndexError(j)

    def tip_reach(self, i: int) -> tuple[np.ndarray, float]:
        """``(root (3,), reach m)``: agent ``i``'s robot root in the world and an upper
        bound of the distance from it to the fingertip centre (the joint origins' lengths
        along the path, plus every prismatic joint's largest extension)."""
        k = self.kernel
        s = k.layout.structure
        origins = np.asarray(k.arrays.origins)
        lower, upper = np.asarray(k.lower), np.asarray(k.upper)
        link, reach = k.layout.tip_links[i], 0.0
        while s.parents[s.parents[link]] >= 0:  # up to the robot's root (the world's child)
            reach += float(np.linalg.norm(origins[link][:3, 3]))
            j = s.joint_index[link]
            if s.kinds[link] == KIND["prismatic"] and j >= 0:
                reach += max(abs(lower[j]), abs(upper[j]))
            link = s.parents[link]
        return origins[link][:3, 3].copy(), reach

    def distance_labels(self, object_points: int) -> list[str]:
        """The bodies of each entry of ``kernels.spatial.energy.body_distances``, with
        ``object_points`` entries of the object against the obstacles
        (``kernels.spatial.energy.object_obstacle_count``)."""
        names = self.body_names
        layout = self.kernel.layout
        labels = [f"{b} and an obstacle" for b in names]
        labels += [f"{names[b]} and the object" for b in layout.object_bodies]
        labels += ["the object and an obstacle"] * object_points
        labels += [f"{names[i]} and {names[j]}" for i, j in layout.body_pairs]
        return labels

    def agent_joints(self, i: int) -> slice:
        """The joints of agent ``i``'s robot."""
        return self.robots[self.agent_robot[i]].joints

    def split(self, q: np.ndarray) -> list[np.ndarray]:
        """Per robot, its slice of ``q`` (..., J)."""
        return [np.asarray(q)[..., r.joints] for r in self.robots]


_CACHE: OrderedDict[int, tuple[sc.Scene, SceneRobots]] = OrderedDict()
CACHED_SCENES = 16
"""Scenes whose robots are kept built (the most recently asked)."""


def scene_robots(scene: sc.Scene) -> SceneRobots:
    """The scene's robots joined (module docstring); built once per scene object (the
    last :data:`CACHED_SCENES` kept)."""
    hit = _CACHE.get(id(scene))
    if hit is not None and hit[0] is scene:
        _CACHE.move_to_end(id(scene))
        return hit[1]
    built = _build(scene)
    _CACHE[id(scene)] = (scene, built)
    while len(_CACHE) > CACHED_SCENES:
        _CACHE.popitem(last=False)
    return built


@dataclass(frozen=True)
class _Robot:
    """One robot as :func:`_build` joins it: a DH arm's tree and the agent's limits and
    torques, or a ``[[robots]]`` entry's tree with the scene's tightened limits."""

    name: str
    tree: RobotTree
    from_urdf: bool
    base: tuple
    q_init: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    max_torque: np.ndarray | None


def _robot_of(agent, specs) -> _Robot:
    if agent.kind == "spatial_arm":
        tree = dh_tree(agent)
        torque = None if agent.max_torque is None else np.asarray(agent.max_torque, np.float64)
        zeros = np.zeros(len(agent.dh))
        return _Robot(agent.name, tree, False, agent.base, zeros, tree.lower, tree.upper, torque)
    spec = specs[agent.robot]
    torque = None if spec.max_torque is None else np.asarray(spec.max_torque, np.float64)
    limits = np.asarray(spec.joint_limits, np.float64).reshape(-1, 2)
    return _Robot(
        spec.name,
        spec.tree,
        True,
        spec.base,
        np.asarray(spec.q_init, np.float64),
        limits[:, 0],
        limits[:, 1],
        torque,
    )


def _build(scene: sc.Scene) -> SceneRobots:
    specs = {r.name: r for r in getattr(scene, "robots", ())}
    found: dict[str, _Robot] = {}  # by the agent's name (DH arm) or its robot's
    agent_robot = []
    for agent in scene.agents:
        key = agent.name if agent.kind == "spatial_arm" else f"robots.{agent.robot}"
        if key not in found:
            found[key] = _robot_of(agent, specs)
        agent_robot.append(list(found).index(key))

    parents, kinds, index = [-1], [0], [-1]
    origins, axes, multipliers, offsets = [np.eye(4)], [np.zeros(3)], [1.0], [0.0]
    lower, upper, q_init, torque = [], [], [], []
    entries, robot_of_joint = [], []
    link_of: list[dict[str, int]] = []
    for r, robot in enumerate(found.values()):
        tree = robot.tree
        offset, J0 = len(parents), len(lower)
        for i, parent in enumerate(tree.parents):
            parents.append(0 if parent < 0 else parent + offset)
            kinds.append(KIND[tree.joint_types[i]])
            index.append(-1 if tree.joint_index[i] < 0 else tree.joint_index[i] + J0)
            origins.append(_pose_matrix(robot.base) if parent < 0 else tree.origins[i])
            axes.append(tree.axes[i])
            multipliers.append(float(tree.multipliers[i]))
            offsets.append(float(tree.offsets[i]))
        lower += list(robot.lower)
        upper += list(robot.upper)
        q_init += list(np.clip(robot.q_init, robot.lower, robot.upper))
        torque.append(robot.max_torque)
        robot_of_joint += [r] * len(tree.joint_names)
        entries.append(RobotEntry(robot.name, tree, robot.from_urdf, slice(J0, len(lower)), offset))
        link_of.append({link: i + offset for i, link in enumerate(tree.links)})

    tip_links = []
    for agent, r in zip(scene.agents, agent_robot, strict=True):
        tip = "tip" if agent.kind == "spatial_arm" else agent.tip_link
        tip_links.append(link_of[r][tip])

    bodies = _bodies(scene, entries, link_of, agent_robot, tip_links)
    joint_kind = np.zeros(len(lower), int)
    for i, k in enumerate(index):
        if k >= 0:
            joint_kind[k] = kinds[i]
    max_step = np.where(
        joint_kind == KIND["prismatic"],
        scene.planner.max_prismatic_step,
        scene.planner.max_joint_step,
    )
    layout = kr.RobotsLayout(
        structure=TreeStructure(tuple(parents), tuple(kinds), tuple(index)),
        tip_links=tuple(tip_links),
        tip_robot=tuple(agent_robot),
        joint_robot=tuple(robot_of_joint),
        body_links=tuple(b.link for b in bodies.items),
        tip_bodies=bodies.tip_bodies,
        body_pairs=bodies.pairs,
        object_bodies=bodies.object_bodies,
    )
    f64 = jnp.float64
    kernel = kr.Robots(
        layout,
        TreeArrays(
            jnp.asarray(np.stack(origins), f64),
            jnp.asarray(np.stack(axes), f64),
            jnp.asarray(multipliers, f64),
            jnp.asarray(offsets, f64),
        ),
        jnp.asarray(lower, f64),
        jnp.asarray(upper, f64),
        jnp.asarray(max_step, f64),
        jnp.asarray(np.stack([b.a for b in bodies.items]), f64),
        jnp.asarray(np.stack([b.b for b in bodies.items]), f64),
        jnp.asarray(np.stack([b.object_b for b in bodies.items]), f64),
        jnp.asarray([b.radius for b in bodies.items], f64),
        jnp.asarray([a.tip_radius for a in scene.agents], f64),
    )
    limits = None
    if any(t is not None for t in torque):
        limits = np.concatenate(
            [
                np.full(e.joints.stop - e.joints.start, np.inf) if t is None else t
                for e, t in zip(entries, torque, strict=True)
            ]
        )
    return SceneRobots(
        robots=tuple(entries),
        agent_robot=tuple(agent_robot),
        kernel=kernel,
        q_init=np.asarray(q_init, np.float64),
        max_torque=limits,
        body_names=tuple(b.label for b in bodies.items),
        prismatic=joint_kind == KIND["prismatic"],
        levers=_levers(layout, np.stack(origins), np.asarray(multipliers), lower, upper, bodies),
    )


def _levers(layout, origins, multipliers, lower, upper, bodies) -> np.ndarray:
    """(B, J) travel bounds per joint (:attr:`SceneRobots.levers`): for body ``b`` on
    link ``l``, walking from ``l`` to the root, a revolute joint at link ``i`` moves the
    body's axis by at most its distance from the joint's axis times ``|dq|``, and that
    distance is at most ``max(|a|, |b|)`` plus the lengths of the joint origins between
    ``i`` and ``l``; a prismatic joint moves it by ``|dq|`` and lengthens the distances
    above it by its largest extension; a mimic joint counts ``|multiplier|`` times."""
    s = layout.structure
    levers = np.zeros((len(bodies.items), len(lower)))
    for b, body in enumerate(bodies.items):
        reach = max(np.linalg.norm(body.a), np.linalg.norm(body.b))
        i = body.link
        while s.parents[i] >= 0:
            k = s.joint_index[i]
            if k >= 0:
                m = abs(float(multipliers[i]))
                if s.kinds[i] == KIND["prismatic"]:
                    levers[b, k] += m
                    reach += m * max(abs(lower[k]), abs(upper[k]))
                else:
                    levers[b, k] += m * reach
            reach += float(np.linalg.norm(origins[i][:3, 3]))
            i = s.parents[i]
    return levers


def _pose_matrix(pose) -> np.ndarray:
    x, y, z, w, i, j, k = (float(v) for v in pose)
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (j * j + k * k), 2 * (i * j - k * w), 2 * (i * k + j * w)],
        [2 * (i * j + k * w), 1 - 2 * (i * i + k * k), 2 * (j * k - i * w)],
        [2 * (i * k - j * w), 2 * (j * k + i * w), 1 - 2 * (i * i + j * j)],
    ]
    T[:3, 3] = (x, y, z)
    return T


@dataclass(frozen=True)
class _Body:
    link: int
    a: np.ndarray
    b: np.ndarray
    object_b: np.ndarray
    radius: float
    robot: int
    label: str


@dataclass(frozen=True)
class _Bodies:
    items: list[_Body]
    tip_bodies: tuple[int, ...]
    pairs: tuple[tuple[int, int], ...]
    object_bodies: tuple[int, ...]


def _bodies(scene, entries, link_of, agent_robot, tip_links) -> _Bodies:
    items: list[_Body] = []
    for r, e in enumerate(entries):
        capsules = list(e.tree.capsules) + [c for b in e.tree.boxes for c in box_capsules(b)]
        last = max((c.link for c in capsules), default=-1)
        for c in capsules:
            a, b = np.asarray(c.a, np.float64), np.asarray(c.b, np.float64)
            object_b = b
            if not e.from_urdf:
                label = f"link {c.link} of agent {e.name!r}"
                if c.link == last:  # the DH arm's last link ends at the fingertip centre
                    length = np.linalg.norm(b - a)
                    tip_r = scene.agents[agent_robot.index(r)].tip_radius
                    object_b = a + max(length - tip_r, 0.0) / max(length, 1e-12) * (b - a)
            else:
                label = f"link {e.tree.links[c.link]!r} of robot {e.name!r}"
            items.append(_Body(c.link + e.link_offset, a, b, object_b, float(c.radius), r, label))
    tip_bodies = []
    for agent, link, r in zip(scene.agents, tip_links, agent_robot, strict=True):
        tip_bodies.append(len(items))
        zero = np.zeros(3)
        items.append(
            _Body(
                link,
                zero,
                zero,
                zero,
                agent.tip_radius,
                r,
                f"the fingertip of agent {agent.name!r}",
            )
        )
    tips = set(tip_bodies)
    pairs = []
    for i in range(len(items)):
        for j in range(i + 1, len(items)):
            bi, bj = items[i], items[j]
            if bi.robot != bj.robot:
                pairs.append((i, j))
            elif entries[bi.robot].from_urdf and not _adjacent(
                entries[bi.robot], bi.link, bj.link, {b.link for b in items if b.robot == bi.robot}
            ):
                pairs.append((i, j))
    object_bodies = tuple(i for i in range(len(items)) if i not in tips)
    return _Bodies(items, tuple(tip_bodies), tuple(pairs), object_bodies)


def _adjacent(entry: RobotEntry, a: int, b: int, with_geometry: set[int]) -> bool:
    """Whether links ``a`` and ``b`` (joined-tree indices) of one robot are adjacent:
    the same link, or every link strictly between them on the tree path has no
    collision geometry."""
    if a == b:
        return True
    offset = entry.link_offset
    parents = entry.tree.parents

    def up(link):
        chain = [link]
        while parents[chain[-1] - offset] >= 0:
            chain.append(parents[chain[-1] - offset] + offset)
        return chain

    pa, pb = up(a), up(b)
    common = next(x for x in pa if x in set(pb))
    between = pa[1 : pa.index(common)] + pb[1 : pb.index(common)]
    if common not in (a, b):
        between.append(common)
    return not any(x in with_geometry for x in between)


# --------------------------------------------------------------------------- plan files


def plan_joints(robots: SceneRobots, q: np.ndarray) -> tuple[list, list]:
    """The plan file's joints from joint vectors ``q`` (S, J): per agent its
    ``contacts[].q`` (S, L) for a DH arm, None for a ``robot_tip`` (its robot's joints
    carry it); and per URDF robot ``(name, joint names, (S, J_r))`` for the steps'
    ``robots`` key (FORMATS.md, "Robots from URDF")."""
    q = np.asarray(q, np.float64)
    per_agent = [
        None if robots.robots[r].from_urdf else q[:, robots.robots[r].joints]
        for r in robots.agent_robot
    ]
    per_robot = [
        (e.name, list(e.tree.joint_names), q[:, e.joints]) for e in robots.robots if e.from_urdf
    ]
    return per_agent, per_robot


def joint_vectors(robots: SceneRobots, scene: sc.Scene, plan: dict) -> np.ndarray:
    """(S, J) the joint vectors of a plan's steps: DH arms from their agents'
    ``contacts[].q``, URDF robots from the steps' ``robots`` entries of their name. The
    plan must already match the scene (``reconfig.verify.scene_identity``)."""
    steps = plan["steps"]
    q = np.zeros((len(steps), robots.joints))
    for k, step in enumerate(steps):
        listed = {r["name"]: r["q"] for r in step.get("robots", [])}
        for r, entry in enumerate(robots.robots):
            if entry.from_urdf:
                q[k, entry.joints] = listed[entry.name]
            else:
                i = robots.agent_robot.index(r)
                q[k, entry.joints] = step["contacts"][i]["q"]
    return q


def joint_mismatches(robots: SceneRobots, scene: sc.Scene, plan: dict) -> list[str]:
    """What keeps a plan's joints from matching the scene's robots (empty: they match):
    a DH arm agent's ``q`` of the wrong length, a ``robot_tip`` contact with a ``q``, a
    step whose ``robots`` do not list the scene's URDF robots in order with their joint
    names and as many values."""
    problems = []
    urdf = [e for e in robots.robots if e.from_urdf]
    for k, step in enumerate(plan["steps"]):
        for i, (contact, r) in enumerate(zip(step["contacts"], robots.agent_robot, strict=True)):
            entry = robots.robots[r]
            name = scene.agents[i].name
            if entry.from_urdf and "q" in contact:
                problems.append(
                    f"steps[{k}].contacts[{i}] has a q; agent {name!r} is a robot_tip (its "
                    f"joints are in steps[{k}].robots, robot {entry.name!r})"
                )
            elif not entry.from_urdf:
                count = entry.joints.stop - entry.joints.start
                got = len(contact.get("q", []))
                if got != count:
                    problems.append(
                        f"steps[{k}].contacts[{i}].q has {got} angles; agent {name!r} has "
                        f"{count} joints"
                    )
        listed = step.get("robots", [])
        names = [r.get("name") for r in listed]
        if names != [e.name for e in urdf]:
            problems.append(
                f"steps[{k}].robots list {names}, not the scene's robots "
                f"{[e.name for e in urdf]} in order"
            )
            continue
        for j, (item, entry) in enumerate(zip(listed, urdf, strict=True)):
            if list(item.get("joints", [])) != list(entry.tree.joint_names):
                problems.append(
                    f"steps[{k}].robots[{j}].joints are not robot {entry.name!r}'s joint "
                    f"vector {list(entry.tree.joint_names)}"
                )
            elif len(item.get("q", [])) != len(entry.tree.joint_names):
                problems.append(
                    f"steps[{k}].robots[{j}].q has {len(item.get('q', []))} values; robot "
                    f"{entry.name!r} has {len(entry.tree.joint_names)} joints"
                )
    return problems
