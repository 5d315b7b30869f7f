"""kernels.lie.se3 against SciPy's Rotation (an independent implementation)."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import reconfig  # noqa: F401  (float64)
from kernels.lie import se3

RNG = np.random.default_rng(7)
QUATS = [q / np.linalg.norm(q) for q in RNG.normal(size=(8, 4))]


def _scipy(q):
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


@pytest.mark.parametrize("q", QUATS)
def test_quaternion_matrix_round_trip_matches_scipy(q):
    R = np.asarray(se3.quat_to_matrix(jnp.asarray(q)))
    np.testing.assert_allclose(R, _scipy(q).as_matrix(), atol=1e-12)
    back = np.asarray(se3.matrix_to_quat(jnp.asarray(R)))
    np.testing.assert_allclose(back, q if q[0] >= 0 else -q, atol=1e-12)


@pytest.mark.parametrize("q", QUATS)
def test_product_exp_log_and_angle_match_scipy(q):
    r = QUATS[0]
    product = np.asarray(se3.quat_multiply(jnp.asarray(q), jnp.asarray(r)))
    np.testing.assert_allclose(
        se3.quat_to_matrix(jnp.asarray(product)), (_scipy(q) * _scipy(r)).as_matrix(), atol=1e-12
    )
    rotvec = _scipy(q).as_rotvec()
    np.testing.assert_allclose(se3.log_quat(jnp.asarray(q)), rotvec, atol=1e-12)
    np.testing.assert_allclose(
        se3.quat_to_matrix(se3.exp_quat(jnp.asarray(rotvec))), _scipy(q).as_matrix(), atol=1e-12
    )
    angle = (_scipy(q).inv() * _scipy(r)).magnitude()
    assert float(se3.rotation_angle(jnp.asarray(q), jnp.asarray(r))) == pytest.approx(
        angle, abs=1e-7
    )
    np.testing.assert_allclose(se3.exp_quat(jnp.zeros(3)), [1, 0, 0, 0])


def test_interpolation_and_twist_take_one_pose_to_the_other():
    a, b = QUATS[1], -QUATS[2]  # the far sign: slerp must take the short arc
    Ta = jnp.asarray(np.r_[0.1, 0.2, 0.3, a])
    Tb = jnp.asarray(np.r_[0.4, -0.2, 0.5, b])
    halfway = np.asarray(se3.interpolate(Ta, Tb, 0.5))
    expected = Rotation.from_quat([[*a[1:], a[0]], [*b[1:], b[0]]])
    from scipy.spatial.transform import Slerp

    middle = Slerp([0, 1], expected)([0.5])[0]
    np.testing.assert_allclose(
        se3.quat_to_matrix(jnp.asarray(halfway[3:])), middle.as_matrix(), atol=1e-12
    )
    np.testing.assert_allclose(halfway[:3], [0.25, 0.0, 0.4])
    omega, v = se3.twist_between(Ta, Tb)
    R = se3.quat_to_matrix(se3.exp_quat(omega)) @ se3.quat_to_matrix(jnp.asarray(a))
    np.testing.assert_allclose(R, _scipy(b).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(v, [0.3, -0.4, 0.2], atol=1e-15)
    p = jnp.array([0.01, 0.02, -0.03])
    np.testing.assert_allclose(
        se3.transform_point(Ta, p), np.array(Ta[:3]) + _scipy(a).apply(np.array(p)), atol=1e-15
    )
    np.testing.assert_allclose(se3.hat(p) @ jnp.array([1.0, 2.0, 3.0]), np.cross(p, [1, 2, 3]))
