"""Spatial rigid transforms: unit quaternions, rotation matrices, poses, interpolation.

Poses are 7-vectors ``(x, y, z, qw, qx, qy, qz)``: position in m, then a unit quaternion,
scalar first (MODEL.md §1). ``T_a_b`` is the pose of frame b in frame a. Rotation vectors
(axis times angle, rad) are the tangent coordinates. One pose, quaternion or vector per
call; batch with ``jax.vmap``. dtype-preserving.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def hat(w: Array) -> Array:
    """(3, 3) skew matrix with ``hat(w) @ x = w x x``."""
    z = jnp.zeros_like(w[0])
    return jnp.stack(
        [
            jnp.stack([z, -w[2], w[1]]),
            jnp.stack([w[2], z, -w[0]]),
            jnp.stack([-w[1], w[0], z]),
        ]
    )


def quat_multiply(a: Array, b: Array) -> Array:
    """Hamilton product ``a b`` (the rotation b, then a)."""
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    return jnp.concatenate([(aw * bw - av @ bv)[None], aw * bv + bw * av + jnp.cross(av, bv)])


def quat_conjugate(q: Array) -> Array:
    """The inverse rotation of a unit quaternion."""
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_to_matrix(q: Array) -> Array:
    """(3, 3) rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
        ]
    )


def matrix_to_quat(R: Array) -> Array:
    """Unit quaternion (scalar first, ``w >= 0``) of a rotation matrix (Shepperd's method,
    branch-free: every candidate is computed and the best-conditioned one selected)."""
    t = jnp.trace(R)
    candidates = jnp.stack(
        [
            jnp.stack([1 + t, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]),
            jnp.stack(
                [R[2, 1] - R[1, 2], 1 + 2 * R[0, 0] - t, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]]
            ),
            jnp.stack(
                [R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1 + 2 * R[1, 1] - t, R[1, 2] + R[2, 1]]
            ),
            jnp.stack(
                [R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], 1 + 2 * R[2, 2] - t]
            ),
        ]
    )
    pivots = jnp.stack([t, R[0, 0], R[1, 1], R[2, 2]])
    q = candidates[jnp.argmax(pivots)]
    q = q / jnp.linalg.norm(q)
    return jnp.where(q[0] < 0, -q, q)


def exp_quat(rotvec: Array) -> Array:
    """Unit quaternion of a rotation vector (axis times angle, rad); smooth at 0."""
    angle2 = rotvec @ rotvec
    small = angle2 < 1e-16
    angle = jnp.sqrt(jnp.where(small, 1.0, angle2))
    half = 0.5 * angle
    scale = jnp.where(small, 0.5 - angle2 / 48.0, jnp.sin(half) / angle)
    w = jnp.where(small, 1.0 - angle2 / 8.0, jnp.cos(half))
    return jnp.concatenate([w[None], scale * rotvec])


def log_quat(q: Array) -> Array:
    """Rotation vector (rad) of a unit quaternion, angle in ``[0, pi]``."""
    q = jnp.where(q[0] < 0, -q, q)
    s = jnp.linalg.norm(q[1:])
    angle = 2.0 * jnp.arctan2(s, q[0])
    small = s < 1e-12
    scale = jnp.where(small, 2.0 / jnp.where(small, q[0], 1.0), angle / jnp.where(small, 1.0, s))
    return scale * q[1:]


def rotation_angle(a: Array, b: Array) -> Array:
    """Angle (rad, in ``[0, pi]``) of the rotation from quaternion ``a`` to ``b``."""
    d = jnp.abs(a @ b) / (jnp.linalg.norm(a) * jnp.linalg.norm(b))
    return 2.0 * jnp.arccos(jnp.clip(d, 0.0, 1.0))


def slerp(a: Array, b: Array, fraction: Array) -> Array:
    """Quaternion on the shortest arc from ``a`` (fraction 0) to ``b`` (fraction 1)."""
    b = jnp.where(a @ b < 0, -b, b)
    delta = log_quat(quat_multiply(quat_conjugate(a), b))
    return quat_multiply(a, exp_quat(fraction * delta))


def interpolate(T_a: Array, T_b: Array, fraction: Array) -> Array:
    """Pose between ``T_a`` and ``T_b``: position linear, rotation by slerp (the object's
    centre moves on a straight line while it turns about a fixed axis)."""
    p = T_a[:3] + fraction * (T_b[:3] - T_a[:3])
    return jnp.concatenate([p, slerp(T_a[3:], T_b[3:], fraction)])


def transform_point(T_a_b: Array, p_b: Array) -> Array:
    """A point given in frame b, expressed in frame a."""
    return T_a_b[:3] + quat_to_matrix(T_a_b[3:]) @ p_b


def matrix(T: Array) -> Array:
    """(4, 4) homogeneous matrix of a pose."""
    top = jnp.concatenate([quat_to_matrix(T[3:]), T[:3, None]], axis=1)
    bottom = jnp.array([[0.0, 0.0, 0.0, 1.0]], T.dtype)
    return jnp.concatenate([top, bottom], axis=0)


def twist_between(T_a: Array, T_b: Array) -> tuple[Array, Array]:
    """``(omega (3,), v (3,))``: the constant world angular velocity (rad per unit time)
    and velocity of the frame origin (m per unit time) that take pose ``T_a`` to
    ``T_b`` in unit time along :func:`interpolate`."""
    b = jnp.where(T_a[3:] @ T_b[3:] < 0, -T_b[3:], T_b[3:])
    omega = log_quat(quat_multiply(b, quat_conjugate(T_a[3:])))
    return omega, T_b[:3] - T_a[:3]
