"""The fingertips' targets along a plan: centres, orientations and applied forces.

Fingertip ``i`` is a sphere of radius ``r_i`` whose centre the plan puts at
``c = point + r_i normal`` (the normal is the object's, outward). Its orientation follows
the planned contact mode (MODEL.md §2), as a relative rotation ``R_rel`` of the tip in
the object frame, ``R_tip = R_object R_rel`` (``R_rel = I`` at step 0):

- fixed and sliding motions: no relative rotation (``R_rel`` kept);
- rolling: no relative velocity at the contact and no spin about the normal, so the
  relative angular velocity is ``omega = n x dc / r`` in the object frame (``dc`` the
  centre's motion in the object frame): ``R_rel <- exp(n_mid x dc / r) R_rel``.

The applied force is the planned one with its normal part scaled by ``squeeze_scale``,
held over the motion from each step to the next: a step's forces balance the external
wrench of the motion from it to the next (FORMATS.md; the table's friction of that
motion), and a plan's last step is at rest (its external wrench zero), so blending
towards the next step's forces would drop the friction the motion still meets.
Between steps every other target moves linearly (rotations at a constant rate); the first
motion eases in from rest (:func:`ease_in`), as a quasi-static plan assumes: a target
that starts at full speed asks friction for an impulse it cannot give, and the
fingertips slip at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reconfig.replay.rotations import matrix_of_rotvec, quaternion_of_matrix, rotvec_of_matrix
from reconfig.replay.scene_parts import PlanInWorld


@dataclass(frozen=True)
class TipTargets:
    """The n fingertips' targets at T instants (world frame)."""

    centres: np.ndarray  # (T, n, 3) m
    velocities: np.ndarray  # (T, n, 3) m/s
    quaternions: np.ndarray  # (T, n, 4) orientations (w, x, y, z)
    angular_velocities: np.ndarray  # (T, n, 3) rad/s
    forces: np.ndarray  # (T, n, 3) N, on the object
    normals: np.ndarray  # (T, n, 3) unit, the object's outward normals


@dataclass(frozen=True)
class TipPath:
    """The fingertips' targets at every plan step."""

    centres: np.ndarray  # (S, n, 3) m
    rotations: np.ndarray  # (S, n, 3, 3)
    forces: np.ndarray  # (S, n, 3) N, applied (normal part scaled)
    normals: np.ndarray  # (S, n, 3)
    planned_normal_forces: np.ndarray  # (S, n) N, -force . normal of the plan
    turns: np.ndarray  # (S - 1, n, 3) rad, world rotation vectors from each step to the next

    def durations(self, step_time: float, max_speed: float) -> np.ndarray:
        """(S - 1,) s: how long each motion from a step to the next lasts, ``step_time``
        or, where a fingertip centre moves farther than ``max_speed * step_time`` m, that
        distance over ``max_speed`` (m/s). Quasi-statically: a plan's contact may slide
        3 cm in one step while the object moves 1 mm, and at ``step_time`` 0.1 s its
        target would start at 0.3 m/s, a velocity step that the tracking's damping turns
        into an impulse of tens of newtons on the object."""
        distance = np.linalg.norm(np.diff(self.centres, axis=0), axis=-1).max(axis=-1)
        return np.maximum(step_time, distance / max_speed)

    def at(
        self,
        k: int,
        fractions: np.ndarray,
        duration: float | None,
        rates: np.ndarray | None = None,
    ) -> TipTargets:
        """The targets at ``fractions`` (T,) of the way from step ``k`` to ``k + 1``,
        moving over ``duration`` s (:meth:`durations`; ``None``: held still, zero
        velocities) with the fraction's rates ``rates`` (T,) per ``duration`` (``None``:
        1, linear); at the last step ``k``: held there."""
        f = np.asarray(fractions, np.float64)[:, None, None]
        rate = 1.0 if rates is None else np.asarray(rates, np.float64)[:, None, None]
        if k >= len(self.centres) - 1:
            a = b = len(self.centres) - 1
            turn, speed = np.zeros_like(self.centres[a]), 0.0
        else:
            a, b, turn = k, k + 1, self.turns[k]
            speed = 0.0 if duration is None else 1.0 / duration
        dc = self.centres[b] - self.centres[a]
        rotations = matrix_of_rotvec(f * turn) @ self.rotations[a]
        normals = (1 - f) * self.normals[a] + f * self.normals[b]
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
        shape = (len(f),) + dc.shape
        return TipTargets(
            centres=self.centres[a] + f * dc,
            velocities=np.broadcast_to(dc * speed * rate, shape),
            quaternions=quaternion_of_matrix(rotations),
            angular_velocities=np.broadcast_to(turn * speed * rate, shape),
            forces=np.broadcast_to(self.forces[a], shape),
            normals=normals,
        )


def ease_in(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(fractions, rates)`` at times ``tau`` (T,) in [0, 1] of a step that starts from
    rest: ``2 tau^2 - tau^3``, from 0 to 1 with rate 0 at the start and 1 (the constant
    speed of the steps after it) at the end."""
    tau = np.asarray(tau, np.float64)
    return 2 * tau**2 - tau**3, 4 * tau - 3 * tau**2


def tip_path(plan: PlanInWorld, tip_radii: np.ndarray, squeeze_scale: float) -> TipPath:
    """The targets of fingertips of radii ``tip_radii`` (n,) m along ``plan``."""
    radii = np.asarray(tip_radii, np.float64)
    centres = plan.points + radii[None, :, None] * plan.normals
    steps, n = centres.shape[:2]
    # Centres and normals in the object frame: x_o = R^T (x - p).
    to_object = np.swapaxes(plan.rotations, 1, 2)
    local_centres = np.einsum("sij,snj->sni", to_object, centres - plan.positions[:, None])
    local_normals = np.einsum("sij,snj->sni", to_object, plan.normals)
    relative = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    rotations = np.empty((steps, n, 3, 3))
    rotations[0] = plan.rotations[0] @ relative
    for k in range(steps - 1):
        for i in range(n):
            if plan.modes[k][i] == "roll":
                mid = local_normals[k, i] + local_normals[k + 1, i]
                mid /= np.linalg.norm(mid)
                dc = local_centres[k + 1, i] - local_centres[k, i]
                turn = matrix_of_rotvec(np.cross(mid, dc) / radii[i])
                relative[i] = turn @ relative[i]
        rotations[k + 1] = plan.rotations[k + 1] @ relative
    along = np.einsum("sni,sni->sn", plan.forces, plan.normals)
    normal_part = along[..., None] * plan.normals
    forces = plan.forces - normal_part + squeeze_scale * normal_part
    turns = rotvec_of_matrix(rotations[1:] @ np.swapaxes(rotations[:-1], -1, -2))
    return TipPath(centres, rotations, forces, plan.normals.copy(), -along, turns)
