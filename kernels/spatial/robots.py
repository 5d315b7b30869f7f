"""A spatial scene's robots as one kinematic tree: fingertips, bodies, Jacobians, IK.

Every spatial system is a tree (MODEL.md §9): a DH arm is a chain, a hand on an arm a
branching URDF tree. The scene's robots hang from one world root (link 0, at the world
origin) by fixed joints at their base poses, so their joint vectors concatenate into one
``q`` (J,) and one forward pass (``kernels.spatial.robot_tree.link_poses``) places every
link. An agent is a fingertip: a sphere of ``tip_radius`` centred at its tip link's
origin. Fingertips on one robot share its joints; fingertips on different robots share
none.

:class:`Robots` is a pytree whose static part (the tree's structure, which link carries
each fingertip and body, which bodies are checked against each other) is its tree
definition, so a jitted function compiles once per robot layout and takes the arrays as
traced inputs.

Bodies are capsules on links (segment ``a``-``b`` in the link frame, radius m; ``a ==
b``: a sphere), the fingertip spheres among them. Every body is checked against
obstacles; the fingertips are exempt against the object only (each touches it by
design); pairs of bodies are checked when they sit on different robots or on links of
one robot that are not adjacent (FORMATS.md, "Robots from URDF").

Inverse kinematics places every fingertip at once by Levenberg-Marquardt damped least
squares over the whole joint vector, per robot: robot ``r`` has its own damping and its
own acceptance test, and its fingertips' rows of the stacked Jacobian touch only its own
joints, so the normal equations are block diagonal and robots never slow each other
down. A robot with one fingertip (a DH arm) takes exactly the steps of
``kernels.spatial.arm.inverse_kinematics``.

A hand's fingertips (``RobotsLayout.spin_free``: a robot carrying several) differ: the
spin about the contact normal is left free, and :func:`solve_tips` can solve a
fingertip's target parameters (its rolling) together with the joints.

SI units, radians, world frame; dtype-preserving.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels.lie import se3
from kernels.spatial import robot_tree
from kernels.spatial.arm import rotation_error
from kernels.spatial.robot_tree import PRISMATIC, REVOLUTE, TreeArrays, TreeStructure
from kernels.spd_solve import block_diagonal_solve


class RobotsLayout(NamedTuple):
    """The static part of :class:`Robots` (tuples of Python ints, hashable)."""

    structure: TreeStructure
    tip_links: tuple[int, ...]  # (n,) link carrying each fingertip
    tip_robot: tuple[int, ...]  # (n,) robot of each fingertip
    joint_robot: tuple[int, ...]  # (J,) robot of each entry of q
    body_links: tuple[int, ...]  # (B,) link carrying each body
    tip_bodies: tuple[int, ...]  # (n,) body index of each fingertip sphere
    body_pairs: tuple[tuple[int, int], ...]  # bodies checked against each other
    object_bodies: tuple[int, ...]  # bodies checked against the object (no fingertip)

    @property
    def spin_free(self) -> tuple[bool, ...]:
        """(n,) whether each fingertip's spin about its contact normal is left free: the
        fingertips of a hand (a robot carrying several), whose few joints per finger
        cannot also hold the spin; a point contact has no torsional friction (MODEL.md
        §10), so the spin costs nothing but bookkeeping (``psi`` is read back)."""
        counts = [self.tip_robot.count(r) for r in self.tip_robot]
        return tuple(count > 1 for count in counts)


@jax.tree_util.register_pytree_node_class
class Robots:
    """Every robot of a scene as one tree (module docstring). Arrays:

    - ``arrays``: the tree's joint origins, axes, mimic multipliers and offsets;
    - ``lower``, ``upper`` (J,): joint limits, rad or m; ``max_step`` (J,): the largest
      joint step between plan steps, rad or m;
    - ``body_a``, ``body_b`` (B, 3): capsule ends in their link frames, m;
      ``body_object_b`` (B, 3): the end used against the object (a DH arm's last link
      stops a tip radius short of the fingertip centre); ``body_radius`` (B,) m;
    - ``tip_radius`` (n,) m.
    """

    def __init__(
        self,
        layout: RobotsLayout,
        arrays: TreeArrays,
        lower: Array,
        upper: Array,
        max_step: Array,
        body_a: Array,
        body_b: Array,
        body_object_b: Array,
        body_radius: Array,
        tip_radius: Array,
    ):
        self.layout = layout
        self.arrays = arrays
        self.lower, self.upper, self.max_step = lower, upper, max_step
        self.body_a, self.body_b, self.body_object_b = body_a, body_b, body_object_b
        self.body_radius, self.tip_radius = body_radius, tip_radius

    def _fields(self):
        return (
            self.arrays,
            self.lower,
            self.upper,
            self.max_step,
            self.body_a,
            self.body_b,
            self.body_object_b,
            self.body_radius,
            self.tip_radius,
        )

    def tree_flatten(self):
        return self._fields(), self.layout

    @classmethod
    def tree_unflatten(cls, layout, children):
        return cls(layout, *children)

    def astype(self, dtype) -> Robots:
        """The same robots with every array cast to ``dtype``."""
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), self)

    @property
    def joints(self) -> int:
        return len(self.layout.joint_robot)

    @property
    def robot_count(self) -> int:
        return max(*self.layout.joint_robot, *self.layout.tip_robot, -1) + 1


# --------------------------------------------------------------------------- kinematics


def link_poses(robots: Robots, q: Array) -> Array:
    """(L, 4, 4) world pose of every link at ``q`` (J,)."""
    dtype = robots.arrays.axes.dtype
    identity = jnp.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], dtype)
    return robot_tree.link_poses(robots.layout.structure, robots.arrays, identity, q)


def tip_frames(robots: Robots, poses: Array) -> tuple[Array, Array]:
    """``(R (n, 3, 3), p (n, 3))``: each fingertip link's world rotation and its origin
    (the fingertip sphere's centre), from ``poses`` (:func:`link_poses`)."""
    tips = poses[jnp.asarray(robots.layout.tip_links)]
    return tips[:, :3, :3], tips[:, :3, 3]


def bodies(robots: Robots, poses: Array, against_object: bool = False) -> Array:
    """(B, 2, 3) world ends of every body's axis; ``against_object``: with the ends used
    against the object (``body_object_b``)."""
    T = poses[jnp.asarray(robots.layout.body_links)]
    b = robots.body_object_b if against_object else robots.body_b
    a_world = jnp.einsum("bij,bj->bi", T[:, :3, :3], robots.body_a) + T[:, :3, 3]
    b_world = jnp.einsum("bij,bj->bi", T[:, :3, :3], b) + T[:, :3, 3]
    return jnp.stack([a_world, b_world], axis=1)


def _ancestry(robots: Robots) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Static NumPy tables: ``on_path`` (n, L) whether link ``i``'s joint moves fingertip
    ``t``; ``selection`` (L, J) which entry of q drives link ``i``'s joint; ``revolute``
    and ``prismatic`` (L,) masks."""
    s = robots.layout.structure
    L, J = len(s.parents), robots.joints
    on_path = np.zeros((len(robots.layout.tip_links), L))
    for t, link in enumerate(robots.layout.tip_links):
        i = link
        while s.parents[i] >= 0:
            on_path[t, i] = 1.0
            i = s.parents[i]
    selection = np.zeros((L, J))
    for i, k in enumerate(s.joint_index):
        if k >= 0:
            selection[i, k] = 1.0
    revolute = np.array([kind == REVOLUTE for kind in s.kinds], np.float64)
    prismatic = np.array([kind == PRISMATIC for kind in s.kinds], np.float64)
    return on_path, selection, revolute, prismatic


def _joint_axes(robots: Robots, poses: Array) -> tuple[Array, Array]:
    """``(axes (L, 3), origins (L, 3))``: every joint's world axis (times its mimic
    multiplier) and a point on it."""
    world_axes = jnp.einsum("lij,lj->li", poses[:, :3, :3], robots.arrays.axes)
    return robots.arrays.multipliers[:, None] * world_axes, poses[:, :3, 3]


def point_jacobians(robots: Robots, poses: Array, points: Array) -> Array:
    """(n, 3, J) world velocity Jacobians, m per rad (m per m on prismatic joints), of
    the points ``points`` (n, 3), world, each held as a material point of fingertip
    ``t``'s tip link: ``a_i x (p - o_i)`` per revolute joint on the tip's path, ``a_i``
    per prismatic one, mimic joints added into their masters' columns."""
    on_path, selection, revolute, prismatic = _ancestry(robots)
    axes, origins = _joint_axes(robots, poses)
    lever = points[:, None, :] - origins[None]  # (n, L, 3)
    linear = (
        revolute[None, :, None] * jnp.cross(axes[None], lever) + (prismatic[:, None] * axes)[None]
    )
    columns = linear * jnp.asarray(on_path, linear.dtype)[..., None]  # (n, L, 3)
    return jnp.einsum("nlx,lj->nxj", columns, jnp.asarray(selection, linear.dtype))


def tip_jacobians(robots: Robots, poses: Array) -> Array:
    """(n, 6, J) geometric Jacobians of the fingertips in the world frame: rows 0-2 the
    sphere centre's velocity, rows 3-5 the tip link's angular velocity, per joint rate."""
    on_path, selection, revolute, _ = _ancestry(robots)
    _, centres = tip_frames(robots, poses)
    linear = point_jacobians(robots, poses, centres)
    axes, _ = _joint_axes(robots, poses)
    angular = revolute[None, :, None] * on_path[..., None] * axes[None]  # (n, L, 3)
    angular = jnp.einsum("nlx,lj->nxj", angular, jnp.asarray(selection, axes.dtype))
    return jnp.concatenate([linear, angular], axis=1)


def contact_jacobians(robots: Robots, q: Array, normals: Array) -> Array:
    """(n, 3, J) velocity Jacobians of the contact points, each a material point of its
    tip link ``tip_radius`` from the fingertip centre against the object's outward unit
    normal ``normals`` (n, 3), world (``centre - r n``): a tangential force's moment about
    the centre is then in ``J_c^T f`` (MODEL.md §4)."""
    poses = link_poses(robots, q)
    _, centres = tip_frames(robots, poses)
    return point_jacobians(robots, poses, centres - robots.tip_radius[:, None] * normals)


def joint_torques(robots: Robots, q: Array, forces: Array, normals: Array) -> Array:
    """(J,) actuator torques (N m; N on prismatic joints) ``tau = sum_t J_c,t^T f_t`` for
    the forces ``forces`` (n, 3), N, that the fingertips apply on the object at contacts
    with outward unit normals ``normals`` (n, 3), world. Sign as
    ``kernels.spatial.arm.joint_torques``: the torques that hold the object's push-back
    ``-f`` (virtual work); fingertips sharing joints add up."""
    return jnp.einsum("nxj,nx->j", contact_jacobians(robots, q, normals), forces)


def joint_limit_margin(robots: Robots, q: Array) -> Array:
    """(J,) signed distance to the nearest joint limit: > 0 inside, < 0 outside."""
    return jnp.minimum(q - robots.lower, robots.upper - q)


# --------------------------------------------------------------------------- inverse kinematics

_ACCEPTED_DAMPING_FACTOR = 0.3
_MIN_DAMPING = 1e-9
_REJECTED_DAMPING_FLOOR = 1e-3
_MAX_DAMPING = 1e2


def rotation_errors(R_target: Array, R: Array) -> Array:
    """(n, 3) rotation vectors (world, rad) taking each ``R`` to ``R_target``."""
    return jax.vmap(rotation_error)(R_target, R)


class _Tables(NamedTuple):
    """Static index tables of the per-robot damped least squares."""

    tips_of: Array  # (R, n) fingertip t on robot r
    joints_of: Array  # (R, J) joint j on robot r
    tip_robot: Array  # (n,)
    joint_robot: Array  # (J,)
    row_robot: Array  # (6n,) robot of each error row
    row_weights: Array  # (6n,) 1 on position rows, the orientation weight on the others


def _tables(robots: Robots, weight: Array, dtype) -> _Tables:
    layout = robots.layout
    n, R = len(layout.tip_links), robots.robot_count
    tip_robot = jnp.asarray(layout.tip_robot)
    return _Tables(
        tips_of=jnp.asarray(np.eye(R)[list(layout.tip_robot)].T, dtype),
        joints_of=jnp.asarray(np.eye(R)[list(layout.joint_robot)].T, dtype),
        tip_robot=tip_robot,
        joint_robot=jnp.asarray(layout.joint_robot),
        row_robot=jnp.repeat(tip_robot, 6),
        row_weights=jnp.tile(jnp.concatenate([jnp.ones(3, dtype), jnp.full(3, weight)]), n),
    )


def row_blocks(layout: RobotsLayout) -> tuple[tuple[int, ...], ...]:
    """The rows of the stacked (6n) fingertip errors, grouped per robot (static): the
    damped least squares' normal equations are block diagonal over these groups."""
    robots = sorted(set(layout.tip_robot))
    return tuple(
        tuple(6 * t + k for t, r in enumerate(layout.tip_robot) if r == robot for k in range(6))
        for robot in robots
    )


def _next_damping(accept: Array, lam: Array) -> Array:
    """Levenberg-Marquardt's damping per robot after a step: shrunk by 0.3 where the
    step was kept, else grown tenfold from at least 1 mm."""
    grown = jnp.minimum(10.0 * jnp.maximum(lam, _REJECTED_DAMPING_FLOOR), _MAX_DAMPING)
    return jnp.where(accept, jnp.maximum(_ACCEPTED_DAMPING_FACTOR * lam, _MIN_DAMPING), grown)


class TipSolution(NamedTuple):
    """The result of :func:`solve_tips`."""

    q: Array  # (J,) rad (m on prismatic joints)
    z: Array  # (n, 2) each fingertip's target parameters at the solution
    position_error: Array  # (n,) m
    orientation_error: Array  # (n,) rad (about the tangent plane only on spin-free tips)
    R_tip: Array  # (n, 3, 3) world rotation of each tip link at ``q``
    aux: object  # the targets' ``aux`` at ``z``


def _spin_projections(robots: Robots, normals: Array | None, dtype) -> Array:
    """(n, 3, 3): ``I - n n^T`` on a spin-free fingertip (its rotation about the contact
    normal ``n`` is left free), ``I`` on the others or where ``normals`` is None."""
    n = len(robots.layout.tip_links)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=dtype), (n, 3, 3))
    if normals is None:
        return eye
    free = jnp.asarray(robots.layout.spin_free, dtype)[:, None, None]
    return eye - free * jnp.einsum("ni,nj->nij", normals, normals)


class TipTargets(NamedTuple):
    """What :func:`solve_tips` places the fingertips on, for parameters ``z`` (n, 2)."""

    R: Array  # (n, 3, 3) wanted world rotation of each tip link
    p: Array  # (n, 3) wanted fingertip centres, m
    normals: Array | None  # (n, 3) contact normals (world): spin-free tips ignore spin
    rows: Array | None  # (n, 6, 2) each target's first-order motion per unit of its z
    aux: object = None  # what the caller wants back at the solution (contact states)


def solve_tips(
    robots: Robots,
    targets,
    z_start: Array,
    z_free: Array,
    q_start: Array,
    iterations: int = 10,
    damping=1e-3,
    orientation_weight=0.1,
    max_step=0.5,
    hold_limits: bool = False,
) -> TipSolution:
    """Every fingertip at a pose that may move with parameters of its own, by damped
    least squares per robot (module docstring) over the joints and those parameters.

    ``targets(z) -> TipTargets`` gives each fingertip's wanted pose for parameters ``z``
    (n, 2); fingertip ``t``'s target depends on ``z[t]`` alone, to first order by
    ``rows[t]`` (position rows, then the world angular velocity). Where ``z_free[t]`` is
    1, ``z[t]`` is solved for together with ``q`` (the rollout's rolling fingertips of a
    hand: their rolling is what the fingers can do); where 0 it stays ``z_start[t]``.
    Where ``normals`` is given, a spin-free fingertip's rotation error and Jacobian rows
    are projected on the tangent plane (``I - n n^T``): its spin about the contact
    normal is free. The iterations use the targets to first order from ``z_start``; the
    errors returned are against ``targets`` at the solved ``z`` (with ``rows`` None the
    targets are fixed).

    Each of ``iterations`` (static) steps solves ``d = J_w^T (J_w J_w^T + lambda_r^2
    I)^-1 e`` with ``J_w = [J_tip, -d target / dz]`` on the weighted errors ``e_t =
    [p_t,target - p_t, w rotation_error_t]`` of the robot's fingertips, scales ``d`` so
    the largest joint entry on the robot is at most ``max_step``, clips ``q`` to the
    limits, and keeps the step only when the robot's summed squared error falls (then
    lambda shrinks by 0.3, else grows tenfold from at least 1 mm). ``hold_limits``
    (static): a joint at a limit that the descent direction ``J_w^T e`` pushes on is
    left out of that step (its column zeroed), so that the other joints' step is not
    spent on it and then clipped away (the rollout's hands, whose arm a scene may hold
    within narrow limits)."""
    layout = robots.layout
    dtype = robots.arrays.axes.dtype
    n, R = len(layout.tip_links), robots.robot_count
    weight = jnp.asarray(orientation_weight, dtype)
    max_step = jnp.asarray(max_step, dtype)
    tips_of, joints_of, tip_robot, joint_robot, row_robot, row_weights = _tables(
        robots, weight, dtype
    )
    blocks = row_blocks(layout)
    z_free = jnp.asarray(z_free, dtype)

    z0 = jnp.asarray(z_start, dtype)
    start = targets(z0)
    R_0, p_0 = start.R, start.p
    moving = start.rows is not None
    rows = start.rows * z_free[:, None, None] if moving else jnp.zeros((n, 6, 2), dtype)
    P = _spin_projections(robots, start.normals, dtype)

    def model(z):
        """The targets at ``z``, to first order from ``z0`` (rotations by exp)."""
        dz = z - z0
        p_t = p_0 + jnp.einsum("nrc,nc->nr", rows[:, :3], dz)
        turn = jnp.einsum("nrc,nc->nr", rows[:, 3:], dz)
        R_t = jnp.einsum(
            "nij,njk->nik", jax.vmap(lambda w: se3.quat_to_matrix(se3.exp_quat(w)))(turn), R_0
        )
        return R_t, p_t

    # -d target / dz, block diagonal over the fingertips: (6n, 2n); rotation rows projected
    projected = jnp.concatenate([rows[:, :3], jnp.einsum("nij,njc->nic", P, rows[:, 3:])], 1)
    J_z = -jnp.einsum("nrc,nm->nrmc", projected, jnp.eye(n, dtype=dtype)).reshape(6 * n, 2 * n)

    def evaluate(q, z, exact=None):
        R_t, p_t = (exact.R, exact.p) if exact is not None else model(z)
        poses = link_poses(robots, q)
        R_tip, p_tip = tip_frames(robots, poses)
        turn = jnp.einsum("nij,nj->ni", P, rotation_errors(R_t, R_tip))
        raw = jnp.concatenate([p_t - p_tip, turn], axis=1)  # (n, 6) m, rad
        error = jnp.concatenate([p_t - p_tip, weight * turn], axis=1)
        J_tip = tip_jacobians(robots, poses)
        J_tip = jnp.concatenate([J_tip[:, :3], jnp.einsum("nij,njk->nik", P, J_tip[:, 3:])], 1)
        columns = [J_tip.reshape(6 * n, -1), J_z] if moving else [J_tip.reshape(6 * n, -1)]
        J_w = row_weights[:, None] * jnp.concatenate(columns, axis=1)
        cost = tips_of @ jnp.sum(error * error, axis=1)
        return error.reshape(-1), cost, J_w, R_tip, raw

    J = robots.joints

    def step(_, carry):
        q, z, error, cost, J_w, R_tip, raw, lam = carry
        lam_rows = lam[row_robot]
        J_free = J_w
        if hold_limits:  # joints at a limit that the descent pushes on sit the step out
            gradient = J_w[:, :J].T @ error
            held = ((q <= robots.lower) & (gradient < 0)) | ((q >= robots.upper) & (gradient > 0))
            free = jnp.concatenate([~held, jnp.ones(J_w.shape[1] - J, bool)])
            J_free = J_w * free.astype(dtype)
        d = J_free.T @ block_diagonal_solve(J_free, lam_rows, error, blocks)
        dq = d[:J]
        dz = d[J:].reshape(n, 2) if moving else jnp.zeros((n, 2), dtype)
        largest = jnp.max(jnp.abs(dq)[None] * joints_of, axis=1)  # (R,)
        scale = jnp.minimum(1.0, max_step / jnp.maximum(largest, 1e-30))
        q_trial = jnp.clip(q + dq * scale[joint_robot], robots.lower, robots.upper)
        z_trial = z + dz * scale[tip_robot][:, None]
        error_trial, cost_trial, J_trial, R_trial, raw_trial = evaluate(q_trial, z_trial)
        accept = cost_trial < cost  # (R,)
        q = jnp.where(accept[joint_robot], q_trial, q)
        z = jnp.where(accept[tip_robot][:, None], z_trial, z)
        error = jnp.where(accept[row_robot], error_trial, error)
        cost = jnp.where(accept, cost_trial, cost)
        J_w = jnp.where(accept[row_robot][:, None], J_trial, J_w)
        R_tip = jnp.where(accept[tip_robot][:, None, None], R_trial, R_tip)
        raw = jnp.where(accept[tip_robot][:, None], raw_trial, raw)
        lam = _next_damping(accept, lam)
        return q, z, error, cost, J_w, R_tip, raw, lam

    q0 = jnp.clip(q_start.astype(dtype), robots.lower, robots.upper)
    lam0 = jnp.full((R,), damping, dtype)
    carry = (q0, z0, *evaluate(q0, z0), lam0)
    q, z, _, _, _, R_tip, raw, _ = jax.lax.fori_loop(0, iterations, step, carry)
    reached = targets(z) if moving else start
    *_, R_tip, raw = evaluate(q, z, exact=reached)  # errors at the solution, afresh
    return TipSolution(
        q=q,
        z=z,
        position_error=jnp.linalg.norm(raw[:, :3], axis=1),
        orientation_error=jnp.linalg.norm(raw[:, 3:], axis=1),
        R_tip=R_tip,
        aux=reached.aux,
    )


def inverse_kinematics(
    robots: Robots,
    R_target: Array,
    p_target: Array,
    q_start: Array,
    iterations: int = 10,
    damping=1e-3,
    orientation_weight=0.1,
    max_step=0.5,
) -> tuple[Array, Array, Array]:
    """Every fingertip at its pose ``(R_target (n, 3, 3), p_target (n, 3), m)`` from
    ``q_start`` (J,), by damped least squares per robot (module docstring).

    As ``kernels.spatial.arm.inverse_kinematics``, per robot: each of ``iterations``
    (static) steps solves ``dq = J_w^T (J_w J_w^T + lambda_r^2 I)^-1 e`` on the weighted
    errors ``e_t = [p_t,target - p_t, w rotation_error_t]`` of the robot's fingertips,
    scales ``dq`` so its largest entry on the robot is at most ``max_step``, clips to the
    limits, and keeps it only when the robot's summed squared error falls (then lambda
    shrinks by 0.3, else grows tenfold from at least 1 mm). Returns ``q`` (J,), and per
    fingertip the ``position_error`` (n,), m, and ``orientation_error`` (n,), rad."""
    layout = robots.layout
    dtype = robots.arrays.axes.dtype
    n, R = len(layout.tip_links), robots.robot_count
    weight = jnp.asarray(orientation_weight, dtype)
    max_step = jnp.asarray(max_step, dtype)
    tips_of, joints_of, tip_robot, joint_robot, row_robot, row_weights = _tables(
        robots, weight, dtype
    )
    blocks = row_blocks(layout)

    def evaluate(q):
        poses = link_poses(robots, q)
        R_tip, p_tip = tip_frames(robots, poses)
        error = jnp.concatenate(
            [p_target - p_tip, weight * rotation_errors(R_target, R_tip)], axis=1
        )  # (n, 6)
        J_w = row_weights[:, None] * tip_jacobians(robots, poses).reshape(6 * n, -1)
        return error.reshape(-1), tips_of @ jnp.sum(error * error, axis=1), J_w

    def step(_, carry):
        q, error, cost, J_w, lam = carry
        lam_rows = lam[row_robot]
        dq = J_w.T @ block_diagonal_solve(J_w, lam_rows, error, blocks)
        largest = jnp.max(jnp.abs(dq)[None] * joints_of, axis=1)  # (R,)
        dq = dq * jnp.minimum(1.0, max_step / jnp.maximum(largest, 1e-30))[joint_robot]
        q_trial = jnp.clip(q + dq, robots.lower, robots.upper)
        error_trial, cost_trial, J_trial = evaluate(q_trial)
        accept = cost_trial < cost  # (R,)
        q = jnp.where(accept[joint_robot], q_trial, q)
        error = jnp.where(accept[row_robot], error_trial, error)
        cost = jnp.where(accept, cost_trial, cost)
        J_w = jnp.where(accept[row_robot][:, None], J_trial, J_w)
        lam = _next_damping(accept, lam)
        return q, error, cost, J_w, lam

    q0 = jnp.clip(q_start.astype(dtype), robots.lower, robots.upper)
    lam0 = jnp.full((R,), damping, dtype)
    carry = (q0, *evaluate(q0), lam0)
    q, _, _, _, _ = jax.lax.fori_loop(0, iterations, step, carry)
    R_tip, p_tip = tip_frames(robots, link_poses(robots, q))
    position_error = jnp.linalg.norm(p_target - p_tip, axis=1)
    orientation_error = jnp.linalg.norm(rotation_errors(R_target, R_tip), axis=1)
    return q, position_error, orientation_error
