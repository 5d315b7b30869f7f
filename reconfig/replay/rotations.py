"""Rotation matrices, rotation vectors and quaternions, vectorised over a leading axis.

Plain NumPy (the replay's controller runs these every MuJoCo step, where SciPy's
``Rotation`` objects cost milliseconds). Quaternions are MuJoCo's ``(w, x, y, z)``.
"""

from __future__ import annotations

import numpy as np


def matrix_of_rotvec(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the rotations ``exp([v]x)`` of rotation vectors ``v`` (..., 3), rad."""
    v = np.asarray(v, np.float64)
    angle = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None, None]
    k = np.zeros(v.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    safe = np.maximum(angle, 1e-8)
    a = np.where(angle < 1e-8, 1.0, np.sin(safe) / safe)
    b = np.where(angle < 1e-8, 0.5, (1 - np.cos(safe)) / (safe * safe))
    return np.eye(3) + a * k + b * (k @ k)


def rotvec_of_matrix(r: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors (rad, angle in [0, pi]) of rotation matrices (..., 3, 3).

    From the skew part ``sin(angle) axis`` and the trace (exact and cheap) while every
    angle is below 3 rad; through the quaternion otherwise (the axis near pi)."""
    r = np.asarray(r, np.float64)
    skew = 0.5 * np.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]],
        -1,
    )
    sine = np.sqrt(np.einsum("...i,...i->...", skew, skew))
    angle = np.arctan2(sine, 0.5 * (np.trace(r, axis1=-2, axis2=-1) - 1.0))
    if np.all(angle < 3.0):
        scale = np.where(sine < 1e-12, 1.0, angle / np.maximum(sine, 1e-12))
        return skew * scale[..., None]
    return rotvec_of_quaternion(quaternion_of_matrix(r))


def quaternion_of_matrix(r: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions ``(w, x, y, z)``, ``w >= 0``, of rotation matrices."""
    r = np.asarray(r, np.float64)
    trace = np.trace(r, axis1=-2, axis2=-1)
    # Shepperd's method: divide by the largest of 4 w, 4 x, 4 y, 4 z (the stable pivot).
    pivot = np.argmax(np.stack([trace, r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]], -1), -1)
    q = np.empty(r.shape[:-2] + (4,))
    w = np.sqrt(np.maximum(1 + trace, 0)) / 2
    x = np.sqrt(np.maximum(1 + 2 * r[..., 0, 0] - trace, 0)) / 2
    y = np.sqrt(np.maximum(1 + 2 * r[..., 1, 1] - trace, 0)) / 2
    z = np.sqrt(np.maximum(1 + 2 * r[..., 2, 2] - trace, 0)) / 2
    zy, yz = r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0]
    xy = r[..., 1, 0] - r[..., 0, 1]
    s01 = r[..., 0, 1] + r[..., 1, 0]
    s02 = r[..., 0, 2] + r[..., 2, 0]
    s12 = r[..., 1, 2] + r[..., 2, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        cases = [
            np.stack([w, zy / (4 * w), yz / (4 * w), xy / (4 * w)], -1),
            np.stack([zy / (4 * x), x, s01 / (4 * x), s02 / (4 * x)], -1),
            np.stack([yz / (4 * y), s01 / (4 * y), y, s12 / (4 * y)], -1),
            np.stack([xy / (4 * z), s02 / (4 * z), s12 / (4 * z), z], -1),
        ]
    for index, case in enumerate(cases):
        q = np.where((pivot == index)[..., None], case, q)
    q *= np.where(q[..., :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rotvec_of_quaternion(q: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors (rad) of quaternions ``(w, x, y, z)`` (..., 4)."""
    q = np.asarray(q, np.float64)
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    vector = q[..., 1:]
    sine = np.linalg.norm(vector, axis=-1)
    angle = 2 * np.arctan2(sine, q[..., 0])
    scale = np.where(sine < 1e-12, 2.0, angle / np.where(sine < 1e-12, 1.0, sine))
    return vector * scale[..., None]


def matrix_of_quaternion(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of quaternions ``(w, x, y, z)`` (normalised first)."""
    q = np.asarray(q, np.float64)
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = (
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
    )
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = (
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
    )
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = (
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    )
    return m
