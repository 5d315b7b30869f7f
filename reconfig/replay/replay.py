"""Drive a plan's fingertips in MuJoCo and measure the object against the plan.

The replay settles at the start grasp for ``settings.settle_time`` s (targets at step 0,
squeezed), then moves every target from each step to the next (tip_motion) over
``settings.step_time`` s, or longer where a fingertip would move faster than
``settings.max_tip_speed`` (:meth:`TipPath.durations`; the first motion easing in from
rest), and measures at the instant the targets reach each step:

- the object's position error ``|p - p_plan|`` (m) and rotation error, the geodesic
  angle of ``R_plan^T R`` (rad);
- per contact: whether the fingertip touches the object, MuJoCo's normal force (N), the
  tangential offset of the touching point from the planned contact point, both in the
  object frame (m), and the slip: how far that offset moved over the motion into the
  step, reported where the plan says that motion is fixed or rolling (NaN elsewhere);
- dropped: no fingertip touches the object, or the errors exceed the settings' drop
  bounds; the replay stops there (later steps are not measured: NaN).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from reconfig.config import scene as sc
from reconfig.replay.fingertip_control import FingertipController
from reconfig.replay.mjcf_model import ReplayModel, plan_in_world, replay_model
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.replay.scene_parts import PlanInWorld
from reconfig.replay.tip_motion import TipPath, ease_in, tip_path

HOLDING_MODES = ("fixed", "roll")


@dataclass(frozen=True)
class ReplayResult:
    """What the replay measured at each of the plan's S steps (n contacts)."""

    position_error: np.ndarray  # (S,) m, NaN after a drop
    rotation_error: np.ndarray  # (S,) rad
    in_contact: np.ndarray  # (S, n) bool
    normal_force: np.ndarray  # (S, n) N measured by MuJoCo (0 without contact)
    planned_normal_force: np.ndarray  # (S, n) N from the plan, times the squeeze
    contact_offset: np.ndarray  # (S, n) m tangential, object frame; NaN without contact
    slip: np.ndarray  # (S, n) m over the motion into the step, holding modes only
    positions: np.ndarray  # (S, 3) m, the replayed object positions
    rotations: np.ndarray  # (S, 3, 3)
    plan: PlanInWorld
    dropped: bool
    dropped_at: int | None
    drop_reason: str
    mu: tuple[float, ...]
    description: str
    simulated_time: float  # s
    wall_time: float  # s


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n, 3) vectors ``v`` (n, 3) turned by quaternions ``q`` (n, 4) wxyz (unit)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """rad: the geodesic angle between rotations ``a`` and ``b`` (3, 3)."""
    cosine = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cosine, -1.0, 1.0)))


class _Replay:
    def __init__(self, rm: ReplayModel, settings: ReplaySettings, path: TipPath):
        self.rm, self.settings, self.path = rm, settings, path
        self.data = mujoco.MjData(rm.model)
        mujoco.mj_forward(rm.model, self.data)
        self.n = len(rm.tip_bodies)
        self.force = np.zeros(6)
        self.controller = FingertipController(settings)
        qpos, qvel = np.array(rm.tip_qpos)[:, None], np.array(rm.tip_qvel)[:, None]
        self.position_index, self.quaternion_index = qpos + np.arange(3), qpos + 3 + np.arange(4)
        self.velocity_index, self.spin_index = qvel + np.arange(3), qvel + 3 + np.arange(3)
        self.bodies = np.array(rm.tip_bodies)

    def run(
        self,
        k: int,
        fractions: np.ndarray,
        duration: float | None,
        rates: np.ndarray | None = None,
    ) -> None:
        """Step once per fraction of the motion from step ``k`` to ``k + 1``, which lasts
        ``duration`` s (``None``: the targets held still there; ``rates``: the fractions'
        rates, as in :meth:`TipPath.at`)."""
        t = self.path.at(k, fractions, duration, rates)
        d, model = self.data, self.rm.model
        for j in range(len(fractions)):
            q = d.qpos[self.quaternion_index]
            d.xfrc_applied[self.bodies] = self.controller.wrenches(
                t.centres[j], t.velocities[j], t.quaternions[j], t.angular_velocities[j],
                t.forces[j], t.normals[j], d.qpos[self.position_index], q,
                d.qvel[self.velocity_index], rotate(q, d.qvel[self.spin_index]),
            )  # fmt: skip
            mujoco.mj_step(model, d)

    def contacts(self):
        """Per fingertip: (touching point world (3,) or None, normal force N)."""
        points = [None] * self.n
        forces = np.zeros(self.n)
        index = {g: i for i, g in enumerate(self.rm.tip_geoms)}
        for c in range(self.data.ncon):
            contact = self.data.contact[c]
            pair = {int(contact.geom1), int(contact.geom2)}
            if self.rm.object_geom not in pair:
                continue
            other = (pair - {self.rm.object_geom}).pop() if len(pair) == 2 else None
            if other not in index:
                continue
            i = index[other]
            mujoco.mj_contactForce(self.rm.model, self.data, c, self.force)
            forces[i] += self.force[0]
            points[i] = np.array(contact.pos)
        return points, forces


def replay_plan(plan: dict, scene: sc.Scene, settings: ReplaySettings) -> ReplayResult:
    """Replay ``plan`` (a FORMATS.md document of ``scene``) in MuJoCo."""
    began = time.perf_counter()
    world_plan = plan_in_world(plan, scene, settings)
    radii = np.array([a.tip_radius for a in scene.agents], np.float64)
    path = tip_path(world_plan, radii, settings.squeeze_scale)
    start = np.asarray(plan["steps"][0]["object_pose"], np.float64)
    rm = replay_model(scene, settings, start, path.centres[0], path.rotations[0])
    run = _Replay(rm, settings, path)
    steps, n = path.centres.shape[:2]
    nan = np.full(steps, np.nan)
    position_error, rotation_error = nan.copy(), nan.copy()
    in_contact = np.zeros((steps, n), bool)
    normal_force = np.zeros((steps, n))
    offset = np.full((steps, n), np.nan)
    local_offset = np.full((steps, n, 3), np.nan)
    slip = np.full((steps, n), np.nan)
    positions = np.full((steps, 3), np.nan)
    rotations = np.full((steps, 3, 3), np.nan)
    planned_local = np.einsum(
        "sji,snj->sni", world_plan.rotations, world_plan.points - world_plan.positions[:, None]
    )
    planned_normals = np.einsum("sji,snj->sni", world_plan.rotations, world_plan.normals)
    dropped, dropped_at, reason = False, None, ""
    durations = path.durations(settings.step_time, settings.max_tip_speed)
    run.run(0, np.zeros(int(round(settings.settle_time / settings.timestep))), None)
    for k in range(steps):
        if k >= 1:
            ticks = max(1, int(round(durations[k - 1] / settings.timestep)))
            tau = np.arange(1, ticks + 1) / ticks
            fractions, rates = ease_in(tau) if k == 1 else (tau, None)
            run.run(k - 1, fractions, durations[k - 1], rates)
        data = run.data
        p = np.array(data.xpos[rm.object_body])
        R = np.array(data.xmat[rm.object_body]).reshape(3, 3)
        positions[k], rotations[k] = p, R
        position_error[k] = np.linalg.norm(p - world_plan.positions[k])
        rotation_error[k] = rotation_angle(world_plan.rotations[k], R)
        points, normal_force[k] = run.contacts()
        for i, point in enumerate(points):
            if point is None:
                continue
            in_contact[k, i] = True
            d = R.T @ (point - p) - planned_local[k, i]
            normal = planned_normals[k, i]
            local_offset[k, i] = d - (d @ normal) * normal
            offset[k, i] = np.linalg.norm(local_offset[k, i])
            if k > 0 and world_plan.modes[k - 1][i] in HOLDING_MODES:
                slip[k, i] = np.linalg.norm(local_offset[k, i] - local_offset[k - 1, i])
        if not in_contact[k].any():
            reason = "no fingertip touches the object"
        elif position_error[k] > settings.drop_position_error:
            reason = (
                f"position error {position_error[k]:.3g} m over the drop bound "
                f"{settings.drop_position_error:g} m"
            )
        elif rotation_error[k] > settings.drop_rotation_error:
            reason = (
                f"rotation error {rotation_error[k]:.3g} rad over the drop bound "
                f"{settings.drop_rotation_error:g} rad"
            )
        if reason:
            dropped, dropped_at = True, k
            break
    simulated = float(run.data.time)
    return ReplayResult(
        position_error=position_error,
        rotation_error=rotation_error,
        in_contact=in_contact,
        normal_force=normal_force,
        planned_normal_force=path.planned_normal_forces * settings.squeeze_scale,
        contact_offset=offset,
        slip=slip,
        positions=positions,
        rotations=rotations,
        plan=world_plan,
        dropped=dropped,
        dropped_at=dropped_at,
        drop_reason=reason,
        mu=rm.mu,
        description=rm.description,
        simulated_time=simulated,
        wall_time=time.perf_counter() - began,
    )
