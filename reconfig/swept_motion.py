"""The dimension-free part of continuous collision checking (MODEL.md §2.5): where, between
two consecutive steps of a motion, the bodies are sampled, and how the clearances at those
samples become one residual per step interval.

Between steps ``k`` and ``k + 1`` the joints move linearly in ``q`` and the object along
its screw (each world's ``swept_collisions`` module interpolates the pose). The interval is
cut into ``n_k`` equal substeps, ``n_k = max(MIN_SUBSTEPS, ceil(max_b D_b / (SWEEP_FRACTION
r_b)))`` over the bodies ``b``, with ``D_b`` an upper bound on how far any point of body
``b`` travels over the interval (m) and ``r_b`` its radius (m); the ``n_k - 1`` interior
fractions ``j / n_k`` are the samples (the steps themselves are the step checks').

Why this is conservative: between two neighbouring samples no point of any body moves
more than ``SWEEP_FRACTION r_b``, so at any instant of the motion every body is within
``SWEEP_FRACTION r_b / 2`` of where it is at the nearest sample, and every signed distance
(1-Lipschitz in the bodies' points) is at least its value there minus ``SWEEP_FRACTION / 2``
times the moving bodies' radii. A link (capsule) or fingertip that passes through a wall,
however thin, has its axis or centre on the wall at some instant, a clearance of at most
``-r``; the nearest sample then shows at most ``-(1 - SWEEP_FRACTION / 2) r = -0.75 r``
(0.5 of a link radius), far below any tolerance.

Arm bound (both worlds): with the joints linear in ``q``, joint ``i`` turns by ``|dq_i|``
about an axis through the origin of the frame before it, and every point beyond it lies
within ``R_i = sum_{j >= i} l_j`` of that origin (``l_j`` the distance between consecutive
frame origins), so no point of the arm travels more than ``sum_i |dq_i| R_i``
(:func:`arm_sweep_bounds`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from reconfig import plan_check_tools as tools
from reconfig.plan_check_tools import PlanSteps, Residual

SWEEP_FRACTION = 0.5
"""Dimensionless: the most any body point moves between two samples, in units of that
body's radius (see the module docstring for why it is conservative)."""
MIN_SUBSTEPS = 2
"""Substeps per step interval at least: its midpoint is always checked."""
SAMPLE_CHUNK = 128
"""Samples per evaluation call of the planners' judgement (the last chunk padded by
repeating its last sample): one compiled shape serves every segment of a scene. The
verifier's chunks are its padded step count instead (:func:`swept_residual`)."""
FAMILIES = (
    "collision: agent-agent",
    "collision: agent-obstacle",
    "collision: agent-object",
    "collision: object-obstacle",
)
"""The step collision checks (``reconfig.plan_check_tools.COLLISION_CHECKS``) evaluated
at the samples, in the order of the swept residual's second axis."""


def arm_sweep_bounds(link_lengths: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """(...) the most any point of an arm travels (m) when its joints move linearly by
    ``dq`` (..., L) rad; ``link_lengths`` (L,) m, the distances between consecutive joint
    frame origins (the last one ends at the fingertip centre)."""
    lengths = np.asarray(link_lengths, np.float64)
    levers = np.cumsum(lengths[::-1])[::-1]  # R_i = sum_{j >= i} l_j
    return np.abs(np.asarray(dq, np.float64)) @ levers


def substep_counts(displacements: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(N - 1,) substeps per interval from each body's travel bound ``displacements``
    (N - 1, B) m and radius ``radii`` (B,) m (module docstring)."""
    displacements = np.asarray(displacements, np.float64)
    radii = np.asarray(radii, np.float64)
    if displacements.size == 0:
        return np.zeros(len(displacements), int)
    if not (np.all(np.isfinite(displacements)) and np.all(radii > 0)):
        raise ValueError(
            "swept collisions need finite body displacements and positive body radii; got "
            f"radii {radii.tolist()}"
        )
    needed = np.max(displacements / (SWEEP_FRACTION * radii[None]), axis=1)
    return np.maximum(MIN_SUBSTEPS, np.ceil(needed)).astype(int)


def interval_counts(
    object_travel: np.ndarray, q, link_lengths, link_radius, tip_radius
) -> np.ndarray:
    """(N - 1,) substeps per interval (:func:`substep_counts`) of a motion whose object
    points travel at most ``object_travel`` (N - 1,) m per interval, with per agent its
    joint angles ``q[i]`` (N, L) rad, ``link_lengths[i]`` (L,) m and its link and tip
    radius (m). Each agent's body radius is the smaller of the two; the object's the
    smallest of the agents' (finer than the object needs: its sampled clearance is then
    within ``SWEEP_FRACTION / 2`` of that radius of the truth)."""
    arms = [
        arm_sweep_bounds(lengths, np.diff(np.asarray(q_i, np.float64), axis=0))
        for lengths, q_i in zip(link_lengths, q, strict=True)
    ]
    radii = np.minimum(np.asarray(link_radius, np.float64), np.asarray(tip_radius, np.float64))
    travel = np.stack([*arms, np.asarray(object_travel, np.float64)], axis=1)
    return substep_counts(travel, np.append(radii, np.min(radii)))


def schedule(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(interval (S,), fraction (S,))``: the interior samples ``j / n_k``, ``0 < j <
    n_k``, of every interval ``k`` with ``counts[k] = n_k`` substeps."""
    counts = np.asarray(counts, int)
    interval = np.repeat(np.arange(len(counts)), np.maximum(counts - 1, 0))
    starts = np.cumsum(np.maximum(counts - 1, 0)) - np.maximum(counts - 1, 0)
    j = np.arange(len(interval)) - np.repeat(starts, np.maximum(counts - 1, 0)) + 1
    return interval, j / counts[interval]


def linear_joints(q: np.ndarray, interval: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """(S, ...) joint angles ``q[k] + t (q[k + 1] - q[k])`` at the samples, from per-step
    ``q`` (N, ...) rad."""
    q = np.asarray(q, np.float64)
    t = np.asarray(fraction, np.float64).reshape(-1, *([1] * (q.ndim - 1)))
    return q[interval] + t * (q[interval + 1] - q[interval])


def chunks(count: int, size: int = SAMPLE_CHUNK) -> Iterator[np.ndarray]:
    """Index arrays of exactly ``size`` into ``count`` samples, the last one padded by
    repeating its last index (nothing for ``count == 0``)."""
    for start in range(0, count, size):
        index = np.arange(start, min(start + size, count))
        yield np.concatenate([index, np.full(size - len(index), index[-1])])


# ------------------------------------------------------------------------ the verifier


@dataclass(frozen=True)
class MotionSamples:
    """The between-step samples of a plan: sample ``s`` lies ``fraction[s]`` of the way
    from step ``interval[s]`` to the next."""

    interval: np.ndarray
    """(S,) the step each sample's motion leaves."""
    fraction: np.ndarray
    """(S,) in (0, 1)."""
    poses: np.ndarray
    """(S, pose) the object's poses along its screw (world)."""
    q: list[np.ndarray]
    """Per agent, (S, L) joint angles, linear in q, rad."""
    joints: np.ndarray | None = None
    """(S, J) a spatial plan's joint vector (every robot's joints), linear, or None."""


def sample_steps(steps: PlanSteps, samples: MotionSamples, index: np.ndarray) -> PlanSteps:
    """The samples ``index`` as a :class:`PlanSteps` for a world's collision checks: their
    poses and joint angles; the contact points, normals and modes of the step each
    motion leaves and zero forces, which the collision checks do not read."""
    k = samples.interval[index]
    return PlanSteps(
        names=steps.names,
        N=len(index),
        poses=samples.poses[index],
        wrenches=steps.wrenches[k],
        points=steps.points[k],
        normals=steps.normals[k],
        forces=np.zeros_like(steps.forces[k]),
        modes=steps.modes[k],
        q=[q_i[index] for q_i in samples.q],
        joints=None if samples.joints is None else samples.joints[index],
    )


_STEP_PREFIX = re.compile(r"^step \d+(?: \(to \d+\))?, ")


def swept_residual(
    steps: PlanSteps,
    samples: MotionSamples,
    collisions_at: Callable[[PlanSteps], Mapping[str, Residual]],
) -> Residual:
    """ "swept collisions": per step interval (N - 1) and collision family
    (:data:`FAMILIES`), the worst residual of that step collision check over the
    interval's samples; ``collisions_at`` is the world's collision checks on a
    :class:`PlanSteps` (those of :func:`sample_steps`). Where: the interval, the fraction
    of the motion, the family and its bodies, e.g. ``"step 3 (to 4) at 0.50 of the
    motion, agent-obstacle: agent 'top', obstacle 0"``."""
    intervals = max(steps.N - 1, 0)
    worst = np.full((intervals, len(FAMILIES)), np.nan)
    places: dict[tuple[int, int], tuple[int, Callable, tuple]] = {}
    # Chunks of the plan's padded step count: the step checks' compiled kernels serve.
    size = steps.N + (-steps.N % tools.STEP_BUCKET)
    for index in chunks(len(samples.interval), size):
        residuals = collisions_at(sample_steps(steps, samples, index))
        for f, family in enumerate(FAMILIES):
            residual = residuals[family]
            values = np.asarray(residual.values, np.float64)
            if values.size == 0:
                continue
            flat = values.reshape(len(index), -1)
            for local in range(len(index)):
                row = flat[local]
                if np.all(np.isnan(row)):
                    continue
                inner = int(np.nanargmax(row))
                k = int(samples.interval[index[local]])
                if not row[inner] <= worst[k, f]:  # also the first (NaN) one
                    worst[k, f] = row[inner]
                    place = np.unravel_index(inner, values.shape[1:])
                    places[(k, f)] = (int(index[local]), residual.where, (local, *place))

    def where(entry) -> str:
        k, f = int(entry[0]), int(entry[1])
        s, family_where, local_index = places[(k, f)]
        bodies = _STEP_PREFIX.sub("", family_where(local_index))
        family = FAMILIES[f].removeprefix("collision: ")
        return (
            f"step {k} (to {k + 1}) at {samples.fraction[s]:.2f} of the motion, {family}: {bodies}"
        )

    return Residual(worst, where)


SWEPT_CHECK = tools.CheckSpec("swept collisions", tools.PENETRATION_TOLERANCE, "m")
"""The check after the step collision checks, in every world: the same residuals and
tolerance between the steps."""
