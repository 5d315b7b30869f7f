"""Continuous collision checking of planar motions (MODEL.md §2.5): the bodies sampled
between consecutive steps and their clearances, for the local planner's judgement and
for ``reconfig verify``.

Between steps ``k`` and ``k + 1`` the joints move linearly in ``q`` and the object along
its planar screw (``kernels.lie.se2.interpolate``, the constant world twist, with the
step's rotation wrapped to (-pi, pi] as the verifier's "step rotation" measures it). The
samples and their count per interval are ``reconfig.swept_motion``'s (no body point moves
more than ``SWEEP_FRACTION`` of its radius between samples). Travel bounds per interval:
an arm's ``sum_i |dq_i| R_i`` (``swept_motion.arm_sweep_bounds`` with the link lengths);
the object's ``arc + |dtheta| rho``, the arc its origin travels about the screw's pole
plus its bounding radius ``rho`` (m) times the rotation. The body radii are each agent's
smaller of ``link_radius`` and ``tip_radius``, and for the object the smallest of those
over the agents (finer than the object needs: its sampled clearance is then within
``SWEEP_FRACTION / 2`` of the smallest body radius of the truth).

The clearances at a sample are the step checks' own: the planner's
``kernels.planar.rollout.step_residuals`` for the judgement, the verifier's collision
checks (``reconfig.planar.plan_checks``) for ``reconfig verify``, evaluated at the
interpolated configurations, with the same exemption (the fingertip touches the object).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se2
from kernels.planar import rollout as planar_rollout
from kernels.planar import shapes as planar_shapes
from reconfig import swept_motion as sm
from reconfig.config import scene as sc
from reconfig.plan_check_tools import PlanSteps
from reconfig.planar import model as geometry

__all__ = [
    "SampleClearances",
    "bounding_radius",
    "motion_samples",
    "object_travel",
    "sample_clearances",
    "swept_violation",
]


def bounding_radius(shape: planar_shapes.Shape) -> float:
    """m: the largest distance of a point of the kernel ``shape`` from its origin."""
    if isinstance(shape, planar_shapes.Disc):
        return float(shape.radius)
    if isinstance(shape, planar_shapes.Ellipse):
        return float(max(shape.a, shape.b))
    if isinstance(shape, planar_shapes.RoundedPolygon):
        return float(np.max(np.linalg.norm(np.asarray(shape.centres), axis=1)) + shape.radius)
    raise TypeError(f"unknown shape type {type(shape).__name__}")


def _wrapped_ends(poses: np.ndarray) -> np.ndarray:
    """(N - 1, 3) each step's next pose with its rotation the wrapped step rotation."""
    ends = np.array(poses[1:], np.float64)
    ends[:, 2] = poses[:-1, 2] + np.asarray(se2.wrap_angle(jnp.asarray(np.diff(poses[:, 2]))))
    return ends


def object_travel(poses: np.ndarray, radius: float) -> np.ndarray:
    """(N - 1,) the most any object point travels (m) along the screw from each of
    ``poses`` (N, 3) to the next: the origin's arc ``|dp| (|dtheta| / 2) / sin(|dtheta| /
    2)`` plus ``|dtheta| radius``."""
    poses = np.asarray(poses, np.float64)
    dtheta = np.abs(_wrapped_ends(poses)[:, 2] - poses[:-1, 2])
    chord = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
    half = 0.5 * dtheta
    arc = chord * np.where(half > 1e-9, half / np.where(half > 1e-9, np.sin(half), 1.0), 1.0)
    return arc + dtheta * radius


def _counts(poses, q, lengths, link_radius, tip_radius, shape) -> np.ndarray:
    """(N - 1,) substeps per interval (``swept_motion.interval_counts``)."""
    travel = object_travel(poses, bounding_radius(shape))
    return sm.interval_counts(travel, q, lengths, link_radius, tip_radius)


def _sample_poses(starts, ends, interval, fraction):
    """(S, 3) the poses ``fraction`` of the way along the screws ``starts[interval]`` to
    ``ends[interval]``."""
    return jax.vmap(se2.interpolate)(starts[interval], ends[interval], fraction)


_screw_samples = jax.vmap(se2.interpolate)


def _screw_poses(poses: np.ndarray, interval: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """(S, 3) the object's poses along the screw at the samples."""
    poses = np.asarray(poses, np.float64)
    starts, ends = poses[:-1], _wrapped_ends(poses)
    out = np.empty((len(interval), 3))
    for index in sm.chunks(len(interval)):
        k = interval[index]
        out[index] = geometry.evaluate(
            _screw_samples,
            jnp.asarray(starts[k]),
            jnp.asarray(ends[k]),
            jnp.asarray(fraction[index]),
        )
    return out


# ------------------------------------------------------------------------ the verifier


def motion_samples(steps: PlanSteps, scene: sc.Scene) -> sm.MotionSamples:
    """The between-step samples of a planar plan's steps (module docstring)."""
    counts = _counts(
        steps.poses,
        steps.q,
        [np.asarray(a.links, np.float64) for a in scene.agents],
        [a.link_radius for a in scene.agents],
        [a.tip_radius for a in scene.agents],
        geometry.object_shape(scene.object.shape),
    )
    interval, fraction = sm.schedule(counts)
    return sm.MotionSamples(
        interval=interval,
        fraction=fraction,
        poses=_screw_poses(steps.poses, interval, fraction),
        q=[sm.linear_joints(q_i, interval, fraction) for q_i in steps.q],
    )


# ------------------------------------------------------------------------ the judgement


@dataclass(frozen=True)
class SampleClearances:
    """The planner's step clearances (``planar_rollout.step_residuals``, m) at the
    between-step samples of a rolled-out segment (sample ``s`` lies ``fraction[s]`` of the
    way from step ``interval[s]`` to the next)."""

    interval: np.ndarray
    """(S,)"""
    fraction: np.ndarray
    """(S,)"""
    to_object: np.ndarray
    """(S, n) each agent's links to the object (the fingertip excluded)."""
    to_obstacles: np.ndarray
    """(S, n) each agent's links and fingertip to the nearest obstacle (inf: none)."""
    agents: np.ndarray
    """(S, n, n) between two agents' links and fingertips (inf on the diagonal)."""
    object_obstacle: np.ndarray
    """(S,) the object to the nearest obstacle (inf: none)."""


def _chunk_clearances(segment, starts, ends, q, interval, fraction):
    T = _sample_poses(starts, ends, interval, fraction)
    t = fraction[:, None, None]
    qs = q[interval] + t * (q[interval + 1] - q[interval])
    _, to_object, to_obstacles, agents, object_obstacle = jax.vmap(
        lambda Tk, qk: planar_rollout.step_residuals(segment, Tk, qk)
    )(T, qs)
    return to_object, to_obstacles, agents, object_obstacle


def sample_clearances(segment: planar_rollout.Segment, poses, q) -> SampleClearances:
    """The step clearances at the between-step samples of the motion through object
    ``poses`` (K+1, 3) and joint angles ``q`` (K+1, n, L) rad (a rollout's), the object
    on ``segment``'s shape among its obstacles, evaluated in chunks of
    ``swept_motion.SAMPLE_CHUNK`` samples (one compilation per scene shape)."""
    poses = np.asarray(poses, np.float64)
    q = np.asarray(q, np.float64)
    arms = segment.arms
    counts = _counts(
        poses,
        list(np.swapaxes(q, 0, 1)),
        list(np.asarray(arms.links, np.float64)),
        np.asarray(arms.link_radius),
        np.asarray(arms.tip_radius),
        segment.shape,
    )
    interval, fraction = sm.schedule(counts)
    starts, ends, q_steps = (jnp.asarray(x) for x in (poses[:-1], _wrapped_ends(poses), q))
    parts = [
        geometry.evaluate(
            _chunk_clearances,
            segment,
            starts,
            ends,
            q_steps,
            jnp.asarray(interval[index]),
            jnp.asarray(fraction[index]),
        )
        for index in sm.chunks(len(interval))
    ]
    S, n = len(interval), q.shape[1]
    empty = (np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, n, n)), np.zeros(0))
    values = [np.concatenate(v)[:S] for v in zip(*parts, strict=True)] if parts else empty
    return SampleClearances(interval, fraction, *values)


def swept_violation(segment: planar_rollout.Segment, poses, q, names, tolerance: float) -> str:
    """The worst collision between the steps of a rolled-out segment (poses (K+1, 3), q
    (K+1, n, L)), as the judgement's reason, or "" when every clearance at the samples
    (:func:`sample_clearances`) is above ``-tolerance`` m; ``names`` the agents'."""
    c = sample_clearances(segment, poses, q)
    n = len(names)
    candidates = [
        (c.to_object, lambda b: f"agent {names[b]!r} penetrates the object"),
        (c.to_obstacles, lambda b: f"agent {names[b]!r} passes through an obstacle"),
        (c.agents, lambda b: f"agents {names[b // n]!r} and {names[b % n]!r} overlap"),
        (c.object_obstacle, lambda b: "the object passes through an obstacle"),
    ]
    worst, text = np.inf, ""
    for values, what in candidates:
        flat = np.asarray(values, np.float64).reshape(len(c.interval), -1)
        if flat.size == 0:
            continue
        flat = np.where(np.isnan(flat), -np.inf, flat)  # NaN: a violation
        s, body = divmod(int(np.argmin(flat)), flat.shape[1])
        if flat[s, body] < worst:
            k, t = int(c.interval[s]), float(c.fraction[s])
            worst = float(flat[s, body])
            text = f"between steps {k} and {k + 1} (at {t:.2f} of the motion): {what(body)}"
    if not -worst > tolerance:
        return ""
    return f"{text} (clearance {worst:.2e} m)"
