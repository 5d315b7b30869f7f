"""The replay's NumPy rotations against SciPy's (an independent implementation)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from reconfig.replay import rotations
from reconfig.replay.fingertip_control import rotation_error


def test_conversions_match_scipy():
    R = Rotation.random(500, random_state=3)
    v, M, q = R.as_rotvec(), R.as_matrix(), R.as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(rotations.matrix_of_rotvec(v), M, atol=1e-12)
    np.testing.assert_allclose(rotations.rotvec_of_matrix(M), v, atol=1e-9)
    np.testing.assert_allclose(rotations.matrix_of_quaternion(q), M, atol=1e-12)
    same_sign = np.sign(q[:, :1])
    np.testing.assert_allclose(rotations.quaternion_of_matrix(M), q * same_sign, atol=1e-12)
    tiny = np.array([[1e-10, -2e-10, 0.0]])
    np.testing.assert_allclose(
        rotations.matrix_of_rotvec(tiny), Rotation.from_rotvec(tiny).as_matrix(), atol=1e-15
    )


def test_rotation_error_is_the_world_rotation_vector():
    a, b = Rotation.random(50, random_state=4), Rotation.random(50, random_state=5)
    expected = (a * b.inv()).as_rotvec()
    got = rotation_error(a.as_quat()[:, [3, 0, 1, 2]], b.as_quat()[:, [3, 0, 1, 2]])
    np.testing.assert_allclose(got, expected, atol=1e-9)
