"""Spatial serial revolute arms from standard DH parameters: FK, Jacobian, IK, limits, torques.

One arm per call; batch with ``jax.vmap`` (over ``q``, targets, or a stacked ``SpatialArm``).
Conventions (MODEL.md §1, FORMATS.md ``spatial_arm``): SI units, radians, world frame unless
stated. ``base`` is the world pose ``(x, y, z, qw, qx, qy, qz)`` of frame 0; joint ``i``
(row ``i`` of ``dh = [a, alpha, d, theta_offset]``) contributes
``Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, so joint ``i`` turns about the z
axis of frame ``i - 1`` (frame 0 for the first joint). The fingertip is a sphere of
``tip_radius`` centred at the origin of the last frame ``L``; link ``i`` is the capsule of
``link_radius`` between the origins of frames ``i - 1`` and ``i``.

Every function keeps the dtype of its inputs (float64 on the host, float32 in kernels) and
uses only static shapes: the number of joints ``L`` is ``arm.dh.shape[0]``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.lie import se3

ArrayLike = jax.typing.ArrayLike


class SpatialArm(NamedTuple):
    """A spatial serial revolute chain (standard DH) with a spherical fingertip."""

    base: Array  # (7,) world pose of frame 0: position m, unit quaternion (w, x, y, z)
    dh: Array  # (L, 4) standard DH rows [a m, alpha rad, d m, theta_offset rad]
    lower: Array  # (L,) lower joint limits, rad
    upper: Array  # (L,) upper joint limits, rad
    tip_radius: Array  # () fingertip sphere radius, m
    link_radius: Array  # () capsule radius of every link, m


def spatial_arm(
    base: ArrayLike,
    dh: ArrayLike,
    joint_limits: ArrayLike,
    tip_radius: ArrayLike,
    link_radius: ArrayLike,
    dtype=None,
) -> SpatialArm:
    """A ``SpatialArm`` from array-likes; ``joint_limits`` is (L, 2) ``[lo, hi]`` rad as in
    a scene file. Every field is cast to ``dtype`` (default: jnp's float)."""
    if dtype is None:
        dtype = jnp.result_type(float)
    limits = jnp.asarray(joint_limits, dtype=dtype)
    return SpatialArm(
        base=jnp.asarray(base, dtype=dtype),
        dh=jnp.asarray(dh, dtype=dtype),
        lower=limits[:, 0],
        upper=limits[:, 1],
        tip_radius=jnp.asarray(tip_radius, dtype=dtype),
        link_radius=jnp.asarray(link_radius, dtype=dtype),
    )


# --------------------------------------------------------------------------- kinematics


def dh_transform(a: Array, alpha: Array, d: Array, theta: Array) -> Array:
    """(4, 4) ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``: frame ``i`` in frame ``i - 1`` (m, rad)."""
    ct, st = jnp.cos(theta), jnp.sin(theta)
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    z, o = jnp.zeros_like(ct), jnp.ones_like(ct)
    return jnp.stack(
        [
            jnp.stack([ct, -st * ca, st * sa, a * ct]),
            jnp.stack([st, ct * ca, -ct * sa, a * st]),
            jnp.stack([z, sa, ca, d * o]),
            jnp.stack([z, z, z, o]),
        ]
    )


def frames(arm: SpatialArm, q: Array) -> Array:
    """(L+1, 4, 4) world homogeneous transforms of frame 0 (the base) through frame L."""
    T_world_base = se3.matrix(arm.base)

    def chain(T_world_previous, row_and_angle):
        row, angle = row_and_angle
        T_world_next = T_world_previous @ dh_transform(row[0], row[1], row[2], angle + row[3])
        return T_world_next, T_world_next

    _, T_world_joints = jax.lax.scan(chain, T_world_base, (arm.dh, q))
    return jnp.concatenate([T_world_base[None], T_world_joints], axis=0)


def tip_pose(arm: SpatialArm, q: Array) -> tuple[Array, Array]:
    """``(R (3, 3), p (3,))``: world rotation of the last frame and its origin (the
    fingertip sphere centre), m."""
    T_world_tip = frames(arm, q)[-1]
    return T_world_tip[:3, :3], T_world_tip[:3, 3]


def _jacobian_of_frames(T_world_frames: Array) -> Array:
    """(6, L) world geometric Jacobian of the last frame's origin from the chain's frames."""
    axes = T_world_frames[:-1, :3, 2]  # (L, 3): z of frame i-1, joint i's axis
    origins = T_world_frames[:-1, :3, 3]  # (L, 3): a point on joint i's axis
    p_tip = T_world_frames[-1, :3, 3]
    linear = jnp.cross(axes, p_tip - origins)
    return jnp.concatenate([linear.T, axes.T], axis=0)


def jacobian(arm: SpatialArm, q: Array) -> Array:
    """(6, L) geometric Jacobian in the world frame: rows 0-2 the fingertip centre's
    velocity (m/rad), rows 3-5 the last frame's angular velocity (1) per joint rate.
    Column ``i`` is ``(z_{i-1} x (p_tip - o_{i-1}), z_{i-1})``."""
    return _jacobian_of_frames(frames(arm, q))


def link_capsules(arm: SpatialArm, q: Array) -> Array:
    """(L, 2, 3) world end points ``[start, end]`` of each link capsule's axis, m: the
    consecutive frame origins (a zero-length link is a sphere); the last end is the
    fingertip centre."""
    origins = frames(arm, q)[:, :3, 3]
    return jnp.stack([origins[:-1], origins[1:]], axis=1)


def rotation_error(R_target: Array, R: Array) -> Array:
    """(3,) rotation vector (world frame, rad, angle in [0, pi]) of the rotation taking
    ``R`` to ``R_target``: ``exp(hat(e)) R = R_target``."""
    return se3.log_quat(se3.matrix_to_quat(R_target @ R.T))


# --------------------------------------------------------------------------- joint limits


def joint_limit_excess(arm: SpatialArm, q: Array) -> Array:
    """(L,) >= 0: how far each joint angle lies outside its limits, rad (0 inside)."""
    return jnp.maximum(arm.lower - q, 0.0) + jnp.maximum(q - arm.upper, 0.0)


def joint_limit_margin(arm: SpatialArm, q: Array) -> Array:
    """(L,) signed distance to the nearest joint limit, rad: > 0 inside, < 0 outside."""
    return jnp.minimum(q - arm.lower, arm.upper - q)


# --------------------------------------------------------------------------- statics


def contact_jacobian(arm: SpatialArm, q: Array, offset: Array) -> Array:
    """(3, L) world velocity Jacobian, m/rad, of the material point of the last link at
    ``offset`` (3,), m, world frame, from the fingertip centre: ``J_c = J_linear -
    hat(offset) J_angular`` (``v_c = v_tip + omega x offset``)."""
    J = jacobian(arm, q)
    return J[:3] + jnp.cross(J[3:].T, offset).T


def contact_offset(arm: SpatialArm, normal_world: Array) -> Array:
    """(3,) m, world: from the fingertip centre to the contact point, ``-tip_radius n``
    for the object's outward unit normal ``n`` at the contact (the centre lies at
    ``point + tip_radius n``)."""
    return -arm.tip_radius * normal_world


def joint_torques(arm: SpatialArm, q: Array, force_world: Array, normal_world: Array) -> Array:
    """(L,) joint torques ``tau = J_c^T f``, N m, for a force ``force_world`` (3,), N,
    acting at the contact point where the object's outward unit normal is
    ``normal_world`` (3,), world.

    ``J_c`` (:func:`contact_jacobian`) is the velocity Jacobian of the contact point as a
    material point of the last link, at ``r = -tip_radius n`` from the fingertip centre
    (:func:`contact_offset`). So ``tau = J_linear^T f + J_angular^T (r x f)``: the wrench
    about the fingertip centre includes the moment ``r x f`` of a tangential force
    (MODEL.md §4), ``tip_radius |f_t|`` in size.

    Sign: ``f`` is the force the fingertip applies *on the object* (MODEL.md §1: every force
    in a plan is a force on the object); the object pushes back with ``-f`` at the contact,
    which loads the joints with ``J_c^T (-f)`` (virtual work), and quasi-static balance of
    the massless arm (MODEL.md §2.6) needs actuator torques ``tau`` with ``tau + J_c^T (-f)
    = 0``. ``tau_i`` is the torque joint ``i``'s actuator exerts about its axis (positive
    towards increasing ``q_i``), the convention of ``reconfig.planar.forces``'
    ``torque_maps_from``.
    """
    return contact_jacobian(arm, q, contact_offset(arm, normal_world)).T @ force_world


# --------------------------------------------------------------------------- inverse kinematics


_ACCEPTED_DAMPING_FACTOR = 0.3  # lambda shrinks by this after an accepted step
_MIN_DAMPING = 1e-9  # m: lambda's floor, far below any arm's Jacobian scale
_REJECTED_DAMPING_FLOOR = 1e-3  # m: lambda after a rejected step is at least 10 times this
_MAX_DAMPING = 1e2  # m: far above any arm's Jacobian scale, so steps become tiny, not NaN


def _weighted_pose_error(
    T_world_frames: Array, R_target: Array, p_target: Array, orientation_weight: Array
) -> Array:
    """(6,) ``[p_target - p (m), w rotation_error (m)]`` of the chain's last frame."""
    R, p = T_world_frames[-1, :3, :3], T_world_frames[-1, :3, 3]
    return jnp.concatenate([p_target - p, orientation_weight * rotation_error(R_target, R)])


def inverse_kinematics(
    arm: SpatialArm,
    R_target: Array,
    p_target: Array,
    q_start: Array,
    iterations: int = 10,
    damping: ArrayLike = 1e-3,
    orientation_weight: ArrayLike = 0.1,
    max_step: ArrayLike = 0.5,
) -> tuple[Array, Array, Array]:
    """IK for the fingertip pose ``(R_target (3, 3), p_target (3,), m)`` by damped least
    squares from ``q_start`` (L,), rad; warm-start it from the previous solution.

    Each of the fixed ``iterations`` (static) steps solves
    ``dq = J_w^T (J_w J_w^T + lambda^2 I)^-1 e`` on the weighted 6-D error
    ``e = [p_target - p, w rotation_error]`` (m) with ``J_w`` the Jacobian with its angular
    rows scaled the same way (``w = orientation_weight``, m/rad, traced). ``dq`` is scaled
    down so that ``max |dq_i| <= max_step`` (rad), then ``q + dq`` is clipped to the joint
    limits. Levenberg-Marquardt acceptance: a step that does not decrease ``|e|`` is
    rejected and ``lambda`` grows tenfold (from at least 1 mm, to at most 100 m); an
    accepted one shrinks it by 0.3 (to at least 1e-9 m). ``lambda`` starts at ``damping``
    (m, traced), so the first steps from a far start are damped and later ones are
    Gauss-Newton steps that converge fast also near a singularity. So ``|e|`` never
    increases, ``q`` always respects the limits, and an unreachable target ends at a
    finite, large error.

    Returns ``q`` (L,), rad, and the final ``position_error`` (), m, and
    ``orientation_error`` (), rad (unweighted norms).
    """
    dtype = arm.dh.dtype
    damping = jnp.asarray(damping, dtype)
    weight = jnp.asarray(orientation_weight, dtype)
    max_step = jnp.asarray(max_step, dtype)
    row_weights = jnp.concatenate([jnp.ones(3, dtype), jnp.full(3, weight, dtype)])
    identity = jnp.eye(6, dtype=dtype)

    def evaluate(q: Array) -> tuple[Array, Array, Array]:
        T_world_frames = frames(arm, q)
        error = _weighted_pose_error(T_world_frames, R_target, p_target, weight)
        J_w = row_weights[:, None] * _jacobian_of_frames(T_world_frames)
        return error, error @ error, J_w

    def step(_, carry):
        q, error, cost, J_w, lam = carry
        dq = J_w.T @ jnp.linalg.solve(J_w @ J_w.T + lam * lam * identity, error)
        largest = jnp.max(jnp.abs(dq))
        dq = dq * jnp.minimum(1.0, max_step / jnp.maximum(largest, 1e-30))
        q_trial = jnp.clip(q + dq, arm.lower, arm.upper)
        error_trial, cost_trial, J_trial = evaluate(q_trial)
        accept = cost_trial < cost
        q = jnp.where(accept, q_trial, q)
        error = jnp.where(accept, error_trial, error)
        cost = jnp.where(accept, cost_trial, cost)
        J_w = jnp.where(accept, J_trial, J_w)
        grown = jnp.minimum(10.0 * jnp.maximum(lam, _REJECTED_DAMPING_FLOOR), _MAX_DAMPING)
        lam = jnp.where(accept, jnp.maximum(_ACCEPTED_DAMPING_FACTOR * lam, _MIN_DAMPING), grown)
        return q, error, cost, J_w, lam

    q0 = jnp.clip(q_start.astype(dtype), arm.lower, arm.upper)
    carry = (q0, *evaluate(q0), damping)
    q, _, _, _, _ = jax.lax.fori_loop(0, iterations, step, carry)
    R, p = tip_pose(arm, q)
    position_error = jnp.linalg.norm(p_target - p)
    orientation_error = jnp.linalg.norm(rotation_error(R_target, R))
    return q, position_error, orientation_error
