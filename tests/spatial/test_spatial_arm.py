"""Tests for kernels.spatial.arm against plain NumPy / SciPy references and finite differences.

The references here share no code with the kernel: forward kinematics is an explicit
product of the elementary DH matrices ``Rz Tz Tx Rx`` with the base pose applied through
SciPy's ``Rotation``, rotation vectors come from SciPy, and derivatives are central
differences.
"""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import reconfig  # noqa: F401  (float64)
from kernels.spatial import arm as sa

# --------------------------------------------------------------------------- example arm

# A 6-DOF anthropomorphic arm (elbow manipulator with a spherical wrist), standard DH rows
# [a, alpha, d, theta_offset]: shoulder yaw about the base z at height 0.30 m, shoulder
# pitch, a 0.25 m upper arm, elbow, a 0.20 m forearm ending at the wrist centre (wrist
# roll, pitch), then 0.06 m to the fingertip centre along the tool axis (tool roll). At
# q = 0 the arm is stretched horizontally along the base x axis, the fingertip's z axis
# pointing along it; reach from the shoulder 0.51 m.
EXAMPLE_DH = [
    [0.0, np.pi / 2, 0.30, 0.0],
    [0.25, 0.0, 0.0, 0.0],
    [0.0, np.pi / 2, 0.0, np.pi / 2],
    [0.0, -np.pi / 2, 0.20, 0.0],
    [0.0, np.pi / 2, 0.0, 0.0],
    [0.0, 0.0, 0.06, 0.0],
]
# Rolls (joints 4 and 6) turn a full turn either way, as on UR arms, so any roll about the
# tool axis is reachable without a wrist flip.
EXAMPLE_LIMITS = [
    [-2.9, 2.9],
    [-1.5, 2.5],
    [-2.6, 2.6],
    [-2 * np.pi, 2 * np.pi],
    [-2.2, 2.2],
    [-2 * np.pi, 2 * np.pi],
]
EXAMPLE_TIP_RADIUS = 0.012
EXAMPLE_LINK_RADIUS = 0.025
# Elbow up, wrist bent down: the fingertip in front of the base, near the object's height.
EXAMPLE_HOME = [0.0, 0.5, -1.0, 0.0, 0.5, 0.0]
OBJECT_CENTRE = np.array([0.0, 0.0, 0.3])
BASE_DISTANCE = 0.35  # m, horizontal, from the object centre to each base
REACH_SPHERE_RADIUS = 0.06  # m: fingertip centres on a 0.05 m object with a 0.01 m tip


def example_base(angle):
    """World base pose at ``angle`` around the object, its x axis facing the object."""
    yaw = angle + np.pi
    position = [BASE_DISTANCE * np.cos(angle), BASE_DISTANCE * np.sin(angle), 0.0]
    return position + [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]


def example_arm(angle=0.0):
    return sa.spatial_arm(
        example_base(angle), EXAMPLE_DH, EXAMPLE_LIMITS, EXAMPLE_TIP_RADIUS, EXAMPLE_LINK_RADIUS
    )


# --------------------------------------------------------------------------- references


def _rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _rot_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _translate(x=0.0, z=0.0):
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def numpy_frames(base, dh, q):
    """(L+1, 4, 4) world frames by an explicit product of elementary DH matrices."""
    base = np.asarray(base, float)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([base[4], base[5], base[6], base[3]]).as_matrix()
    T[:3, 3] = base[:3]
    result = [T]
    for (a, alpha, d, offset), qi in zip(np.asarray(dh), np.asarray(q), strict=True):
        T = T @ _rot_z(qi + offset) @ _translate(z=d) @ _translate(x=a) @ _rot_x(alpha)
        result.append(T)
    return np.array(result)


def numpy_tip(arm, q):
    T = numpy_frames(arm.base, arm.dh, q)[-1]
    return T[:3, :3], T[:3, 3]


def random_arm(rng, joints=6, limit=np.pi):
    """A random DH arm: link sizes up to 0.3 m, random twists and offsets, random base."""
    dh = np.column_stack(
        [
            rng.uniform(-0.3, 0.3, joints),
            rng.uniform(-np.pi, np.pi, joints),
            rng.uniform(-0.3, 0.3, joints),
            rng.uniform(-np.pi, np.pi, joints),
        ]
    )
    quaternion = rng.normal(size=4)
    quaternion /= np.linalg.norm(quaternion)
    base = np.concatenate([rng.uniform(-1, 1, 3), quaternion])
    limits = np.tile([-limit, limit], (joints, 1))
    return sa.spatial_arm(base, dh, limits, 0.01, 0.02)


def pointing_target(normal):
    """``(R, p)``: fingertip centre at ``OBJECT_CENTRE + 0.06 n``, its z axis along ``-n``."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    z = -normal
    side = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.array([1.0, 0.0, 0.0])
    x = side / np.linalg.norm(side)
    return np.column_stack([x, np.cross(z, x), z]), OBJECT_CENTRE + REACH_SPHERE_RADIUS * normal


def rotvec(R):
    return Rotation.from_matrix(np.array(R)).as_rotvec()  # a writable copy


# --------------------------------------------------------------------------- jitted kernels

frames = jax.jit(sa.frames)
tip = jax.jit(sa.tip_pose)
jac = jax.jit(sa.jacobian)
capsules = jax.jit(sa.link_capsules)
torques = jax.jit(sa.joint_torques)
rotation_error = jax.jit(sa.rotation_error)
excess = jax.jit(sa.joint_limit_excess)
margin = jax.jit(sa.joint_limit_margin)
ik = jax.jit(sa.inverse_kinematics, static_argnames="iterations")
ik_batch = jax.jit(
    jax.vmap(partial(sa.inverse_kinematics, iterations=10), in_axes=(None, 0, 0, 0)),
)
# Three arms (a stacked SpatialArm) times many targets each, from one home configuration.
ik_arms_targets = jax.jit(
    jax.vmap(
        jax.vmap(partial(sa.inverse_kinematics, iterations=40), in_axes=(None, 0, 0, None)),
        in_axes=(0, 0, 0, None),
    )
)


# --------------------------------------------------------------------------- kinematics


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frames_and_tip_pose_match_numpy_dh_product(seed):
    rng = np.random.default_rng(seed)
    arm = random_arm(rng)
    q = rng.uniform(-np.pi, np.pi, 6)
    expected = numpy_frames(arm.base, arm.dh, q)
    np.testing.assert_allclose(np.asarray(frames(arm, jnp.asarray(q))), expected, atol=1e-12)
    R, p = tip(arm, jnp.asarray(q))
    np.testing.assert_allclose(np.asarray(R), expected[-1, :3, :3], atol=1e-12)
    np.testing.assert_allclose(np.asarray(p), expected[-1, :3, 3], atol=1e-12)


def test_example_arm_is_stretched_horizontally_at_zero():
    """q = 0: shoulder at 0.30 m above the base, tip 0.51 m along the base x axis."""
    arm = example_arm(0.0)
    origins = numpy_frames(arm.base, arm.dh, np.zeros(6))[:, :3, 3]
    np.testing.assert_allclose(origins[1], [BASE_DISTANCE, 0.0, 0.30], atol=1e-12)
    R, p = tip(arm, jnp.zeros(6))
    np.testing.assert_allclose(np.asarray(p), [BASE_DISTANCE - 0.51, 0.0, 0.30], atol=1e-12)
    np.testing.assert_allclose(np.asarray(R)[:, 2], [-1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("seed", [3, 4])
def test_jacobian_matches_central_differences(seed):
    rng = np.random.default_rng(seed)
    arm = random_arm(rng)
    q = rng.uniform(-np.pi, np.pi, 6)
    h = 1e-6
    numeric = np.zeros((6, 6))
    for i in range(6):
        step = np.zeros(6)
        step[i] = h
        R_plus, p_plus = numpy_tip(arm, q + step)
        R_minus, p_minus = numpy_tip(arm, q - step)
        numeric[:3, i] = (p_plus - p_minus) / (2 * h)
        numeric[3:, i] = rotvec(R_plus @ R_minus.T) / (2 * h)
    np.testing.assert_allclose(np.asarray(jac(arm, jnp.asarray(q))), numeric, atol=1e-6)


def test_link_capsules_join_the_frame_origins_and_end_at_the_tip():
    rng = np.random.default_rng(5)
    arm = random_arm(rng)
    q = rng.uniform(-np.pi, np.pi, 6)
    segments = np.asarray(capsules(arm, jnp.asarray(q)))
    origins = numpy_frames(arm.base, arm.dh, q)[:, :3, 3]
    assert segments.shape == (6, 2, 3)
    np.testing.assert_allclose(segments[:, 0], origins[:-1], atol=1e-12)
    np.testing.assert_allclose(segments[:, 1], origins[1:], atol=1e-12)
    np.testing.assert_allclose(segments[-1, 1], numpy_tip(arm, q)[1], atol=1e-12)
    np.testing.assert_allclose(segments[0, 0], np.asarray(arm.base[:3]), atol=1e-12)


def test_example_arm_spherical_wrist_has_zero_length_links():
    """Frames 2 and 3, and 4 and 5, share their origins: those capsules are spheres."""
    segments = np.asarray(capsules(example_arm(), jnp.asarray(EXAMPLE_HOME)))
    lengths = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    np.testing.assert_allclose(lengths, [0.30, 0.25, 0.0, 0.20, 0.0, 0.06], atol=1e-12)


@pytest.mark.parametrize("seed", [6, 7])
def test_rotation_error_is_scipys_rotation_vector_of_the_relative_rotation(seed):
    rng = np.random.default_rng(seed)
    R, R_target = Rotation.random(2, random_state=rng).as_matrix()
    error = np.array(rotation_error(jnp.asarray(R_target), jnp.asarray(R)))  # writable
    np.testing.assert_allclose(error, rotvec(R_target @ R.T), atol=1e-12)
    np.testing.assert_allclose(Rotation.from_rotvec(error).as_matrix() @ R, R_target, atol=1e-12)
    assert np.linalg.norm(np.asarray(rotation_error(jnp.asarray(R), jnp.asarray(R)))) < 1e-15


def test_kernels_keep_float32():
    arm = sa.spatial_arm(example_base(0.0), EXAMPLE_DH, EXAMPLE_LIMITS, 0.01, 0.02, jnp.float32)
    q = jnp.asarray(EXAMPLE_HOME, jnp.float32)
    R, p = tip(arm, q)
    assert frames(arm, q).dtype == jnp.float32 and jac(arm, q).dtype == jnp.float32
    assert torques(arm, q, jnp.ones(3, jnp.float32), jnp.ones(3, jnp.float32)).dtype == jnp.float32
    q_ik, position_error, orientation_error = ik(arm, R, p, q + 0.05, iterations=5)
    assert q_ik.dtype == position_error.dtype == orientation_error.dtype == jnp.float32
    assert float(position_error) < 1e-4


# --------------------------------------------------------------------------- limits, torques


def test_joint_limit_excess_and_margin():
    arm = sa.spatial_arm(
        example_base(0.0), EXAMPLE_DH[:3], [[-1.0, 1.0], [0.0, 2.0], [-0.5, 0.5]], 0.01, 0.02
    )
    q = jnp.asarray([1.5, 1.0, -0.75])
    np.testing.assert_allclose(np.asarray(excess(arm, q)), [0.5, 0.0, 0.25], atol=1e-15)
    np.testing.assert_allclose(np.asarray(margin(arm, q)), [-0.5, 1.0, -0.25], atol=1e-15)


def _material_point(arm, q, offset_at_q0, q0):
    """World position of the last link's material point that lies ``offset_at_q0`` (3,)
    from the fingertip centre at ``q0``, at joint angles ``q`` (NumPy FK only)."""
    R0, p0 = numpy_tip(arm, q0)
    local = R0.T @ offset_at_q0  # fixed in the tip frame
    R, p = numpy_tip(arm, q)
    return p + R @ local


@pytest.mark.parametrize("seed", [8, 9, 10])
def test_joint_torques_obey_virtual_work_at_the_contact_point(seed):
    """``tau . dq = f . dp / eps``: ``dp`` the finite-difference displacement of the
    contact point (``-tip_radius n`` from the fingertip centre, a material point of the
    last link) under a small joint motion ``eps dq``, by NumPy forward kinematics."""
    rng = np.random.default_rng(seed)
    arm = random_arm(rng)
    q = rng.uniform(-np.pi, np.pi, 6)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    force = rng.normal(size=3)  # a general force: normal and tangential parts
    tau = np.asarray(torques(arm, jnp.asarray(q), jnp.asarray(force), jnp.asarray(normal)))
    offset = -float(arm.tip_radius) * normal
    eps = 1e-8
    old = np.asarray(jac(arm, jnp.asarray(q)))[:3].T @ force  # the force at the centre
    for _ in range(3):
        dq = rng.normal(size=6)
        dp = _material_point(arm, q + eps * dq, offset, q) - _material_point(arm, q, offset, q)
        work = force @ dp / eps
        # Forward differences: O(eps) truncation, ~1e-7 relative here, rounding ~1e-8;
        # relative to |f| |dp| / eps so that a cancelling product is not held to less.
        scale = np.linalg.norm(force) * np.linalg.norm(dp) / eps
        assert tau @ dq == pytest.approx(work, rel=1e-6, abs=1e-6 * scale)
    # The contact Jacobian is that point's velocity Jacobian (central differences).
    J_c = np.asarray(sa.contact_jacobian(arm, jnp.asarray(q), jnp.asarray(offset)))
    for j in range(6):
        step = np.zeros(6)
        step[j] = 1e-6
        column = (
            _material_point(arm, q + step, offset, q) - _material_point(arm, q - step, offset, q)
        ) / 2e-6
        np.testing.assert_allclose(J_c[:, j], column, atol=1e-8)
        assert tau[j] == pytest.approx(column @ force, abs=1e-8)
    # The old torques (the force at the fingertip centre) fail the same check.
    assert np.max(np.abs(old - tau)) > 1e-3 * np.max(np.abs(tau))


def test_joint_torques_include_the_moment_of_a_tangential_force():
    """The old ``J_lin^T f`` (the force at the fingertip centre) differs from the
    torques of a force with a tangential part by ``J_ang^T (r x f)``, about
    ``tip_radius |f_t|`` times the wrist's lever; a purely normal force passes through
    the centre, so for it the two agree."""
    arm = example_arm()
    q = jnp.asarray(EXAMPLE_HOME)
    R, _ = numpy_tip(arm, np.asarray(EXAMPLE_HOME))
    normal = -R[:, 2]  # the fingertip's z axis points into the object
    tangent = R[:, 0]
    J = np.asarray(jac(arm, q))
    force = 5.0 * tangent - 3.0 * normal
    tau = np.asarray(torques(arm, q, jnp.asarray(force), jnp.asarray(normal)))
    at_centre = J[:3].T @ force
    moment = np.cross(-EXAMPLE_TIP_RADIUS * normal, force)  # r x f about the centre
    np.testing.assert_allclose(tau, at_centre + J[3:].T @ moment, atol=1e-12)
    assert np.max(np.abs(tau - at_centre)) > 0.5 * EXAMPLE_TIP_RADIUS * 5.0
    pushing = -3.0 * normal
    np.testing.assert_allclose(
        np.asarray(torques(arm, q, jnp.asarray(pushing), jnp.asarray(normal))),
        J[:3].T @ pushing,
        atol=1e-12,
    )


# --------------------------------------------------------------------------- inverse kinematics


def _assert_within(q, arm):
    q = np.asarray(q)
    assert np.all(q >= np.asarray(arm.lower)) and np.all(q <= np.asarray(arm.upper))


@pytest.mark.parametrize("seed", [10, 11])
def test_ik_from_nearby_start_converges_batched(seed):
    """jit(vmap) over 16 targets FK(q_true); starts q_true + 0.1 rad noise; 10 iterations."""
    rng = np.random.default_rng(seed)
    arm = random_arm(rng)
    q_true = rng.uniform(-2.5, 2.5, (16, 6))
    q_start = q_true + rng.normal(scale=0.1, size=q_true.shape)
    targets = [numpy_tip(arm, qt) for qt in q_true]
    R_targets = jnp.asarray(np.array([t[0] for t in targets]))
    p_targets = jnp.asarray(np.array([t[1] for t in targets]))
    q, position_error, orientation_error = ik_batch(arm, R_targets, p_targets, q_start)
    assert np.all(np.asarray(position_error) < 1e-8)
    assert np.all(np.asarray(orientation_error) < 1e-8)
    for qi, (R_target, p_target) in zip(np.asarray(q), targets, strict=True):
        _assert_within(qi, arm)
        R, p = numpy_tip(arm, qi)
        assert np.linalg.norm(p - p_target) < 1e-8
        assert np.linalg.norm(rotvec(R_target @ R.T)) < 1e-8


def test_ik_out_of_reach_is_finite_and_within_limits():
    arm = example_arm(0.0)
    R_target = jnp.eye(3)
    p_target = jnp.asarray([5.0, 5.0, 5.0])
    q, position_error, orientation_error = ik(
        arm, R_target, p_target, jnp.asarray(EXAMPLE_HOME), iterations=30
    )
    assert np.all(np.isfinite(np.asarray(q)))
    _assert_within(q, arm)
    distance_to_shoulder = np.linalg.norm(np.asarray(p_target) - [BASE_DISTANCE, 0.0, 0.3])
    assert float(position_error) >= distance_to_shoulder - 0.51 - 1e-9
    np.testing.assert_allclose(
        float(position_error), np.linalg.norm(numpy_tip(arm, q)[1] - p_target), rtol=1e-12
    )
    assert np.isfinite(float(orientation_error))


def test_ik_respects_limits_that_exclude_the_target():
    """Tight limits around a start far from the target's joint angles: the answer stays in."""
    rng = np.random.default_rng(12)
    wide = random_arm(rng)
    q_true = rng.uniform(-2.0, 2.0, 6)
    R_target, p_target = numpy_tip(wide, q_true)
    q_start = q_true + 1.0
    limits = np.column_stack([q_start - 0.3, q_start + 0.3])
    arm = wide._replace(lower=jnp.asarray(limits[:, 0]), upper=jnp.asarray(limits[:, 1]))
    q, position_error, _ = ik(
        arm, jnp.asarray(R_target), jnp.asarray(p_target), jnp.asarray(q_start), iterations=30
    )
    _assert_within(q, arm)
    assert np.all(np.asarray(excess(arm, q)) == 0.0)
    assert np.isfinite(float(position_error))


def test_ik_tracks_a_small_motion_in_few_iterations():
    """Warm start as in the planner: the previous solution, the target 5 mm and 0.05 rad away."""
    arm = example_arm(0.0)
    R0, p0 = numpy_tip(arm, np.asarray(EXAMPLE_HOME))
    q0 = np.asarray(EXAMPLE_HOME)
    R_target = Rotation.from_rotvec([0.03, -0.02, 0.035]).as_matrix() @ R0
    p_target = p0 + [0.003, -0.002, 0.0035]
    q, position_error, orientation_error = ik(
        arm, jnp.asarray(R_target), jnp.asarray(p_target), jnp.asarray(q0), iterations=5
    )
    assert float(position_error) < 1e-6 and float(orientation_error) < 1e-6
    R, p = numpy_tip(arm, np.asarray(q))
    assert np.linalg.norm(p - p_target) < 1e-6


def _hemisphere_normals(facing, count=24, min_cosine=0.2):
    """Fibonacci-spiral unit vectors with ``n . facing >= min_cosine``."""
    k = np.arange(4 * count)
    z = 1 - 2 * (k + 0.5) / k.size
    angle = np.pi * (1 + 5**0.5) * k
    normals = np.column_stack(
        [np.sqrt(1 - z * z) * np.cos(angle), np.sqrt(1 - z * z) * np.sin(angle), z]
    )
    return normals[normals @ facing >= min_cosine][:count]


def test_example_arms_reach_a_sphere_around_the_object_pointing_at_it():
    """Three example arms 120 degrees apart, bases 0.35 m from the object at (0, 0, 0.3):
    each reaches fingertip centres 0.06 m from the object centre on the side facing it,
    with the fingertip's z axis at the centre, within its limits, from the home pose."""
    angles = [0.0, 2 * np.pi / 3, 4 * np.pi / 3]
    arms = [example_arm(angle) for angle in angles]
    stacked = jax.tree.map(lambda *fields: jnp.stack(fields), *arms)
    R_targets, p_targets, normal_sets = [], [], []
    for angle in angles:
        facing = np.array([np.cos(angle), np.sin(angle), 0.0])
        normals = _hemisphere_normals(facing)
        targets = [pointing_target(n) for n in normals]
        R_targets.append([t[0] for t in targets])
        p_targets.append([t[1] for t in targets])
        normal_sets.append(normals)
    q, position_error, orientation_error = ik_arms_targets(
        stacked,
        jnp.asarray(np.array(R_targets)),
        jnp.asarray(np.array(p_targets)),
        jnp.asarray(EXAMPLE_HOME),
    )
    assert np.all(np.asarray(position_error) < 1e-8)
    assert np.all(np.asarray(orientation_error) < 1e-8)
    for arm, q_arm, normals in zip(arms, np.asarray(q), normal_sets, strict=True):
        for qi, n in zip(q_arm, normals, strict=True):
            _assert_within(qi, arm)
            R, p = numpy_tip(arm, qi)
            np.testing.assert_allclose(p, OBJECT_CENTRE + REACH_SPHERE_RADIUS * n, atol=1e-8)
            np.testing.assert_allclose(R[:, 2], -n, atol=1e-8)
