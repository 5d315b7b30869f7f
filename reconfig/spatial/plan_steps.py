"""A spatial plan's steps: the accepted segments joined, their forces refined once more
in the exact cone (each step's motion is the one it starts; the last step is at rest),
ready for the plan document."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from kernels.modes import FIXED
from reconfig.config import scene as sc
from reconfig.spatial import model as sg
from reconfig.spatial.document import plan_document
from reconfig.spatial.local_planner import SpatialLocalPlanner, SpatialPlanResult, SpatialState


@dataclass(frozen=True)
class JoinedRollout:
    """The joined plan's states as :meth:`SpatialLocalPlanner.refine` reads them: contact
    states (fields (S, n, ...)) and joint vectors ``q`` (S, J)."""

    contacts: Any
    q: np.ndarray


@dataclass(frozen=True)
class SpatialPlanSteps:
    """The plan's S steps: object ``poses`` (S, 7), the joined ``rollout``, the relative
    velocity matrix ``X`` (n, S, 2) and ``modes`` (n, S) of the motion from each step (the
    last: fixed, 0) and the refined ``forces``."""

    scene: sc.Scene
    poses: np.ndarray
    rollout: JoinedRollout
    X: np.ndarray
    modes: np.ndarray
    forces: Any

    def document(self, *, status: str, message: str, seed: int, subgoals, stats) -> dict:
        """The FORMATS.md plan document of these steps."""
        return plan_document(
            self.scene,
            poses=self.poses,
            contacts=self.rollout.contacts,
            q=self.rollout.q,
            modes=self.modes.T,
            forces=np.asarray(self.forces.forces),
            status=status,
            message=message,
            seed=seed,
            subgoals=subgoals,
            stats=stats,
        )


def join_segments(scene: sc.Scene, segments: list[SpatialPlanResult]) -> SpatialPlanSteps:
    """Every accepted segment's rollout, each boundary state once, the last step at rest,
    with forces refined over the whole plan. With no segment, the start alone."""
    steps = _joined_states(scene, segments)
    segment = sg.segment(scene, steps["poses"])
    n = len(scene.agents)
    X_at = np.concatenate([steps["X"], np.zeros((n, 1, 2))], axis=1)
    modes_at = np.concatenate([steps["modes"], np.full((n, 1), FIXED)], axis=1)
    forces = SpatialLocalPlanner(scene).refine(segment, steps["rollout"], X_at, modes_at)
    return SpatialPlanSteps(scene, steps["poses"], steps["rollout"], X_at, modes_at, forces)


def _joined_states(scene: sc.Scene, segments: list[SpatialPlanResult]) -> dict:
    if not segments:
        start = SpatialState.initial(scene)
        n = len(scene.agents)
        contacts = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], start.contacts)
        return dict(
            poses=start.pose[None],
            rollout=JoinedRollout(contacts, start.q[None]),
            X=np.zeros((n, 0, 2)),
            modes=np.full((n, 0), FIXED),
        )
    poses, contacts, q, X, modes = [], [], [], [], []
    for j, r in enumerate(segments):
        first = 0 if j == 0 else 1
        poses.append(r.poses[first:])
        contacts.append(
            jax.tree_util.tree_map(lambda x, f=first: np.asarray(x)[f:], r.rollout.contacts)
        )
        q.append(np.asarray(r.rollout.q)[first:])
        X.append(r.X)
        modes.append(r.modes)
    joined = jax.tree_util.tree_map(lambda *x: np.concatenate(x, axis=0), *contacts)
    return dict(
        poses=np.concatenate(poses),
        rollout=JoinedRollout(joined, np.concatenate(q)),
        X=np.concatenate(X, axis=1),
        modes=np.concatenate(modes, axis=1),
    )
