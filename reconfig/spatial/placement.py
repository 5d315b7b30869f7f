"""Initial placement of the spatial robots at their scene contacts.

Each agent's fingertip centre must sit at ``p + r_tip n``: the object's contact point
``p`` (the scene's chart-0 ``contact = [u, v]``) pushed out along the outward normal
``n``. The arm reaches it with its last link pointing into the object (the fingertip
frame's z axis along ``-n``, or tilted from it by :data:`APPROACH_TILT` towards one of
:data:`APPROACH_AZIMUTHS` sides: the sphere then touches off its axis), at one of
:data:`APPROACH_ROLLS` roll angles about that axis, by
damped least squares from several starts (``kernels.spatial.robots.inverse_kinematics``
of the agent's robot alone; a robot carrying several fingertips, a hand, is placed as
:func:`initial_state` says).
Of the solutions within :data:`REACH_TOLERANCE` it keeps the one that can best carry
the object to its goal: each is tracked along the straight carry from start to goal
(:data:`CARRY_STEPS` object poses, position linear and rotation slerped, the fingertip
fixed on the object, IK warm-started from the previous pose), and the one whose track
keeps the widest joint-limit margin while it reaches every pose
(:data:`CARRY_REACH_TOLERANCE`) with no joint turning more than :data:`CARRY_JOINT_STEP`
per pose wins; when no track is clean, the one that misses least. (Choosing by the
start's margin alone can put a wrist where the turn to the goal drives it through its
singularity into a limit.) The contact state
follows from it: ``u_f`` is the finger's own point that touches (direction ``-n`` in the
tip frame), ``psi`` the angle with ``C_f = C_o Q(psi)``. Both surfaces' coordinates are
re-charted away from chart poles.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se3
from kernels.spatial import contact as spatial_contact
from kernels.spatial import robot_tree_ik
from kernels.spatial import robots as kr
from kernels.spatial import surfaces as ss
from reconfig.config import scene as sc
from reconfig.errors import KinematicsError
from reconfig.spatial.model import object_surface, segment_poses
from reconfig.spatial.robot_model import scene_robots

REACH_TOLERANCE = 1e-7  # m, and rad of fingertip orientation
STARTS = 16
APPROACH_ROLLS = 8
APPROACH_TILT = 0.3  # rad between the last link's axis and -n in the tilted approaches
APPROACH_AZIMUTHS = 6
IK_ITERATIONS = 60
CARRY_STEPS = 64  # object poses along the straight carry from start to goal
CARRY_IK_ITERATIONS = 8  # per carry pose, warm-started from the previous one
CARRY_REACH_TOLERANCE = 1e-4  # m of fingertip miss (position plus tip radius times rotation)
CARRY_JOINT_STEP = 0.25  # rad per carry pose: a larger turn is a pass near a singularity
CARRY_CANDIDATES = 64  # reaching solutions tracked, those with the widest start margin
TREE_IK_ITERATIONS = 100  # a URDF robot's fingertips placed together from q_init


@functools.partial(jax.jit, static_argnames=("iterations",))
def _reach(robot, rotations, target, starts, iterations):
    """IK of a one-fingertip ``robot`` (``kernels.spatial.robots.Robots``) from every
    start (S, L) to every fingertip rotation (A, 3, 3) at ``target``."""

    def one(R, q0):
        q, miss, turn = kr.inverse_kinematics(
            robot, R[None], target[None], q0, iterations, orientation_weight=0.05
        )
        return q, miss[0], turn[0]

    per_start = jax.vmap(one, in_axes=(None, 0))
    return jax.vmap(per_start, in_axes=(0, None))(rotations, starts)


@functools.partial(jax.jit, static_argnames=("iterations",))
def _carry(robot, tip_radius, q_starts, poses, iterations):
    """Track every start (C, L) of a one-fingertip ``robot`` with its fingertip fixed in
    the object frame along the object ``poses`` (M, 7), world: per start the largest
    fingertip miss (m, position plus ``tip_radius`` times rotation), the largest joint
    turn between poses (rad) and the smallest joint-limit margin (rad) along the track."""
    R_0, p_0 = se3.quat_to_matrix(poses[0, 3:]), poses[0, :3]

    def one(q_0):
        R_tip, p_tip = (x[0] for x in kr.tip_frames(robot, kr.link_poses(robot, q_0)))
        R_in_object, p_in_object = R_0.T @ R_tip, R_0.T @ (p_tip - p_0)

        def step(q, T):
            R_O = se3.quat_to_matrix(T[3:])
            q_next, miss, turn = kr.inverse_kinematics(
                robot, (R_O @ R_in_object)[None], (T[:3] + R_O @ p_in_object)[None], q,
                iterations, orientation_weight=0.05,
            )  # fmt: skip
            margin = jnp.min(kr.joint_limit_margin(robot, q_next))
            return q_next, (miss[0] + tip_radius * turn[0], jnp.max(jnp.abs(q_next - q)), margin)

        _, (miss, jump, margin) = jax.lax.scan(step, q_0, poses[1:])
        start_margin = jnp.min(kr.joint_limit_margin(robot, q_0))
        return jnp.max(miss), jnp.max(jump), jnp.minimum(jnp.min(margin), start_margin)

    return jax.vmap(one)(q_starts)


def carry_choice(ok, start_margin, track) -> int:
    """The index of the start solution to keep (module docstring): of the
    :data:`CARRY_CANDIDATES` reaching (``ok``) solutions with the widest
    ``start_margin``, the one whose ``track(q_indices) -> (miss, jump, margin)`` is clean
    with the widest margin, else the one that misses least."""
    order = np.argsort(np.where(ok, -start_margin, np.inf), kind="stable")
    chosen = order[: min(CARRY_CANDIDATES, int(ok.sum()))]
    padded = np.resize(chosen, CARRY_CANDIDATES)  # one compiled shape
    miss, jump, margin = (np.asarray(x)[: chosen.size] for x in track(padded))
    clean = (miss <= CARRY_REACH_TOLERANCE) & (jump <= CARRY_JOINT_STEP)
    if clean.any():
        return int(chosen[np.argmax(np.where(clean, margin, -np.inf))])
    return int(chosen[np.argmin(miss)])


def approach_rotations(
    normal: np.ndarray,
    rolls: int = APPROACH_ROLLS,
    tilt: float = APPROACH_TILT,
    azimuths: int = APPROACH_AZIMUTHS,
) -> np.ndarray:
    """((1 + azimuths) rolls, 3, 3) fingertip rotations whose z axis (the last link's
    direction) points into the object: along ``-normal``, and tilted from it by ``tilt``
    (rad) towards ``azimuths`` evenly spaced sides; each at ``rolls`` roll angles about
    that axis."""
    n = np.asarray(normal, np.float64)
    a, b = _perpendiculars(n)
    directions = [n] + [
        np.cos(tilt) * n + np.sin(tilt) * (np.cos(t) * a + np.sin(t) * b)
        for t in np.linspace(0.0, 2 * np.pi, azimuths, endpoint=False)
    ]
    out = []
    for d in directions:
        z = -d
        x0, y0 = _perpendiculars(z)
        for angle in np.linspace(0.0, 2 * np.pi, rolls, endpoint=False):
            x = np.cos(angle) * x0 + np.sin(angle) * y0
            out.append(np.stack([x, np.cross(z, x), z], axis=1))
    return np.stack(out)


def _perpendiculars(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``z`` to a right-handed frame ``(x, y, z)``."""
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return x, np.cross(z, x)


def _finger_state(finger, surface, uv_o, chart_o, R_tip, R_O):
    """``(u_f, chart_f, psi)`` of a fingertip with world rotation ``R_tip`` touching the
    object (rotation ``R_O``) at ``uv_o``."""
    _, C_o = spatial_contact.contact_frame(surface, uv_o, chart_o)
    n = R_O @ C_o[:, 2]
    d = R_tip.T @ (-n) * finger.radius  # the touching finger point, tip frame
    best = None
    for chart in (0, 1):
        uv = ss.chart_coordinates(finger, d, chart)
        if best is None or abs(np.cos(uv[0])) > abs(np.cos(best[0][0])):
            best = (uv, chart)
    uv_f, chart_f = best
    _, C_f = spatial_contact.contact_frame(finger, uv_f, jnp.int32(chart_f))
    Q = (R_O @ C_o).T @ (R_tip @ C_f)
    psi = jnp.arctan2(-Q[0, 1], Q[0, 0])
    return uv_f, chart_f, psi


def initial_state(scene: sc.Scene, seed: int = 0):
    """``(contacts, q)``: the start's contact states (fields with a leading agent axis)
    and the joint vector (J,) of every robot (``reconfig.spatial.robot_model``). Raises
    :class:`KinematicsError` naming an agent that cannot reach its contact.

    A robot that carries one fingertip (a DH arm, or a URDF arm) is placed as the module
    docstring says, its first start its ``q_init`` (zeros, clipped, for a DH arm). A
    robot with several fingertips (a hand) places them together, positions only, by
    damped least squares over its whole tree from the scene's ``q_init``
    (``kernels.spatial.robot_tree_ik``): the fingertips' orientations are what that grasp
    gives, and each contact's point on its fingertip follows from it."""
    surface = object_surface(scene.object.shape)
    robots = scene_robots(scene)
    T = jnp.asarray(scene.object.start, jnp.float64)
    R_O = se3.quat_to_matrix(T[3:])
    targets, frames = [], []
    for agent in scene.agents:
        uv_o, chart_o = jnp.asarray(agent.contact, jnp.float64), jnp.int32(0)
        uv_o, chart_o, _ = ss.recharted(surface, uv_o, chart_o, jnp.float64(0.0))
        p, C_o = spatial_contact.contact_frame(surface, uv_o, chart_o)
        targets.append(np.asarray(T[:3] + R_O @ (p + agent.tip_radius * C_o[:, 2])))
        frames.append((uv_o, chart_o, C_o))
    q = robots.q_init.copy()
    rng = np.random.default_rng(seed)  # one stream: the arms draw their starts in turn
    for r, entry in enumerate(robots.robots):
        agents = [i for i, ar in enumerate(robots.agent_robot) if ar == r]
        if len(agents) > 1:
            q[entry.joints] = _place_tree(scene, robots, entry, agents, np.stack(targets), q)
        else:
            (i,) = agents
            q[entry.joints] = _place_single(
                scene, i, q[entry.joints], targets[i], frames[i][2], R_O, rng
            )
    poses = kr.link_poses(robots.kernel, jnp.asarray(q))
    R_tips, _ = kr.tip_frames(robots.kernel, poses)
    states = []
    for i, agent in enumerate(scene.agents):
        uv_o, chart_o, _ = frames[i]
        finger = ss.Sphere(jnp.float64(agent.tip_radius))
        uv_f, chart_f, psi = _finger_state(finger, surface, uv_o, chart_o, R_tips[i], R_O)
        states.append(
            spatial_contact.ContactState(uv_f, uv_o, psi, jnp.int32(chart_f), jnp.int32(chart_o))
        )
    contacts = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)
    return contacts, q


def _place_tree(scene, robots, entry, agents, targets, q) -> np.ndarray:
    """The joints of URDF robot ``entry`` placing its fingertips (agents ``agents``) at
    ``targets[agents]`` from ``q`` (the scene's ``q_init``)."""
    k = robots.kernel
    lower, upper = np.asarray(k.lower), np.asarray(k.upper)
    fixed = np.ones(robots.joints, bool)
    fixed[entry.joints] = False
    # Joints of other robots stay where they are: their limits pin them.
    lo = np.where(fixed, q, lower)
    hi = np.where(fixed, q, upper)
    links = tuple(k.layout.tip_links[i] for i in agents)
    solved = robot_tree_ik.solve_tips(
        k.layout.structure,
        k.arrays,
        jnp.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
        jnp.asarray(q),
        links,
        jnp.zeros((len(links), 3)),
        jnp.asarray(targets[list(agents)]),
        jnp.asarray(lo),
        jnp.asarray(hi),
        TREE_IK_ITERATIONS,
    )
    miss = np.asarray(solved.miss)
    if np.max(miss) > REACH_TOLERANCE:
        worst = int(np.argmax(miss))
        i = agents[worst]
        agent = scene.agents[i]
        raise KinematicsError(
            f"agents[{i}] ({agent.name!r}) cannot reach its initial contact {agent.contact}: "
            f"robot {entry.name!r} placing all its fingertips together from its q_init "
            f"misses the fingertip centre {np.round(targets[i], 4).tolist()} by "
            f"{miss[worst]:.3g} m within the joint limits; allowed: contacts the robot "
            "reaches together (move the contacts, the base, or q_init nearer the grasp)"
        )
    return np.asarray(solved.q)[entry.joints]


def _one_robot(scene: sc.Scene, i: int):
    """Agent ``i``'s robot alone, as the kernels' :class:`~kernels.spatial.robots.Robots`
    (its joints in the order of its slice of the scene's joint vector)."""
    agent = scene.agents[i]
    robots = tuple(
        r for r in getattr(scene, "robots", ()) if r.name == getattr(agent, "robot", None)
    )
    alone = dataclasses.replace(scene, agents=(agent,), robots=robots)
    return scene_robots(alone).kernel


def _place_single(scene, i, q_init, target, C_o, R_O, rng) -> np.ndarray:
    """The joints of agent ``i``'s robot, which carries no other fingertip, at its start
    contact (module docstring); ``q_init`` (L,) is the first start."""
    agent = scene.agents[i]
    robot = _one_robot(scene, i)
    goal_track = jnp.asarray(segment_poses(scene.object.start, scene.object.goal, CARRY_STEPS))
    target = jnp.asarray(target)
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    starts = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi), (STARTS, lo.size))
    starts[0] = q_init
    rotations = approach_rotations(np.asarray(R_O @ C_o[:, 2]))
    q, miss, turn = (
        np.asarray(x).reshape(-1, *np.shape(x)[2:])
        for x in _reach(robot, jnp.asarray(rotations), target, jnp.asarray(starts), IK_ITERATIONS)
    )
    ok = (miss <= REACH_TOLERANCE) & (turn <= REACH_TOLERANCE)
    if not ok.any():
        raise KinematicsError(
            f"agents[{i}] ({agent.name!r}) cannot reach its initial contact {agent.contact}:"
            f" the fingertip centre {np.round(np.asarray(target), 4).tolist()} is "
            f"{miss.min():.3g} m out of reach within the joint limits with the fingertip "
            "pointing at the object; allowed: a contact the arm reaches"
        )
    tip_radius = jnp.float64(agent.tip_radius)

    def track(indices):
        return _carry(robot, tip_radius, jnp.asarray(q[indices]), goal_track, CARRY_IK_ITERATIONS)

    start_margin = np.min(np.minimum(q - lo, hi - q), axis=1)
    return q[carry_choice(ok, start_margin, track)]
