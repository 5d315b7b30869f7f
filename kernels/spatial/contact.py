"""Montana's contact kinematics between a fingertip surface and the object (MODEL.md §3.2).

The contact state is ``(u_f, u_o, psi)``: the contact's chart coordinates on the finger
and on the object, and the angle between their Gauss frames, with the finger's contact
frame ``C_f = C_o Q(psi)``, ``Q(psi) = [[c, -s, 0], [-s, -c, 0], [0, 0, -1]]``. The
finger's motion relative to the object, expressed in ``C_f``, is ``omega`` (3,), rad/s,
and ``v = (v_x, v_y)``, m/s (the relative velocity of the touching material points; its
normal part is zero while contact holds):

    du_f/dt = M_f^-1 K_rel^-1 ([-w_y, w_x] - K~_o v)
    du_o/dt = M_o^-1 R_psi K_rel^-1 ([-w_y, w_x] + K_f v)
    dpsi/dt = w_z + T_f M_f du_f/dt + T_o M_o du_o/dt

with ``K~_o = R_psi K_o R_psi`` and ``K_rel = K_f + K~_o`` (a conformal contact, where
``K_rel`` is singular, is not allowed). Modes: fixed (``omega = v = 0``), rolling (``v =
0``, ``w_z = 0``), sliding (``omega = 0``).

One item per call (batch with ``vmap``); dtype-preserving.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.spatial import surfaces as ss


class ContactState(NamedTuple):
    u_f: Array  # (2,) finger chart coordinates
    u_o: Array  # (2,) object chart coordinates
    psi: Array  # () rad
    chart_f: Array  # () int32, 0 or 1
    chart_o: Array  # () int32


def Q(psi: Array) -> Array:
    """The finger's contact frame in the object's contact frame: ``C_f = C_o Q(psi)``."""
    c, s = jnp.cos(psi), jnp.sin(psi)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([-s, -c, z]), jnp.stack([z, z, -o])])


def geometry(surface, uv: Array, chart: Array) -> ss.Geometry:
    """:func:`spatial_surfaces.local_geometry` in a traced ``chart`` (0 or 1)."""
    return ss.local_geometry(surface, uv, chart)


def contact_rates(
    finger: ss.Geometry, obj: ss.Geometry, psi: Array, omega: Array, v: Array
) -> tuple[Array, Array, Array]:
    """``(du_f/dt (2,), du_o/dt (2,), dpsi/dt)`` of Montana's equations for the finger's
    relative motion ``omega`` (3,), ``v`` (2,) in ``C_f``."""
    c, s = jnp.cos(psi), jnp.sin(psi)
    R = jnp.stack([jnp.stack([c, -s]), jnp.stack([-s, -c])])
    K_o = R @ obj.curvature @ R
    K_rel = finger.curvature + K_o
    w = jnp.stack([-omega[1], omega[0]])
    du_f = solve2(finger.metric, solve2(K_rel, w - K_o @ v))
    du_o = solve2(obj.metric, R @ solve2(K_rel, w + finger.curvature @ v))
    dpsi = omega[2] + finger.torsion @ (finger.metric @ du_f) + obj.torsion @ (obj.metric @ du_o)
    return du_f, du_o, dpsi


def solve2(A: Array, b: Array) -> Array:
    """``x`` (2,) with ``A x = b`` for an invertible ``A`` (2, 2), by Cramer's rule (a
    batched LAPACK call per 2 x 2 system costs more than the kinematics around it)."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return jnp.stack([A[1, 1] * b[0] - A[0, 1] * b[1], A[0, 0] * b[1] - A[1, 0] * b[0]]) / det


def contact_frame(surface, uv: Array, chart: Array) -> tuple[Array, Array]:
    """``(point (3,), frame (3, 3))`` of a surface in its own frame, in ``chart`` (no
    curvature: only the chart's first derivatives)."""
    return ss.gauss_frame(surface, uv, chart)


def step(finger_surface, object_surface, state: ContactState, omega, v, dt, substeps: int = 1):
    """The contact state after ``dt`` seconds of constant relative motion (``omega``,
    ``v`` in ``C_f``): ``substeps`` RK4 steps in the current charts, then each surface is
    re-charted if its coordinate came near its chart's pole."""
    h = dt / substeps

    def rates(y):
        u_f, u_o, psi = y
        g_f = geometry(finger_surface, u_f, state.chart_f)
        g_o = geometry(object_surface, u_o, state.chart_o)
        return contact_rates(g_f, g_o, psi, omega, v)

    def rk4(y, _):
        k1 = rates(y)
        k2 = rates(_axpy(y, k1, h / 2))
        k3 = rates(_axpy(y, k2, h / 2))
        k4 = rates(_axpy(y, k3, h))
        y = tuple(
            a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True)
        )
        return y, None

    (u_f, u_o, psi), _ = jax.lax.scan(rk4, (state.u_f, state.u_o, state.psi), None, substeps)
    u_f, chart_f, psi = ss.recharted(finger_surface, u_f, state.chart_f, psi)
    u_o, chart_o, psi = ss.recharted(object_surface, u_o, state.chart_o, psi)
    return ContactState(u_f, u_o, psi, chart_f, chart_o)


def _axpy(y, k, h):
    return tuple(a + h * b for a, b in zip(y, k, strict=True))


def finger_pose(finger_surface, object_surface, state: ContactState, R_O: Array, p_O: Array):
    """``(R_F, p_F)``: the world pose of the finger that touches the object exactly at the
    contact state (the re-projection onto both surfaces), for the object at world pose
    ``(R_O, p_O)``: ``R_F C_f = R_O C_o Q(psi)`` and the two contact points coincide."""
    p_o, C_o = contact_frame(object_surface, state.u_o, state.chart_o)
    p_f, C_f = contact_frame(finger_surface, state.u_f, state.chart_f)
    R_F = R_O @ C_o @ Q(state.psi) @ C_f.T
    p_F = R_O @ p_o + p_O - R_F @ p_f
    return R_F, p_F
