"""Spatial surfaces and Montana's contact kinematics (MODEL.md §3.2).

The surfaces' metric, curvature and torsion come from their charts' written-out
derivatives; those are checked against automatic differentiation of the charts, and the
geometry against MODEL.md's closed forms (sphere, cylinder, plane) and, for the
ellipsoid's non-orthogonal chart, against the closed-form Gaussian and mean curvatures.
Montana's equations are integrated together with the finger's world pose (a rigid body
moved by the relative twist they assume): contact, opposite normals and
``C_f = C_o Q(psi)`` must hold to about 1e-6, and a flipped sign must break them.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.spatial import contact as sc
from kernels.spatial import surfaces as ss

SPHERE = ss.Sphere(jnp.asarray(0.05))
FINGER = ss.Sphere(jnp.asarray(0.012))
ELLIPSOID = ss.Ellipsoid(jnp.asarray([0.07, 0.05, 0.04]))
CYLINDER = ss.Cylinder(jnp.asarray(0.03))
PLANE = ss.Plane(jnp.asarray(1.0))


_local_geometry = jax.jit(ss.local_geometry, static_argnums=2)


# ------------------------------------------------------------------ surfaces


@pytest.mark.parametrize("u, v", [(0.3, -0.7), (-1.1, 2.0), (0.0, 0.4)])
def test_sphere_cylinder_and_plane_match_their_closed_forms(u, v):
    uv = jnp.asarray([u, v])
    r = 0.05
    g = _local_geometry(SPHERE, uv)
    np.testing.assert_allclose(g.metric, np.diag([r, r * np.cos(u)]), atol=1e-12)
    np.testing.assert_allclose(g.curvature, np.eye(2) / r, atol=1e-10)
    np.testing.assert_allclose(g.torsion, [0.0, -np.tan(u) / r], atol=1e-10)
    np.testing.assert_allclose(g.frame[:, 2], g.point / r, atol=1e-12)  # outward normal
    rc = 0.03
    g = _local_geometry(CYLINDER, uv)
    np.testing.assert_allclose(g.metric, np.diag([rc, 1.0]), atol=1e-12)
    np.testing.assert_allclose(g.curvature, np.diag([1 / rc, 0.0]), atol=1e-10)
    np.testing.assert_allclose(g.torsion, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(g.frame[:, 2], [np.cos(u), np.sin(u), 0.0], atol=1e-12)
    g = _local_geometry(PLANE, uv)
    np.testing.assert_allclose(g.metric, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(g.curvature, 0.0, atol=1e-12)
    np.testing.assert_allclose(g.frame, np.eye(3), atol=1e-12)


def _ellipsoid_curvatures(p, axes):
    """Closed-form Gaussian and mean curvature of the ellipsoid at ``p`` (outward normal:
    positive curvature)."""
    a, b, c = axes
    x, y, z = p
    h = x**2 / a**4 + y**2 / b**4 + z**2 / c**4
    gaussian = 1.0 / (a * b * c) ** 2 / h**2
    mean = abs(x**2 + y**2 + z**2 - a**2 - b**2 - c**2) / (2 * (a * b * c) ** 2 * h**1.5)
    return gaussian, mean


@pytest.mark.parametrize("chart", [0, 1])
@pytest.mark.parametrize("u, v", [(0.3, -0.7), (-1.0, 2.4), (0.8, 0.1)])
def test_ellipsoid_curvature_matches_the_closed_form_in_both_charts(u, v, chart):
    uv = jnp.asarray([u, v])
    g = _local_geometry(ELLIPSOID, uv, chart)
    axes = np.asarray(ELLIPSOID.semi_axes)
    p = np.asarray(g.point)
    assert abs(np.sum((p / axes) ** 2) - 1.0) < 1e-12  # on the surface
    gradient = p / axes**2
    np.testing.assert_allclose(g.frame[:, 2], gradient / np.linalg.norm(gradient), atol=1e-12)
    K = np.asarray(g.curvature)
    np.testing.assert_allclose(K, K.T, atol=1e-9)  # the shape operator, orthonormal basis
    gaussian, mean = _ellipsoid_curvatures(p, axes)
    assert np.linalg.det(K) == pytest.approx(gaussian, rel=1e-9)
    assert np.trace(K) / 2 == pytest.approx(mean, rel=1e-9)
    # The metric maps coordinate rates to frame components: f_u, f_v in the frame.
    J = np.asarray(jax.jacfwd(lambda q: ss.chart_point(ELLIPSOID, q, chart))(uv))
    np.testing.assert_allclose(np.asarray(g.frame)[:, :2] @ np.asarray(g.metric), J, atol=1e-12)
    assert abs(g.metric[0, 1]) > 1e-4  # the chart is not orthogonal: the general form is used


def _geometry_by_autodiff(surface, uv, chart):
    """The module docstring's formulas with every derivative by ``jax.jacfwd`` of the
    chart: the reference for the written-out derivatives."""
    f = lambda q: ss.chart_point(surface, q, chart)  # noqa: E731

    def frame(q):
        J = jax.jacfwd(f)(q)
        x = J[:, 0] / jnp.linalg.norm(J[:, 0])
        n = jnp.cross(J[:, 0], J[:, 1])
        z = n / jnp.linalg.norm(n)
        return jnp.stack([x, jnp.cross(z, x), z], axis=1)

    J, R, dR = jax.jacfwd(f)(uv), frame(uv), jax.jacfwd(frame)(uv)
    x, y = R[:, 0], R[:, 1]
    M = jnp.array([[x @ J[:, 0], x @ J[:, 1]], [0.0, y @ J[:, 1]]])
    M_inv = jnp.linalg.inv(M)
    K = jnp.array([[x @ dR[:, 2, 0], x @ dR[:, 2, 1]], [y @ dR[:, 2, 0], y @ dR[:, 2, 1]]])
    T = jnp.array([y @ dR[:, 0, 0], y @ dR[:, 0, 1]]) @ M_inv
    return f(uv), R, M, K @ M_inv, T


@pytest.mark.parametrize("surface", [SPHERE, ELLIPSOID, CYLINDER, PLANE])
@pytest.mark.parametrize("u, v", [(0.3, -0.7), (-1.0, 2.4), (0.8, 0.1)])
def test_written_out_derivatives_match_automatic_differentiation(surface, u, v):
    uv = jnp.asarray([u, v])
    for chart in (0, 1) if ss.has_two_charts(surface) else (0,):
        d = ss.chart_derivatives(surface, uv, chart)
        point = functools.partial(ss.chart_point, surface, chart=chart)
        J = jax.jacfwd(point)(uv)
        H = jax.jacfwd(jax.jacfwd(point))(uv)
        np.testing.assert_allclose(np.stack([d.f_u, d.f_v], 1), J, atol=1e-15)
        np.testing.assert_allclose(d.f_uu, H[:, 0, 0], atol=1e-15)
        np.testing.assert_allclose(d.f_uv, H[:, 0, 1], atol=1e-15)
        np.testing.assert_allclose(d.f_vv, H[:, 1, 1], atol=1e-15)
        g = _local_geometry(surface, uv, chart)
        for got, want in zip(g, _geometry_by_autodiff(surface, uv, chart), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
        # A traced chart selects the same geometry, without a branch.
        traced = jax.jit(ss.local_geometry)(surface, uv, jnp.asarray(chart))
        for got, want in zip(traced, g, strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("surface", [SPHERE, ELLIPSOID])
def test_recharting_keeps_the_point_and_the_contact_frame(surface):
    uv = jnp.asarray([1.35, 0.6])  # near chart 0's pole
    psi = jnp.asarray(0.4)
    new_uv, chart, new_psi = ss.recharted(surface, uv, jnp.asarray(0), psi)
    assert int(chart) == 1
    p0, R0 = ss.gauss_frame(surface, uv, 0)
    p1, R1 = ss.gauss_frame(surface, new_uv, 1)
    np.testing.assert_allclose(p1, p0, atol=1e-12)
    np.testing.assert_allclose(R1[:, 2], R0[:, 2], atol=1e-12)
    # The finger's contact frame is unchanged: C_o Q(psi) = C_o' Q(psi').
    np.testing.assert_allclose(R1 @ sc.Q(new_psi), R0 @ sc.Q(psi), atol=1e-12)
    assert abs(np.cos(new_uv[0])) > 0.5  # far from the new chart's poles
    same_uv, same_chart, same_psi = ss.recharted(surface, jnp.asarray([0.2, 0.6]), 0, psi)
    assert int(same_chart) == 0 and float(same_psi) == float(psi)


# ------------------------------------------------------------------ Montana's equations


def _integrator(finger_surface, object_surface, seconds=0.5, steps=400):
    """A jitted RK4 of the contact state with the finger's and the object's world poses:
    ``run(state, omega, v, omega_O, v_O) -> (R_O, p_O, R_F, p_F, u_f, u_o, psi)``. The
    object moves with the constant world twist ``(omega_O, v_O)`` (``v_O`` the velocity
    of its origin); the finger moves rigidly with ``omega_F = omega_O + C_f omega`` and
    its material point at the contact moving with ``v_O + omega_O x (c - p_O) + C_f v``
    (MODEL.md §3.2). The motion stays in chart 0 of both surfaces."""
    h = seconds / steps

    def run(state, omega, v, omega_O, v_O):
        def rates(y):
            R_O, p_O, R_F, p_F, u_f, u_o, psi = y
            g_f = ss.local_geometry(finger_surface, u_f, 0)
            g_o = ss.local_geometry(object_surface, u_o, 0)
            du_f, du_o, dpsi = sc.contact_rates(g_f, g_o, psi, omega, v)
            C_f = R_O @ g_o.frame @ sc.Q(psi)  # the finger's contact frame, world
            c = R_O @ g_o.point + p_O
            omega_F = omega_O + C_f @ omega
            v_c = v_O + jnp.cross(omega_O, c - p_O) + C_f @ jnp.concatenate([v, jnp.zeros(1)])
            return (
                _hat_j(omega_O) @ R_O,
                v_O,
                _hat_j(omega_F) @ R_F,
                v_c + jnp.cross(omega_F, p_F - c),
                du_f,
                du_o,
                dpsi,
            )

        def rk4(y, _):
            add = lambda a, k, s: tuple(x + s * d for x, d in zip(a, k, strict=True))  # noqa: E731
            k1 = rates(y)
            k2 = rates(add(y, k1, h / 2))
            k3 = rates(add(y, k2, h / 2))
            k4 = rates(add(y, k3, h))
            return tuple(
                x + h / 6 * (a + 2 * b + 2 * c + d)
                for x, a, b, c, d in zip(y, k1, k2, k3, k4, strict=True)
            ), None

        R_O0, p_O0 = jnp.eye(3), jnp.asarray([0.1, -0.2, 0.3])
        R_F0, p_F0 = sc.finger_pose(finger_surface, object_surface, state, R_O0, p_O0)  # chart 0
        y0 = (R_O0, p_O0, R_F0, p_F0, state.u_f, state.u_o, state.psi)
        return jax.lax.scan(rk4, y0, None, steps)[0]

    return jax.jit(run)


@functools.cache
def _pair_integrator(pair: str):
    finger_surface, object_surface, _, _ = PAIRS[pair]
    return _integrator(finger_surface, object_surface)


TWIST_O = (jnp.asarray([0.3, -0.2, 0.5]), jnp.asarray([0.02, 0.01, -0.03]))


def _hat_j(w):
    z = jnp.zeros_like(w[0])
    return jnp.stack(
        [jnp.stack([z, -w[2], w[1]]), jnp.stack([w[2], z, -w[0]]), jnp.stack([-w[1], w[0], z])]
    )


def _contact_errors(finger_surface, object_surface, final, charts) -> dict:
    R_O, p_O, R_F, p_F, u_f, u_o, psi = final
    g_f = sc.geometry(finger_surface, u_f, charts[0])
    g_o = sc.geometry(object_surface, u_o, charts[1])
    point_gap = np.linalg.norm((R_F @ g_f.point + p_F) - (R_O @ g_o.point + p_O))
    normals = np.linalg.norm(R_F @ g_f.frame[:, 2] + R_O @ g_o.frame[:, 2])
    frames = np.abs(R_F @ g_f.frame - R_O @ g_o.frame @ sc.Q(psi)).max()
    return {"point": float(point_gap), "normal": float(normals), "frame": float(frames)}


PAIRS = {
    "sphere on ellipsoid": (FINGER, ELLIPSOID, [0.1, 0.6], [0.3, -0.4]),
    "sphere on cylinder": (FINGER, CYLINDER, [-0.2, 0.3], [0.5, 0.01]),
    "sphere on plane": (FINGER, PLANE, [0.3, 0.2], [0.01, -0.02]),
    "ellipsoid on sphere": (
        ss.Ellipsoid(jnp.asarray([0.02, 0.015, 0.012])),
        SPHERE,
        [0.2, -0.5],
        [0.1, 0.3],
    ),
}
MODES = {
    "rolling": ([0.8, -0.5, 0.0], [0.0, 0.0]),
    "sliding": ([0.0, 0.0, 0.0], [0.02, -0.015]),
    "rolling, spinning and sliding": ([0.6, 0.4, 0.9], [0.01, 0.012]),
}


@pytest.mark.parametrize("mode", sorted(MODES))
@pytest.mark.parametrize("pair", sorted(PAIRS))
def test_montana_keeps_contact_with_the_object_moving(pair, mode):
    finger_surface, object_surface, u_f, u_o = PAIRS[pair]
    omega, v = MODES[mode]
    state = sc.ContactState(
        jnp.asarray(u_f), jnp.asarray(u_o), jnp.asarray(0.3), jnp.asarray(0), jnp.asarray(0)
    )
    final = _pair_integrator(pair)(state, jnp.asarray(omega), jnp.asarray(v), *TWIST_O)
    errors = _contact_errors(finger_surface, object_surface, final, (0, 0))
    assert errors["point"] < 1e-6 and errors["normal"] < 1e-6 and errors["frame"] < 1e-6, errors
    moved = np.linalg.norm(np.asarray(final[5]) - np.asarray(u_o))
    assert moved > 1e-3  # the contact travelled: the check is not vacuous


def test_a_flipped_sign_breaks_contact():
    """The same integration with the sign of ``K~_o`` flipped in the finger's rate drifts
    by far more than the tolerance: the test above tells right conventions from wrong."""
    real = sc.contact_rates

    def flipped(finger, obj, psi, omega, v):
        du_f, du_o, dpsi = real(finger._replace(curvature=-finger.curvature), obj, psi, omega, v)
        return du_f, du_o, dpsi

    finger_surface, object_surface, u_f, u_o = PAIRS["sphere on ellipsoid"]
    state = sc.ContactState(
        jnp.asarray(u_f), jnp.asarray(u_o), jnp.asarray(0.3), jnp.asarray(0), jnp.asarray(0)
    )
    omega, v = MODES["rolling, spinning and sliding"]
    sc.contact_rates = flipped
    try:  # a fresh integrator, traced with the flipped sign
        final = _integrator(finger_surface, object_surface)(
            state, jnp.asarray(omega), jnp.asarray(v), *TWIST_O
        )
    finally:
        sc.contact_rates = real
    errors = _contact_errors(finger_surface, object_surface, final, (0, 0))
    assert max(errors.values()) > 1e-3, errors


@jax.jit
def _rolled(state):
    """80 calls of :func:`spatial_contact.step` (rolling over the ellipsoid, 0.02 s
    each); the final state and, per step, the object chart and contact point."""

    def body(s, _):
        s = sc.step(FINGER, ELLIPSOID, s, jnp.asarray([0.0, -1.0, 0.0]), jnp.zeros(2), 0.02, 4)
        return s, (s.chart_o, sc.geometry(ELLIPSOID, s.u_o, s.chart_o).point)

    return jax.lax.scan(body, state, None, 80)


@pytest.mark.slow  # compiles both charts' steps
def test_step_recharts_near_a_pole_without_changing_the_motion():
    """Rolling over the ellipsoid's chart-0 pole: :func:`spatial_contact.step` moves the
    contact to chart 1 on the way. The same motion integrated in chart 1 from the start
    (where no pole is near) ends at the same contact point and contact frame."""
    u_f, u_o, psi = jnp.asarray([0.2, 0.0]), jnp.asarray([1.0, 0.3]), jnp.asarray(0.0)
    via_pole = sc.ContactState(u_f, u_o, psi, jnp.asarray(0), jnp.asarray(0))
    u_1, chart_1, psi_1 = ss.recharted(ELLIPSOID, u_o, jnp.asarray(0), psi, threshold=2.0)
    in_chart_1 = sc.ContactState(u_f, u_1, psi_1, jnp.asarray(0), jnp.asarray(chart_1))
    (end_a, (charts_a, points_a)), (end_b, (charts_b, _)) = _rolled(via_pole), _rolled(in_chart_1)
    assert charts_a[0] == 0 and charts_a[-1] == 1 and np.all(np.asarray(charts_b) == 1)
    g_a = sc.geometry(ELLIPSOID, end_a.u_o, end_a.chart_o)
    g_b = sc.geometry(ELLIPSOID, end_b.u_o, end_b.chart_o)
    np.testing.assert_allclose(g_a.point, g_b.point, atol=1e-8)
    np.testing.assert_allclose(g_a.frame @ sc.Q(end_a.psi), g_b.frame @ sc.Q(end_b.psi), atol=1e-7)
    np.testing.assert_allclose(end_a.u_f, end_b.u_f, atol=1e-7)
    steps = np.linalg.norm(np.diff(np.asarray(points_a), axis=0), axis=1)
    assert steps.max() < 1e-3  # no jump where it re-charts
    # The finger pose rebuilt from the contact state touches the object exactly.
    R_F, p_F = sc.finger_pose(FINGER, ELLIPSOID, end_a, jnp.eye(3), jnp.zeros(3))
    g_f = sc.geometry(FINGER, end_a.u_f, end_a.chart_f)
    np.testing.assert_allclose(R_F @ g_f.point + p_F, g_a.point, atol=1e-12)
    np.testing.assert_allclose(R_F @ g_f.frame, g_a.frame @ sc.Q(end_a.psi), atol=1e-12)
