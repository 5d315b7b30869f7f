"""Planar rigid transforms: poses ``(x, y, theta)``, rotations, composition.

``T_a_b`` is the pose of frame b in frame a (MODEL.md §1). All functions take one pose
or point; batch them with ``jax.vmap``.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

TWO_PI = 2.0 * jnp.pi


def rotation(theta: Array) -> Array:
    """(2, 2) rotation matrix by ``theta`` radians, counter-clockwise."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack([jnp.stack([c, -s]), jnp.stack([s, c])])


def perp(v: Array) -> Array:
    """``J v``: the vector rotated by +90 degrees."""
    return jnp.stack([-v[..., 1], v[..., 0]], axis=-1)


def cross(a: Array, b: Array) -> Array:
    """Scalar planar cross product ``a_x b_y - a_y b_x``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def transform_point(T_a_b: Array, p_b: Array) -> Array:
    """A point given in frame b, expressed in frame a."""
    return T_a_b[:2] + rotation(T_a_b[2]) @ p_b


def transform_direction(T_a_b: Array, d_b: Array) -> Array:
    """A direction (free vector) given in frame b, expressed in frame a."""
    return rotation(T_a_b[2]) @ d_b


def inverse_transform_point(T_a_b: Array, p_a: Array) -> Array:
    """A point given in frame a, expressed in frame b."""
    return rotation(T_a_b[2]).T @ (p_a - T_a_b[:2])


def compose(T_a_b: Array, T_b_c: Array) -> Array:
    """``T_a_c`` from ``T_a_b`` and ``T_b_c``."""
    return jnp.concatenate([transform_point(T_a_b, T_b_c[:2]), (T_a_b[2] + T_b_c[2])[None]])


def inverse(T_a_b: Array) -> Array:
    """``T_b_a``."""
    R_t = rotation(T_a_b[2]).T
    return jnp.concatenate([-(R_t @ T_a_b[:2]), -T_a_b[2:3]])


def wrap_angle(angle: Array) -> Array:
    """Angle(s) (rad) wrapped to ``(-pi, pi]``."""
    angle = jnp.asarray(angle)
    wrapped = jnp.pi - jnp.mod(jnp.pi - angle, TWO_PI)
    # mod can round up to exactly 2 pi for an argument just below a multiple of 2 pi.
    return jnp.where(wrapped <= -jnp.pi, wrapped + TWO_PI, wrapped)


def interpolate(T_start: Array, T_end: Array, fraction: Array) -> Array:
    """The pose ``fraction`` of the way along the planar screw from start to end.

    The screw is the constant world twist that carries start to end in unit time, so the
    object's motion between subgoals is a rigid motion at constant velocity. The rotation
    taken is ``T_end[2] - T_start[2]`` as given (not wrapped): a caller that wants the short
    way wraps it first.
    """
    dtheta = T_end[2] - T_start[2]
    dp = T_end[:2] - T_start[:2]
    # Fixed point of the screw (pole); a pure translation has none.
    small = jnp.abs(dtheta) < 1e-9
    safe = jnp.where(small, 1.0, dtheta)
    half = 0.5 * safe
    # Pole c solves R(dtheta)(p0 - c) + c = p1  ->  c = p0 + (I - R)^-1 (p1 - p0) ... closed form:
    pole_offset = 0.5 * dp + 0.5 * perp(dp) / jnp.tan(half)
    pole = T_start[:2] + pole_offset
    rotated = pole + rotation(fraction * safe) @ (T_start[:2] - pole)
    position = jnp.where(small, T_start[:2] + fraction * dp, rotated)
    return jnp.concatenate([position, (T_start[2] + fraction * dtheta)[None]])
