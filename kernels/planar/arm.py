"""Planar serial revolute arms: forward and inverse kinematics, Jacobian, limits, torques.

One arm per call; batch with ``jax.vmap`` (over ``q``, targets, or a stacked ``PlanarArm``).
Conventions (MODEL.md §1): SI units, radians, world frame unless stated. The base pose is
``(x, y, theta)``; joint ``i`` turns link ``i``, whose world direction is
``theta + q[0] + ... + q[i]``. The fingertip is a disc centred at the end of the last link,
and its orientation is ``phi = theta + sum(q)`` (the last link's direction).

Every function keeps the dtype of its inputs (float64 on the host, float32 in kernels) and
uses only static shapes: the number of links ``L`` is ``arm.links.shape[0]``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.lie.se2 import cross, perp, wrap_angle

ArrayLike = jax.typing.ArrayLike


class PlanarArm(NamedTuple):
    """A planar serial revolute chain with a disc fingertip centred at the chain's end."""

    base: Array  # (3,) base pose (x, y, theta) in the world, m and rad
    links: Array  # (L,) link lengths, m
    joint_limits: Array  # (L, 2) [lower, upper] per joint, rad
    tip_radius: Array  # () fingertip disc radius, m
    link_radius: Array  # () capsule radius of every link, m


def planar_arm(
    base: ArrayLike,
    links: ArrayLike,
    joint_limits: ArrayLike,
    tip_radius: ArrayLike,
    link_radius: ArrayLike,
    dtype=None,
) -> PlanarArm:
    """A ``PlanarArm`` from array-likes, every field cast to ``dtype`` (default: jnp's float)."""
    if dtype is None:
        dtype = jnp.result_type(float)
    return PlanarArm(
        base=jnp.asarray(base, dtype=dtype),
        links=jnp.asarray(links, dtype=dtype),
        joint_limits=jnp.asarray(joint_limits, dtype=dtype),
        tip_radius=jnp.asarray(tip_radius, dtype=dtype),
        link_radius=jnp.asarray(link_radius, dtype=dtype),
    )


# --------------------------------------------------------------------------- helpers


def _nearest_representative(angle: Array, reference: Array) -> Array:
    """``angle + 2 pi k`` closest to ``reference`` (rad)."""
    return reference + wrap_angle(angle - reference)


def _safe_norm(v: Array) -> Array:
    """Euclidean norm over the last axis, with a finite (zero) gradient at the origin."""
    squared = jnp.sum(v * v, axis=-1)
    positive = squared > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, squared, 1.0)), 0.0)


def _num_links(arm: PlanarArm) -> int:
    return arm.links.shape[0]


# --------------------------------------------------------------------------- kinematics


def forward_kinematics(arm: PlanarArm, q: Array) -> tuple[Array, Array]:
    """Joint positions and fingertip pose for joint angles ``q`` (L,), rad.

    Returns ``joints`` (L+1, 2), world, m: the base origin, then the end of each link; the
    last row is the fingertip centre. ``tip_pose`` (3,): fingertip centre (x, y), m, and
    fingertip orientation ``phi = base_theta + sum(q)``, rad (not wrapped).
    """
    link_angles = arm.base[2] + jnp.cumsum(q)  # (L,) world direction of each link
    link_vectors = arm.links[:, None] * jnp.stack(
        [jnp.cos(link_angles), jnp.sin(link_angles)], axis=-1
    )
    offsets = jnp.concatenate([jnp.zeros_like(link_vectors[:1]), jnp.cumsum(link_vectors, 0)])
    joints = arm.base[:2] + offsets
    tip = jnp.concatenate([joints[-1], link_angles[-1:]])
    return joints, tip


def tip_pose(arm: PlanarArm, q: Array) -> Array:
    """(3,) fingertip centre (x, y), m, and orientation phi, rad, in the world."""
    return forward_kinematics(arm, q)[1]


def jacobian(arm: PlanarArm, q: Array) -> Array:
    """(3, L) closed-form ``d tip_pose / d q``: rows d x, d y (m/rad) and d phi (1)."""
    joints, _ = forward_kinematics(arm, q)
    linear = perp(joints[-1] - joints[:-1])  # (L, 2): column j is perp(tip - joint j)
    return jnp.concatenate([linear.T, jnp.ones_like(linear[None, :, 0])], axis=0)


def link_segments(arm: PlanarArm, q: Array) -> Array:
    """(L, 2, 2) world endpoints ``[start, end]`` of each link's capsule axis, m."""
    joints, _ = forward_kinematics(arm, q)
    return jnp.stack([joints[:-1], joints[1:]], axis=1)


def clearance_segments(arm: PlanarArm, q: Array) -> Array:
    """(L, 2, 2) link capsule axes for collision checks against the grasped object.

    The last link's end inside the fingertip disc is covered by the fingertip, which
    touches the object by design: that part is dropped, so a link's clearance measures
    how close the arm comes to the object elsewhere than at the contact.
    """
    segments = link_segments(arm, q)
    last = segments[-1]
    direction = last[1] - last[0]
    length = _safe_norm(direction)
    keep = jnp.maximum(length - arm.tip_radius, 0.0) / jnp.maximum(length, 1e-12)
    return segments.at[-1, 1].set(last[0] + keep * direction)


def reach_bounds(arm: PlanarArm) -> tuple[Array, Array]:
    """``(r_min, r_max)``, m: the fingertip centre's distance range from the base origin.

    Joint limits are ignored: ``r_max = sum(l)``, ``r_min = max(0, 2 max(l) - sum(l))``.
    """
    total = jnp.sum(arm.links)
    r_min = jnp.maximum(2.0 * jnp.max(arm.links) - total, 0.0)
    return r_min, total


# --------------------------------------------------------------------------- joint limits


def joint_limit_excess(arm: PlanarArm, q: Array) -> Array:
    """(L,) >= 0: how far each joint angle lies outside its limits, rad (0 inside)."""
    lower, upper = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    return jnp.maximum(lower - q, 0.0) + jnp.maximum(q - upper, 0.0)


def joint_limit_margin(arm: PlanarArm, q: Array) -> Array:
    """(L,) signed distance to the nearest joint limit, rad: > 0 inside, < 0 outside."""
    lower, upper = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    return jnp.minimum(q - lower, upper - q)


# --------------------------------------------------------------------------- statics


def joint_torques(arm: PlanarArm, q: Array, force_world: Array, point_world: Array) -> Array:
    """(L,) joint torques ``tau = J_p^T f``, N m, for a force on the fingertip.

    ``force_world`` (2,), N, acts at ``point_world`` (2,), m, a world point rigidly attached
    to the fingertip (the last link); ``J_p`` is that material point's positional Jacobian,
    so ``tau_j = cross(point - joint_j, f)``. Sign: positive ``tau_j`` turns joint ``j``
    towards increasing ``q_j`` (counter-clockwise). If ``f`` is the force the arm applies
    *on the object* (MODEL.md §1), ``tau`` is the actuator torque that exerts it
    quasi-statically (MODEL.md §2.6); if ``f`` is the force the object applies on the
    fingertip, ``tau`` is the load and the actuators must supply ``-tau``.
    """
    joints, _ = forward_kinematics(arm, q)
    return cross(point_world - joints[:-1], force_world)


# --------------------------------------------------------------------------- inverse kinematics


def inverse_kinematics_3r(
    arm: PlanarArm, target_pose: Array, q_reference: Array
) -> tuple[Array, Array]:
    """Closed-form IK of a 3R arm for ``target_pose`` (3,): fingertip centre (x, y), m, phi, rad.

    The wrist ``p - l3 (cos phi, sin phi)`` is solved by two-link IK in the base frame; of the
    two elbow branches the one closer to ``q_reference`` (3,) (sum of squared wrapped angle
    differences) is taken, and each angle is the representative nearest ``q_reference[i]``,
    so a path solved with the previous solution as reference stays continuous (also across
    +-pi, for limits wider than pi). Joint limits are not enforced: check them with
    ``joint_limit_excess``. An unreachable wrist has ``cos(q2)`` clamped into [-1, 1], so the
    arm points as close as it can and the orientation is still met.

    Returns ``q`` (3,), rad, and ``residual`` (), m: the position error of ``q``'s fingertip
    centre (forward kinematics) from the target; 0 (to rounding) when reachable.
    """
    if _num_links(arm) != 3:
        raise ValueError(
            f"inverse_kinematics_3r needs an arm with 3 links, got {_num_links(arm)}; "
            "use inverse_kinematics_numeric (or inverse_kinematics) for other arms."
        )
    l1, l2, l3 = arm.links[0], arm.links[1], arm.links[2]
    theta = arm.base[2]
    phi = target_pose[2]
    wrist_world = target_pose[:2] - l3 * jnp.stack([jnp.cos(phi), jnp.sin(phi)])
    # Wrist in the base frame: R(-theta) (wrist - base origin).
    d = wrist_world - arm.base[:2]
    c, s = jnp.cos(theta), jnp.sin(theta)
    wx, wy = c * d[0] + s * d[1], -s * d[0] + c * d[1]

    cos_q2 = jnp.clip((wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    sin_squared = 1.0 - cos_q2 * cos_q2
    positive = sin_squared > 0
    sin_q2 = jnp.where(positive, jnp.sqrt(jnp.where(positive, sin_squared, 1.0)), 0.0)

    def branch(sin_elbow: Array) -> Array:
        q2 = jnp.arctan2(sin_elbow, cos_q2)
        q1 = jnp.arctan2(wy, wx) - jnp.arctan2(l2 * sin_elbow, l1 + l2 * cos_q2)
        q3 = phi - theta - q1 - q2
        return _nearest_representative(jnp.stack([q1, q2, q3]), q_reference)

    q_up, q_down = branch(sin_q2), branch(-sin_q2)
    distance_up = jnp.sum((q_up - q_reference) ** 2)
    distance_down = jnp.sum((q_down - q_reference) ** 2)
    q = jnp.where(distance_up <= distance_down, q_up, q_down)
    residual = _safe_norm(tip_pose(arm, q)[:2] - target_pose[:2])
    return q, residual


def _default_orientation_weight(arm: PlanarArm) -> Array:
    """Orientation weight, m/rad: the mean link length for L >= 3, else 0.

    The mean link length makes a radian of tip orientation error count like the arc it
    sweeps at the arm's scale. An arm with fewer than 3 joints cannot meet a general
    orientation; its orientation is fixed (up to the elbow branch) by the position, so any
    weight > 0 would only pull the position off the target. It gets weight 0: position only.
    """
    if _num_links(arm) < 3:
        return jnp.zeros_like(arm.links[0])
    return jnp.mean(arm.links)


def inverse_kinematics_numeric(
    arm: PlanarArm,
    target_pose: Array,
    q_init: Array,
    iterations: int = 50,
    damping: ArrayLike = 1e-3,
    orientation_weight: ArrayLike | None = None,
) -> tuple[Array, Array]:
    """IK for any L by damped least squares from ``q_init`` (L,), rad.

    Each of the fixed ``iterations`` (static) steps ``dq = J_w^T (J_w J_w^T + lambda I)^-1 e``
    on the task error ``e = [dx, dy, w wrap(dphi)]`` (m) with ``J_w`` the Jacobian with its
    orientation row scaled by ``w``, then clips ``q`` to the joint limits. ``lambda =
    damping * (sum l)^2`` (``damping`` dimensionless, traced) keeps steps bounded near
    singularities at any arm scale. ``orientation_weight`` ``w``, m/rad (traced): default
    mean link length for L >= 3, 0 for L < 3 (see ``_default_orientation_weight``).

    Returns ``q`` (L,), rad, and ``residual`` (), m: the fingertip centre position error.
    """
    if orientation_weight is None:
        orientation_weight = _default_orientation_weight(arm)
    weights = jnp.stack(
        [jnp.ones_like(arm.links[0]), jnp.ones_like(arm.links[0]), orientation_weight]
    ).astype(arm.links.dtype)
    regulariser = damping * jnp.sum(arm.links) ** 2 * jnp.eye(3, dtype=arm.links.dtype)
    lower, upper = arm.joint_limits[:, 0], arm.joint_limits[:, 1]

    def step(_, q: Array) -> Array:
        pose = tip_pose(arm, q)
        error = jnp.concatenate(
            [target_pose[:2] - pose[:2], wrap_angle(target_pose[2] - pose[2])[None]]
        )
        J_w = weights[:, None] * jacobian(arm, q)
        e_w = weights * error
        dq = J_w.T @ jnp.linalg.solve(J_w @ J_w.T + regulariser, e_w)
        return jnp.clip(q + dq, lower, upper)

    q = jax.lax.fori_loop(0, iterations, step, jnp.clip(q_init, lower, upper))
    residual = _safe_norm(tip_pose(arm, q)[:2] - target_pose[:2])
    return q, residual


def inverse_kinematics(
    arm: PlanarArm, target_pose: Array, q_reference: Array
) -> tuple[Array, Array]:
    """IK dispatched on the static link count: closed form for 3 links, else numeric.

    The numeric solver starts from ``q_reference`` with its default settings. Returns
    ``(q (L,), rad, residual (), m)`` as the solver chosen.
    """
    if _num_links(arm) == 3:
        return inverse_kinematics_3r(arm, target_pose, q_reference)
    return inverse_kinematics_numeric(arm, target_pose, q_reference)
