"""A planar plan's steps: the accepted segments joined, their forces refined once more
under the plan file's conventions (each step's external wrench is that of the motion it
starts; the last step is at rest), ready for the plan document."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kernels.modes import FIXED
from reconfig.config import scene as sc
from reconfig.forces.segment_forces import SegmentForces
from reconfig.planar.document import plan_document, plan_external_wrenches
from reconfig.planar.local_planner import LocalPlanner, LocalPlanResult, LocalState


@dataclass(frozen=True)
class PlanarPlanSteps:
    """The plan's N steps: object ``poses`` (N, 3), contact parameters ``u`` (N, n), joint
    angles ``q`` (N, n, 3), the ``modes`` (N, n) and ``advances`` (N, n) of the motion
    from each step (the last: fixed, 0), ``external_wrenches`` (N, 3) and the refined
    ``forces``."""

    scene: sc.Scene
    poses: np.ndarray
    u: np.ndarray
    q: np.ndarray
    modes: np.ndarray
    advances: np.ndarray
    external_wrenches: np.ndarray
    forces: SegmentForces

    def document(self, *, status: str, message: str, seed: int, subgoals, stats) -> dict:
        """The FORMATS.md plan document of these steps."""
        return plan_document(
            self.scene,
            poses=self.poses,
            u=self.u,
            q=self.q,
            modes=self.modes,
            forces=self.forces.forces,
            external_wrenches=self.external_wrenches,
            status=status,
            message=message,
            seed=seed,
            subgoals=subgoals,
            stats=stats,
        )


def join_segments(scene: sc.Scene, segments: list[LocalPlanResult]) -> PlanarPlanSteps:
    """Every accepted segment's rollout, each boundary state once, the last step at rest,
    with forces refined over the whole plan. With no segment, the start alone (a failed
    plan still reports where it stands)."""
    steps = _joined_states(scene, segments)
    w_ext = plan_external_wrenches(steps["poses"], scene)
    forces = LocalPlanner(scene).refine_forces(
        steps["poses"], steps["u"], steps["q"], steps["modes"], steps["advances"], w_ext
    )
    return PlanarPlanSteps(scene=scene, external_wrenches=w_ext, forces=forces, **steps)


def _joined_states(scene: sc.Scene, segments: list[LocalPlanResult]) -> dict:
    if not segments:
        initial = LocalState.initial(scene)
        n = len(scene.agents)
        return dict(
            poses=initial.pose[None],
            u=initial.u[None],
            q=initial.q[None],
            modes=np.full((1, n), FIXED),
            advances=np.zeros((1, n)),
        )
    poses, u, q, modes, advances = [], [], [], [], []
    for j, r in enumerate(segments):
        first = 0 if j == 0 else 1
        poses.append(np.asarray(r.rollout.poses)[first:])
        u.append(np.asarray(r.rollout.contacts.u)[first:])
        q.append(np.asarray(r.rollout.q)[first:])
        modes.append(r.modes.T)
        advances.append(r.X.T)
    n = r.modes.shape[0]
    modes.append(np.full((1, n), FIXED))  # the last step: at rest
    advances.append(np.zeros((1, n)))
    return dict(
        poses=np.concatenate(poses),
        u=np.concatenate(u),
        q=np.concatenate(q),
        modes=np.concatenate(modes).astype(int),
        advances=np.concatenate(advances),
    )
