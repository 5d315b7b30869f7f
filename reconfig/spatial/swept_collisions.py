"""Continuous collision checking of spatial motions (MODEL.md §2.5): the bodies sampled
between consecutive steps and their clearances, for the local planner's judgement and
for ``reconfig verify``.

Between steps ``k`` and ``k + 1`` the joints move linearly in ``q`` and the object along
``kernels.lie.se3.interpolate``: its origin (the COM) on the straight line while it turns
at a constant angular velocity about a fixed axis (the constant twist of
``se3.twist_between``). That is the object motion of the planners' segments (their poses
are its samples), so the checked motion is the planned one; the SE(3) exponential screw
between the same two poses differs from it by at most about ``|dp| |dtheta| / 8``
(0.006 mm for a 5 mm, 0.05 rad step), far inside the sampling allowance. The samples and
their count are ``reconfig.swept_motion``'s, with travel bounds per interval: a robot
body's ``sum_j levers[b, j] |dq_j|`` (``reconfig.spatial.robot_model.SceneRobots.levers``:
its distance from each joint's axis bounded by the joint origins between them), the
object's ``|dp| + |dtheta| rho`` (``rho`` its bounding radius, m). Each body's radius
sets its sampling; the object's is the smallest body radius.

The clearances at a sample are the step checks' own: the planner's
``kernels.spatial.energy.body_distances`` for the judgement, the verifier's collision
checks (``reconfig.spatial.plan_checks``) for ``reconfig verify``, evaluated at the
interpolated configurations, with the same exemption (the fingertip touches the object).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se3
from kernels.spatial import energy as spatial_energy
from kernels.spatial import rollout as spatial_rollout
from reconfig import swept_motion as sm
from reconfig.config import scene as sc
from reconfig.plan_check_tools import PlanSteps
from reconfig.spatial import model as sg
from reconfig.spatial.robot_model import scene_robots

__all__ = [
    "SampleDistances",
    "interval_counts",
    "motion_samples",
    "object_travel",
    "sample_distances",
    "step_distances",
    "swept_violation",
]


def object_travel(poses: np.ndarray, radius: float) -> np.ndarray:
    """(N - 1,) the most any object point travels (m) from each of ``poses`` (N, 7) to
    the next along ``se3.interpolate``: ``|dp| + angle radius``."""
    poses = np.asarray(poses, np.float64)
    quats = poses[:, 3:] / np.linalg.norm(poses[:, 3:], axis=1, keepdims=True)
    dots = np.clip(np.abs(np.sum(quats[:-1] * quats[1:], axis=1)), 0.0, 1.0)
    return np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1) + 2 * np.arccos(dots) * radius


def interval_counts(object_travel_m: np.ndarray, q: np.ndarray, robots) -> np.ndarray:
    """(N - 1,) substeps per interval (``swept_motion.substep_counts``) of a motion whose
    object points travel at most ``object_travel_m`` (N - 1,) m per interval and whose
    joint vector is ``q`` (N, J) (``robots``: the scene's ``SceneRobots``)."""
    dq = np.abs(np.diff(np.asarray(q, np.float64), axis=0))  # (N - 1, J)
    bodies = dq @ robots.levers.T  # (N - 1, B)
    radii = np.asarray(robots.kernel.body_radius, np.float64)
    travel = np.concatenate([bodies, np.asarray(object_travel_m, np.float64)[:, None]], axis=1)
    return sm.substep_counts(travel, np.append(radii, np.min(radii)))


_SCREW_SAMPLES = jax.jit(jax.vmap(se3.interpolate))


def _screw_poses(poses: np.ndarray, interval: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """(S, 7) the object's poses along its motion at the samples."""
    poses = np.asarray(poses, np.float64)
    out = np.empty((len(interval), 7))
    for index in sm.chunks(len(interval)):
        k = interval[index]
        out[index] = np.asarray(
            _SCREW_SAMPLES(
                jnp.asarray(poses[k]), jnp.asarray(poses[k + 1]), jnp.asarray(fraction[index])
            )
        )
    return out


# ------------------------------------------------------------------------ the verifier


def motion_samples(steps: PlanSteps, scene: sc.Scene) -> sm.MotionSamples:
    """The between-step samples of a spatial plan's steps (module docstring); their
    joint vectors in ``joints``."""
    robots = scene_robots(scene)
    counts = interval_counts(
        object_travel(steps.poses, sg.bounding_radius(scene.object.shape)), steps.joints, robots
    )
    interval, fraction = sm.schedule(counts)
    return sm.MotionSamples(
        interval=interval,
        fraction=fraction,
        poses=_screw_poses(steps.poses, interval, fraction),
        q=[sm.linear_joints(q_i, interval, fraction) for q_i in steps.q],
        joints=sm.linear_joints(steps.joints, interval, fraction),
    )


# ------------------------------------------------------------------------ the judgement


@dataclass(frozen=True)
class SampleDistances:
    """The planner's body distances (``spatial_energy.body_distances``, m) at the
    between-step samples of a rolled-out segment (sample ``s`` lies ``fraction[s]`` of
    the way from step ``interval[s]`` to the next)."""

    interval: np.ndarray
    """(S,)"""
    fraction: np.ndarray
    """(S,)"""
    distances: np.ndarray
    """(S, D) every body pair's signed distance, in ``body_distances``' order
    (``SceneRobots.distance_labels``)."""


def _chunk_distances(segment, q, interval, fraction):
    T = jax.vmap(se3.interpolate)(segment.poses[interval], segment.poses[interval + 1], fraction)
    qs = q[interval] + fraction[:, None] * (q[interval + 1] - q[interval])
    return jax.vmap(lambda Tk, qk: spatial_energy.body_distances(segment, Tk, qk))(T, qs)


_CHUNK_DISTANCES = jax.jit(_chunk_distances)


def sample_distances(
    segment: spatial_rollout.SpatialSegment, q, scene: sc.Scene
) -> SampleDistances:
    """The body distances at the between-step samples of the motion through
    ``segment.poses`` (K+1, 7) and joint vectors ``q`` (K+1, J) (a rollout's),
    evaluated in chunks of ``swept_motion.SAMPLE_CHUNK`` samples (one compilation per
    scene shape)."""
    poses = np.asarray(segment.poses, np.float64)
    q = np.asarray(q, np.float64)
    counts = interval_counts(
        object_travel(poses, float(np.max(np.linalg.norm(segment.object_points, axis=1)))),
        q,
        scene_robots(scene),
    )
    interval, fraction = sm.schedule(counts)
    return SampleDistances(interval, fraction, _distances_at(segment, q, interval, fraction))


def _distances_at(segment, q, interval, fraction) -> np.ndarray:
    """(S, D) body distances at the samples ``fraction`` (S,) of the way from step
    ``interval`` (S,) to the next, in chunks of ``swept_motion.SAMPLE_CHUNK`` (one
    executable per scene shape); (0, 0) for no sample."""
    q_steps = jnp.asarray(q, jnp.float64)
    parts = [
        np.asarray(
            _CHUNK_DISTANCES(segment, q_steps, jnp.asarray(interval[i]), jnp.asarray(fraction[i]))
        )
        for i in sm.chunks(len(interval))
    ]
    return np.concatenate(parts)[: len(interval)] if parts else np.zeros((0, 0))


def step_distances(segment: spatial_rollout.SpatialSegment, q) -> np.ndarray:
    """(K+1, D) the planner's body distances (m, ``body_distances``' order) at the steps
    of a rolled-out segment (``q`` (K+1, J)), through the between-step samples'
    executable: step ``k`` as fraction 0 of interval ``k``, the last step as fraction 1
    of the last interval. One compilation serves the judgement's steps and its swept
    check."""
    index = np.arange(np.shape(q)[0])
    interval = np.minimum(index, len(index) - 2)
    fraction = (index == len(index) - 1).astype(np.float64)
    return _distances_at(segment, q, interval, fraction)


def swept_violation(
    segment: spatial_rollout.SpatialSegment, q, scene: sc.Scene, tolerance: float
) -> str:
    """The closest approach below ``segment.clearance`` (by more than ``tolerance``, m)
    between the steps of a rolled-out segment (``q`` (K+1, J)), as the judgement's
    reason, or "" when there is none (:func:`sample_distances`)."""
    q = np.asarray(q, np.float64)
    d = sample_distances(segment, q, scene)
    if d.distances.size == 0:
        return ""
    flat = np.where(np.isnan(d.distances), -np.inf, d.distances)  # NaN: a violation
    s, body = divmod(int(np.argmin(flat)), flat.shape[1])
    worst, clearance = float(flat[s, body]), float(segment.clearance)
    if not worst < clearance - tolerance:
        return ""
    labels = scene_robots(scene).distance_labels(spatial_energy.object_obstacle_count(segment))
    k, t = int(d.interval[s]), float(d.fraction[s])
    return (
        f"between steps {k} and {k + 1} (at {t:.2f} of the motion): {labels[body]} are "
        f"{worst:.3g} m apart, below planner.clearance = {clearance:g} m"
    )
