"""The fingertips' controller: the planned force fed forward, stiff tangential tracking.

MODEL.md §10 assumes the arms apply the planned contact forces. Each simulated fingertip
(a free sphere, its weight compensated) is pushed with the wrench

    F = f* + K_t (I - n n^T) e + K_n n n^T e + D (v* - v),    e = c* - c
    T = K_r log(R* R^T) + D_r (w* - w)

with ``f*`` the planned force on the object (normal part scaled by the squeeze), ``n``
the planned normal, ``c*``, ``v*``, ``R*``, ``w*`` the target centre, velocity,
orientation and angular velocity (:mod:`reconfig.replay.tip_motion`), and critical
damping ``D = 2 sqrt(K_t m)``, ``D_r = 2 sqrt(K_r I)``. Along the normal the tip is
force controlled (``K_n`` is a weak spring: with the tip at its target, the contact
carries ``f*``; penetrating ``p`` m changes it by ``K_n p``); across it the tip follows
the planned path, so the tangential force is whatever friction must give to carry the
object along, up to MuJoCo's cone.
"""

from __future__ import annotations

import numpy as np

from reconfig.replay.replay_settings import ReplaySettings


class FingertipController:
    """The wrench law above with the settings' gains."""

    def __init__(self, settings: ReplaySettings):
        self.k_t = settings.tangential_stiffness
        self.k_n = settings.normal_stiffness
        self.k_r = settings.rotation_stiffness
        self.d_t = 2 * np.sqrt(settings.tangential_stiffness * settings.tip_mass)
        self.d_r = 2 * np.sqrt(settings.rotation_stiffness * settings.tip_inertia)

    def wrenches(
        self,
        centre_target: np.ndarray,
        velocity_target: np.ndarray,
        quaternion_target: np.ndarray,
        angular_velocity_target: np.ndarray,
        force: np.ndarray,
        normal: np.ndarray,
        centres: np.ndarray,
        quaternions: np.ndarray,
        velocities: np.ndarray,
        angular_velocities: np.ndarray,
    ) -> np.ndarray:
        """(n, 6) world ``(force N, torque N m)`` on each fingertip at its centre: targets
        (n, ...) as in :class:`~reconfig.replay.tip_motion.TipTargets` and the tips' state:
        ``centres`` (n, 3), ``quaternions`` (n, 4) wxyz, ``velocities`` and world
        ``angular_velocities`` (n, 3)."""
        e = centre_target - centres
        along = (e * normal).sum(axis=1, keepdims=True) * normal
        out = np.empty((len(e), 6))
        out[:, :3] = (
            force
            + self.k_t * (e - along)
            + self.k_n * along
            + self.d_t * (velocity_target - velocities)
        )
        out[:, 3:] = self.k_r * rotation_error(quaternion_target, quaternions) + self.d_r * (
            angular_velocity_target - angular_velocities
        )
        return out


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """(n, 3) rad: the world rotation vector of ``target current^-1`` (quaternions wxyz)."""
    w1, v1 = target[:, :1], target[:, 1:]
    w2, v2 = current[:, :1], -current[:, 1:]
    w = w1 * w2 - (v1 * v2).sum(axis=1, keepdims=True)
    v = w1 * v2 + w2 * v1 + np.cross(v1, v2)
    v = np.where(w < 0, -v, v)
    sine = np.sqrt((v * v).sum(axis=1, keepdims=True))
    angle = 2 * np.arctan2(sine, np.abs(w))
    return v * np.where(sine < 1e-12, 2.0, angle / np.maximum(sine, 1e-12))
