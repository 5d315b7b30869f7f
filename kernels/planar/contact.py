"""Planar contact mechanics: kinematics of a disc fingertip on a shape, grasp matrix,
friction per mode, and the external wrench (MODEL.md §3.1, §4, §5).

A contact's state is ``(u, phi_rel)``: the object's boundary parameter at the contact and
the fingertip's orientation relative to the object (fingertip orientation in the world
is ``theta_object + phi_rel``). A fingertip is a disc of radius ``r``, so its curvature
is ``1 / r``. Contact forces are forces *on the object*, in the contact frame
``(t, n)`` of the object's boundary: ``f = (f_t, f_n)`` with ``f_n <= 0`` pushing inward.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from kernels.lie.se2 import cross, rotation
from kernels.modes import FIXED, ROLL, SLIDE
from kernels.planar import shapes
from kernels.rk4 import rk4

# Normal load of an object resting on a horizontal table (the table's gravity is out of
# the plane of motion, so the scene's in-plane gravity is zero there), m/s^2.
STANDARD_GRAVITY = 9.81


class ContactState(NamedTuple):
    """Where a fingertip touches the object and how it is turned relative to it."""

    u: Array  # () object boundary parameter (FORMATS.md)
    phi_rel: Array  # () fingertip orientation minus object orientation, rad


# ------------------------------------------------------------------------ kinematics


def contact_rates(kappa_object, kappa_finger, omega, v_t):
    """``(ds_o/dt, ds_f/dt)`` for relative angular velocity ``omega`` (rad/s) and relative
    sliding velocity ``v_t`` along the object's tangent (m/s), MODEL.md §3.1."""
    total = kappa_object + kappa_finger
    return (omega + kappa_finger * v_t) / total, (kappa_object * v_t - omega) / total


def advance_contact(
    shape: shapes.Shape,
    tip_radius: Array,
    state: ContactState,
    ds_object: Array,
    mode: Array,
    substeps: int = 4,
) -> ContactState:
    """The contact state after the contact point advances ``ds_object`` metres along the
    object's boundary in ``mode`` (FIXED, ROLL or SLIDE; traced is fine).

    The parameter follows ``du/ds = 1 / (ds/du)`` (RK4 in arc length; exact for a disc
    or a rounded polygon, whose speed is constant). Rolling turns the fingertip by
    ``integral (kappa_o + kappa_f) ds = ds / r + change of the object's normal angle``,
    evaluated in closed form so a rounded polygon's curvature jumps cost no accuracy;
    sliding keeps the relative orientation; fixed ignores ``ds_object``.
    """
    ds_object = jnp.asarray(ds_object)
    mode = jnp.asarray(mode)
    rolling = (mode == ROLL).astype(ds_object.dtype)
    moving = (mode != FIXED).astype(ds_object.dtype)
    h = moving * ds_object / substeps

    def rate(u):
        return 1.0 / shapes.parameter_speed(shape, u)

    u = rk4(rate, state.u, h, substeps)
    turned = shapes.turning_angle(shape, u) - shapes.turning_angle(shape, state.u)
    dphi = rolling * (moving * ds_object / tip_radius + turned)
    return ContactState(u, state.phi_rel + dphi)


def contact_frame(T_world_object: Array, shape: shapes.Shape, u: Array):
    """World contact point, outward normal and tangent of the object at parameter ``u``."""
    local = shapes.boundary(shape, u)
    R = rotation(T_world_object[2])
    return T_world_object[:2] + R @ local.point, R @ local.normal, R @ local.tangent


def fingertip_pose(
    T_world_object: Array, shape: shapes.Shape, tip_radius: Array, state: ContactState
) -> Array:
    """World pose ``(x, y, phi)`` of the fingertip disc touching the object at ``state``:
    centre ``p_o + R(theta_o) (c(u) + r n(u))``, orientation ``theta_o + phi_rel``."""
    point, normal, _ = contact_frame(T_world_object, shape, state.u)
    centre = point + tip_radius * normal
    return jnp.concatenate([centre, (T_world_object[2] + state.phi_rel)[None]])


def fingertip_contact_angle(T_world_object, shape, state: ContactState) -> Array:
    """Angle of the contact point on the fingertip disc in the fingertip's frame, rad
    (the fingertip's boundary parameter; its arc length is ``tip_radius`` times it)."""
    _, normal, _ = contact_frame(T_world_object, shape, state.u)
    return jnp.arctan2(-normal[1], -normal[0]) - (T_world_object[2] + state.phi_rel)


# ---------------------------------------------------------------------------- forces


def grasp_matrix(points_from_com: Array, normals: Array) -> Array:
    """(3, 2n) grasp matrix: stacked ``(f_t, f_n)`` per contact -> wrench ``(f_x, f_y, tau)``
    about the centre of mass. ``points_from_com`` (n, 2) are the contact points minus the
    COM and ``normals`` (n, 2) the object's outward normals, both in the world frame."""
    tangents = jnp.stack([-normals[:, 1], normals[:, 0]], axis=1)
    top = jnp.stack([tangents, normals], axis=2)  # (n, 2, 2): columns t, n
    torque = jnp.stack([cross(points_from_com, tangents), cross(points_from_com, normals)], 1)
    blocks = jnp.concatenate([top, torque[:, None, :]], axis=1)  # (n, 3, 2)
    return jnp.transpose(blocks, (1, 0, 2)).reshape(3, -1)


def friction_generators(mu: Array, mode: Array, slip_sign: Array, holding_mu=None) -> Array:
    """(2, 2) columns spanning the admissible forces of one contact, contact frame.

    Rolling or fixed: the two edges ``(+-holding_mu, -1)`` of the planar cone (exact, it
    is linear; ``holding_mu`` defaults to ``mu``, and ``(1 - target_margin) mu`` makes the
    force term ask for that friction margin, MODEL.md §4). Sliding: the single boundary
    ray ``(mu * slip_sign, -1)`` (the second column repeats it), where ``slip_sign`` is
    the sign of the agent's slip relative to the object along ``t``: the force on the
    object points along that slip (MODEL.md §2.4). A sliding contact with ``slip_sign``
    0 does not slip: it holds like a fixed one.
    """
    sliding = (mode == SLIDE) & (slip_sign != 0)
    holding_mu = mu if holding_mu is None else holding_mu
    first_t = jnp.where(sliding, mu * slip_sign, holding_mu)
    second_t = jnp.where(sliding, mu * slip_sign, -holding_mu)
    minus_one = -jnp.ones_like(mu)
    return jnp.stack([jnp.stack([first_t, second_t]), jnp.stack([minus_one, minus_one])])


def friction_violation(force: Array, mu: Array, mode: Array, slip_sign: Array) -> Array:
    """How far one contact force ``(f_t, f_n)`` is from its mode's friction law, N (>= 0).

    Rolling or fixed: ``max(0, |f_t| + mu f_n)`` plus any positive (pulling) ``f_n``.
    Sliding: ``|f_t + mu f_n slip_sign|`` (on the cone boundary, along the slip) plus any
    positive ``f_n``; a sliding contact with ``slip_sign`` 0 is judged as fixed.
    """
    f_t, f_n = force[0], force[1]
    pulling = jnp.maximum(f_n, 0.0)
    inside_cone = jnp.maximum(jnp.abs(f_t) + mu * f_n, 0.0)
    on_boundary = jnp.abs(f_t + mu * f_n * slip_sign)
    sliding = (mode == SLIDE) & (slip_sign != 0)
    return jnp.where(sliding, on_boundary, inside_cone) + pulling


def friction_margin(force: Array, mu: Array) -> Array:
    """Distance of ``(f_t, f_n)`` inside the planar friction cone, N.

    ``(-mu f_n - |f_t|) / sqrt(1 + mu^2)``: the Euclidean distance to the nearer cone edge
    when positive; negative outside.
    """
    return (-mu * force[1] - jnp.abs(force[0])) / jnp.sqrt(1.0 + mu * mu)


# ------------------------------------------------------------------ external wrench


def gravity_wrench(mass: Array, gravity: Array) -> Array:
    """Wrench ``(f_x, f_y, tau)`` of in-plane gravity at the COM, N and N m."""
    return jnp.concatenate([mass * gravity, jnp.zeros_like(mass)[None]])


def support_friction_wrench(
    twist: Array, mass: Array, support_friction: Array, mean_distance: Array
) -> Array:
    """Wrench of a horizontal table on an object sliding with planar ``twist``
    ``(v_x, v_y, omega)`` at its COM (m/s, rad/s): the ellipsoidal limit surface with
    ``f_max = mu_O m g`` and ``m_max = f_max c`` (``c`` the mean distance from the COM over
    the support area), MODEL.md §5. Zero at rest; depends only on the twist's direction.
    """
    f_max = support_friction * mass * STANDARD_GRAVITY
    m_max = f_max * mean_distance
    v, omega = twist[:2], twist[2]
    scale_sq = f_max**2 * jnp.sum(v * v) + m_max**2 * omega**2
    at_rest = scale_sq <= 1e-30
    denominator = jnp.sqrt(jnp.where(at_rest, 1.0, scale_sq))
    wrench = -jnp.concatenate([f_max**2 * v, (m_max**2 * omega)[None]]) / denominator
    return jnp.where(at_rest, jnp.zeros_like(wrench), wrench)
