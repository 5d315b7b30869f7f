"""Planar contact mechanics against independent computations.

The central check integrates the fingertip as a free rigid body (its velocity derived
only from the rolling or sliding constraint at the contact point) together with the
contact ODE, and verifies that the rigid fingertip still touches the object where the
contact coordinates say, with opposite normals.
"""

import jax

jax.config.update("jax_enable_x64", True)

from functools import partial  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from kernels.lie.se2 import rotation  # noqa: E402
from kernels.modes import FIXED, ROLL, SLIDE  # noqa: E402
from kernels.planar import contact, shapes  # noqa: E402
from tests.shape_builders import ellipse_shape, planar_shapes, rounded_square  # noqa: E402

SETTINGS = settings(max_examples=20, deadline=None)
TIP_RADIUS = 0.012


def _cross_z(omega, r):
    """omega (scalar, about +z) x r (planar vector)."""
    return omega * jnp.stack([-r[1], r[0]])


def _derivative(shape, state, omega_rel, v_slip, object_twist, rate_sign):
    """Time derivative of (object pose, fingertip pose, u) under a relative motion.

    ``omega_rel`` is the fingertip's angular velocity relative to the object, ``v_slip``
    the relative sliding speed along the object's tangent (0 for rolling). The object
    moves with a constant world twist ``(v_x, v_y, omega)`` of its frame origin. The
    fingertip moves as a rigid body whose contact point has the object's material
    velocity (plus the slip): nothing here places it from the contact coordinates.
    ``rate_sign`` = -1 deliberately flips the contact ODE to show the test detects it.
    """
    kappa_f = 1.0 / TIP_RADIUS
    v_object, omega_object = object_twist[:2], object_twist[2]
    T_object, finger, u = state[:3], state[3:6], state[6]
    point, normal, tangent = contact.contact_frame(T_object, shape, u)
    kappa_o = shapes.boundary(shape, u).curvature
    ds_o, _ = contact.contact_rates(kappa_o, kappa_f, omega_rel, v_slip)
    du = rate_sign * ds_o / shapes.parameter_speed(shape, u)
    v_contact = v_object + _cross_z(omega_object, point - T_object[:2])
    omega_finger = omega_object + omega_rel
    v_finger_point = v_contact + v_slip * tangent
    v_centre = v_finger_point + _cross_z(omega_finger, finger[:2] - point)
    d_object = jnp.concatenate([v_object, omega_object[None]])
    d_finger = jnp.concatenate([v_centre, omega_finger[None]])
    return jnp.concatenate([d_object, d_finger, du[None]])


@partial(jax.jit, static_argnames="steps")
def integrate(shape, state, duration, omega_rel, v_slip, twist, rate_sign=1.0, steps=2000):
    """Fixed-step RK4 of :func:`_derivative` over ``duration`` seconds."""
    h = duration / steps

    def f(x):
        return _derivative(shape, x, omega_rel, v_slip, twist, rate_sign)

    def body(_, x):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    return jax.lax.fori_loop(0, steps, body, state)


advance_contact = jax.jit(contact.advance_contact, static_argnames="substeps")


def initial_state(shape, u0, T_object):
    state = contact.ContactState(jnp.asarray(u0), jnp.asarray(0.4))
    finger = contact.fingertip_pose(T_object, shape, TIP_RADIUS, state)
    return jnp.concatenate([T_object, finger, jnp.asarray([u0])])


def contact_drift(shape, final):
    """Gap and normal misalignment between the rigid fingertip and the contact coords."""
    T_object, finger, u = final[:3], final[3:6], final[6]
    point, normal, _ = contact.contact_frame(T_object, shape, u)
    gap = float(jnp.linalg.norm(finger[:2] - (point + TIP_RADIUS * normal)))
    finger_normal = (point - finger[:2]) / jnp.linalg.norm(point - finger[:2])
    misalignment = float(jnp.linalg.norm(finger_normal + normal))
    return gap, misalignment


def integrate_piecewise(shape, state, duration, omega_rel, v_slip, twist):
    """Integrate, stopping just short of every rounded-polygon segment junction.

    A rounded polygon's curvature jumps where a fillet meets an edge, so the contact rate
    jumps too; RK4 is only first-order accurate over a step that straddles the jump.
    On such a shape the rate is constant on each segment, so the crossing times are known.
    """
    if not isinstance(shape, shapes.RoundedPolygon):
        return integrate(shape, state, duration, omega_rel, v_slip, twist)
    starts = np.append(np.asarray(shape.segment_start), float(shape.perimeter))
    kappa_f = 1.0 / TIP_RADIUS
    remaining = duration
    while remaining > 0:
        s = float(state[6]) % float(shape.perimeter)
        index = min(np.searchsorted(starts, s, side="right") - 1, len(starts) - 2)
        kappa = float(shapes.boundary(shape, s).curvature)
        rate = (omega_rel + kappa_f * v_slip) / (kappa + kappa_f)
        to_junction = (starts[index + 1] - s) if rate > 0 else (s - starts[index])
        # Stop 1 ns short of the junction (an RK4 stage past it would use the other
        # segment's rate); when already that close, step 2 ns across it.
        before = to_junction / abs(rate) - 1e-9
        piece = min(remaining, before if before > 1e-9 else 2e-9)
        state = integrate(shape, state, piece, omega_rel, v_slip, twist)
        remaining -= piece
    return state


def start_parameter(shape, fraction):
    """A start away from a rounded polygon's curvature jumps only matters for accuracy of
    RK4 across a jump, which the fine step handles; any fraction is allowed."""
    return fraction * float(shapes.parameter_period(shape))


@SETTINGS
@given(
    planar_shapes(),
    st.floats(0, 1),
    st.floats(-3.0, 3.0).filter(lambda w: abs(w) > 0.3),
    st.sampled_from(["rolling", "sliding"]),
)
def test_rigid_fingertip_stays_in_contact(shape, fraction, rate, mode):
    T_object = jnp.asarray([0.1, -0.05, 0.3])
    twist = jnp.asarray([0.02, -0.01, 0.5])
    omega_rel, v_slip = (rate, 0.0) if mode == "rolling" else (0.0, 0.02 * rate)
    u0 = start_parameter(shape, fraction)
    final = integrate_piecewise(
        shape, initial_state(shape, u0, T_object), 0.5, omega_rel, v_slip, twist
    )
    gap, misalignment = contact_drift(shape, final)
    assert gap < 1e-6 and misalignment < 1e-6


def test_flipped_contact_ode_sign_drifts():
    shape = ellipse_shape()
    twist = jnp.asarray([0.0, 0.0, 0.2])
    T_object = jnp.asarray([0.0, 0.0, 0.0])
    state = initial_state(shape, 0.3, T_object)
    gap, _ = contact_drift(shape, integrate(shape, state, 0.5, 2.0, 0.0, twist, rate_sign=-1.0))
    assert gap > 1e-3


@SETTINGS
# |ds| / tip radius < pi, so the turn of the fingertip is measured unambiguously below.
@given(planar_shapes(), st.floats(0, 1), st.floats(-0.03, 0.03).filter(lambda d: abs(d) > 1e-3))
def test_advance_contact_matches_rigid_rolling(shape, fraction, ds_total):
    """advance_contact (integrated in arc length) lands where the rigid rolling motion
    does, and rolling traverses equal arc lengths on object and fingertip."""
    T_object = jnp.asarray([0.0, 0.0, 0.0])
    twist = jnp.zeros(3)
    u0 = start_parameter(shape, fraction)
    start = contact.ContactState(jnp.asarray(u0), jnp.asarray(0.4))
    # 256 RK4 substeps: at 64, an ellipse of aspect 4.7 (a = 0.094, b = 0.02, curvature up
    # to 234 /m) lands 1.4e-8 from the converged contact, over the 1e-8 checked below.
    advanced = advance_contact(shape, TIP_RADIUS, start, jnp.asarray(ds_total), ROLL, substeps=256)
    # Rigid rolling at unit relative angular velocity until the same arc length is covered.
    s_target = float(shapes.arc_length(shape, advanced.u) - shapes.arc_length(shape, u0))
    assert s_target == pytest.approx(ds_total, rel=1e-7, abs=1e-12)
    dphi = float(advanced.phi_rel - start.phi_rel)
    omega = np.sign(dphi)
    final = integrate_piecewise(
        shape, initial_state(shape, u0, T_object), abs(dphi), omega, 0.0, twist
    )
    assert float(final[6]) == pytest.approx(float(advanced.u), abs=1e-8)
    # Fingertip orientation relative to the object accumulated by the rigid motion.
    assert float(final[5] - final[2]) == pytest.approx(float(advanced.phi_rel), abs=1e-8)
    # Equal arc lengths: the contact point moved r * (change of its angle on the fingertip).
    finger_angle = []
    for state in (initial_state(shape, u0, T_object), final):
        point, _, _ = contact.contact_frame(state[:3], shape, state[6])
        rel = point - state[3:5]
        finger_angle.append(np.arctan2(rel[1], rel[0]) - float(state[5]))
    turned = np.angle(np.exp(1j * (finger_angle[1] - finger_angle[0])))
    assert TIP_RADIUS * turned == pytest.approx(-ds_total, abs=1e-8)


def test_sliding_keeps_relative_orientation_and_fixed_does_not_move():
    shape = ellipse_shape()
    start = contact.ContactState(jnp.asarray(1.0), jnp.asarray(0.25))
    slid = contact.advance_contact(shape, TIP_RADIUS, start, jnp.asarray(0.01), SLIDE)
    assert float(slid.phi_rel) == 0.25
    moved = float(shapes.arc_length(shape, slid.u) - shapes.arc_length(shape, start.u))
    assert moved == pytest.approx(0.01, rel=1e-7)
    fixed = contact.advance_contact(shape, TIP_RADIUS, start, jnp.asarray(0.01), FIXED)
    assert float(fixed.u) == 1.0 and float(fixed.phi_rel) == 0.25


def test_disc_on_straight_edge_rolls_like_a_wheel():
    square = rounded_square(0.1, 0.01)
    u_on_edge = float(square.segment_start[1]) + 0.02
    kappa = shapes.boundary(square, u_on_edge).curvature
    assert float(kappa) == 0.0
    ds_o, ds_f = contact.contact_rates(kappa, 1.0 / TIP_RADIUS, 2.0, 0.0)
    assert float(ds_o) == pytest.approx(TIP_RADIUS * 2.0)
    assert float(ds_f) == pytest.approx(-TIP_RADIUS * 2.0)


# --------------------------------------------------------------------------- forces


@SETTINGS
@given(st.integers(1, 5), st.integers(0, 10_000))
def test_grasp_matrix_matches_summed_forces_and_torques(n, seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n, 2)) * 0.05
    angles = rng.uniform(0, 2 * np.pi, n)
    normals = np.stack([np.cos(angles), np.sin(angles)], 1)
    forces = rng.normal(size=(n, 2))
    G = np.asarray(contact.grasp_matrix(jnp.asarray(points), jnp.asarray(normals)))
    tangents = np.stack([-normals[:, 1], normals[:, 0]], 1)
    world_forces = forces[:, :1] * tangents + forces[:, 1:] * normals
    torque = np.sum(points[:, 0] * world_forces[:, 1] - points[:, 1] * world_forces[:, 0])
    expected = np.concatenate([world_forces.sum(axis=0), [torque]])
    np.testing.assert_allclose(G @ forces.reshape(-1), expected, atol=1e-12)


def test_grasp_matrix_maps_internal_force_to_zero():
    # Three equal inward pushes at 120 degrees on a disc: a pure internal force.
    angles = np.array([0.3, 0.3 + 2 * np.pi / 3, 0.3 + 4 * np.pi / 3])
    normals = np.stack([np.cos(angles), np.sin(angles)], 1)
    points = 0.05 * normals
    G = contact.grasp_matrix(jnp.asarray(points), jnp.asarray(normals))
    f = np.tile([0.0, -2.0], 3)
    np.testing.assert_allclose(G @ f, 0.0, atol=1e-14)
    # Two antipodal contacts on an ellipse squeezing with friction along the common line.
    ellipse = ellipse_shape()
    p1, n1, _ = contact.contact_frame(jnp.zeros(3), ellipse, 0.0)
    p2, n2, _ = contact.contact_frame(jnp.zeros(3), ellipse, np.pi)
    G2 = contact.grasp_matrix(jnp.stack([p1, p2]), jnp.stack([n1, n2]))
    np.testing.assert_allclose(G2 @ jnp.asarray([0.0, -1.5, 0.0, -1.5]), 0.0, atol=1e-14)
    assert float(jnp.linalg.norm(G2 @ jnp.asarray([0.0, -1.5, 0.0, -1.0]))) > 0.4


@SETTINGS
@given(st.floats(0.1, 1.5), st.floats(-3, 3), st.floats(-3, 0.5), st.sampled_from([1.0, -1.0]))
def test_friction_laws_per_mode(mu, f_t, f_n, slip):
    force = jnp.asarray([f_t, f_n])
    inside = f_n <= 0 and abs(f_t) <= -mu * f_n
    violation = float(contact.friction_violation(force, mu, ROLL, slip))
    assert (violation <= 1e-12) == inside or abs(abs(f_t) + mu * f_n) < 1e-9
    assert float(contact.friction_violation(force, mu, FIXED, slip)) == violation
    margin = float(contact.friction_margin(force, mu))
    assert (margin >= 0) == (abs(f_t) <= -mu * f_n) or abs(margin) < 1e-9
    # A sliding force is admissible only on the boundary ray along the slip.
    on_ray = jnp.asarray([mu * slip * 2.0, -2.0])
    assert float(contact.friction_violation(on_ray, mu, SLIDE, slip)) < 1e-12
    against = jnp.asarray([-mu * slip * 2.0, -2.0])
    assert float(contact.friction_violation(against, mu, SLIDE, slip)) == pytest.approx(4 * mu)


@SETTINGS
@given(
    st.floats(0.1, 1.5),
    st.sampled_from([0, 1, 2]),
    st.sampled_from([1.0, -1.0]),
    st.floats(0, 5),
    st.floats(0, 5),
)
def test_generator_combinations_obey_the_friction_law(mu, mode, slip, l1, l2):
    E = contact.friction_generators(jnp.asarray(mu), mode, slip)
    force = E @ jnp.asarray([l1, l2])
    assert float(contact.friction_violation(force, mu, mode, slip)) < 1e-12


def test_support_friction_limit_surface():
    mass, mu, c = 0.4, 0.3, 0.03
    f_max, m_max = mu * mass * 9.81, mu * mass * 9.81 * c
    wrench = contact.support_friction_wrench(jnp.asarray([0.2, 0.0, 0.0]), mass, mu, c)
    np.testing.assert_allclose(wrench, [-f_max, 0, 0], rtol=1e-12)
    wrench = contact.support_friction_wrench(jnp.asarray([0.0, 0.0, -1.0]), mass, mu, c)
    np.testing.assert_allclose(wrench, [0, 0, m_max], rtol=1e-12)
    np.testing.assert_array_equal(contact.support_friction_wrench(jnp.zeros(3), mass, mu, c), 0)
    rng = np.random.default_rng(1)
    for twist in rng.normal(size=(20, 3)):
        w = np.asarray(contact.support_friction_wrench(jnp.asarray(twist), mass, mu, c))
        # On the ellipsoidal limit surface, opposing the motion, independent of speed.
        assert (w[0] ** 2 + w[1] ** 2) / f_max**2 + w[2] ** 2 / m_max**2 == pytest.approx(1.0)
        assert np.dot(w, twist) < 0
        w_fast = contact.support_friction_wrench(jnp.asarray(7.0 * twist), mass, mu, c)
        np.testing.assert_allclose(w_fast, w, rtol=1e-12)
        # Maximum dissipation: no other wrench on the surface dissipates more power.
        angles = rng.uniform(0, 2 * np.pi, (200, 2))
        others = np.stack(
            [
                f_max * np.cos(angles[:, 0]) * np.cos(angles[:, 1]),
                f_max * np.sin(angles[:, 0]) * np.cos(angles[:, 1]),
                m_max * np.sin(angles[:, 1]),
            ],
            1,
        )
        assert np.dot(w, twist) <= np.min(others @ twist) + 1e-12


def test_gravity_wrench():
    np.testing.assert_allclose(
        contact.gravity_wrench(jnp.asarray(0.5), jnp.asarray([0.0, -9.81])), [0, -4.905, 0]
    )


def test_fingertip_pose_places_disc_outside_along_normal():
    shape = ellipse_shape()
    T = jnp.asarray([0.2, 0.1, 0.7])
    state = contact.ContactState(jnp.asarray(2.0), jnp.asarray(-0.3))
    pose = contact.fingertip_pose(T, shape, TIP_RADIUS, state)
    local = np.asarray(rotation(-T[2]) @ (pose[:2] - T[:2]))
    assert float(shapes.signed_distance(shape, jnp.asarray(local))) == pytest.approx(TIP_RADIUS)
    assert float(pose[2]) == pytest.approx(0.7 - 0.3)
