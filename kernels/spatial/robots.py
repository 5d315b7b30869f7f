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

SI units, radians, world frame; dtype-preserving.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels.spatial import robot_tree
from kernels.spatial.arm import rotation_error
from kernels.spatial.robot_tree import PRISMATIC, REVOLUTE, TreeArrays, TreeStructure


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
    tips_of = jnp.asarray(np.eye(R)[list(layout.tip_robot)].T, dtype)  # (R, n)
    joints_of = jnp.asarray(np.eye(R)[list(layout.joint_robot)].T, dtype)  # (R, J)
    tip_robot = jnp.asarray(layout.tip_robot)
    joint_robot = jnp.asarray(layout.joint_robot)
    row_robot = jnp.repeat(tip_robot, 6)
    row_weights = jnp.tile(jnp.concatenate([jnp.ones(3, dtype), jnp.full(3, weight)]), n)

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
        dq = J_w.T @ jnp.linalg.solve(J_w @ J_w.T + jnp.diag(lam_rows * lam_rows), error)
        largest = jnp.max(jnp.abs(dq)[None] * joints_of, axis=1)  # (R,)
        dq = dq * jnp.minimum(1.0, max_step / jnp.maximum(largest, 1e-30))[joint_robot]
        q_trial = jnp.clip(q + dq, robots.lower, robots.upper)
        error_trial, cost_trial, J_trial = evaluate(q_trial)
        accept = cost_trial < cost  # (R,)
        q = jnp.where(accept[joint_robot], q_trial, q)
        error = jnp.where(accept[row_robot], error_trial, error)
        cost = jnp.where(accept, cost_trial, cost)
        J_w = jnp.where(accept[row_robot][:, None], J_trial, J_w)
        grown = jnp.minimum(10.0 * jnp.maximum(lam, _REJECTED_DAMPING_FLOOR), _MAX_DAMPING)
        lam = jnp.where(accept, jnp.maximum(_ACCEPTED_DAMPING_FACTOR * lam, _MIN_DAMPING), grown)
        return q, error, cost, J_w, lam

    q0 = jnp.clip(q_start.astype(dtype), robots.lower, robots.upper)
    lam0 = jnp.full((R,), damping, dtype)
    carry = (q0, *evaluate(q0), lam0)
    q, _, _, _, _ = jax.lax.fori_loop(0, iterations, step, carry)
    R_tip, p_tip = tip_frames(robots, link_poses(robots, q))
    position_error = jnp.linalg.norm(p_target - p_tip, axis=1)
    orientation_error = jnp.linalg.norm(rotation_errors(R_target, R_tip), axis=1)
    return q, position_error, orientation_error
