"""Force refinement time per step, with and without the friction margin (MODEL.md §4).

Planar: the path of :func:`benchmarks.qp.problems` (the three-arm ellipse moved from its
start to its goal, contacts jittered, every contact rolling, the table's friction), the
feasible ones as one segment through
:func:`reconfig.planar.forces.refine_segment_forces` (ProxSuite with its DAQP second
opinion, one QP object warm-started along the path, as the planner runs it). Spatial:
``SPATIAL_PROBLEMS`` grasps of a 0.3 kg sphere (radius 5 cm) by three contacts near
its equator (jittered, fixed seed) under gravity, through
:func:`reconfig.spatial.forces.refine_spatial_segment` (exact cone by cutting planes):
unrelated steps, the worst case for its warm start (each solve first polishes the last
step's answer). Spatial path: the first of those grasps carried along a turn, as a
plan's segments are (``PATH_STEP_ANGLE`` per step), where the warm start pays.

Each is timed at ``target_margin`` 0 (the minimum-norm forces on the cones' edges: the
refinement before the margin, one QP per step), at the default 0.3, and at 0.99, which
many steps do not allow (they bisect: the worst case; the notes give the margins
reached). Warm: one untimed pass of each
first (compiles the jitted post-checks), then ``repeats`` rounds that time one pass of
every target in turn (so load drifts hit all alike); the median over the rounds of a
pass's wall time divided by its steps. Ratios are against target 0 in the same run.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks import qp
from kernels.modes import ROLL
from reconfig.planar.forces import refine_segment_forces
from reconfig.spatial.forces import refine_spatial_segment

TARGETS = (0.0, 0.3, 0.99)
SPATIAL_PROBLEMS = 100
SPHERE_RADIUS = 0.05  # m
PATH_STEP_ANGLE = 0.005
"""rad per step of the carried sphere (:func:`_spatial_path`): 0.5 rad over its 100
steps, a tenth of the shipped spatial scenes' ``planner.max_step_rotation``."""
SEED = 0


def _planar_segment():
    _, checks = qp.problems()
    rows = [c for c in checks if _feasible(c)]
    G = np.stack([c[0] for c in rows])
    w_ext = np.stack([c[1] for c in rows])
    mu, f_min, f_max = rows[0][2], rows[0][5], rows[0][6]
    n = len(mu)
    modes, slips = np.full((len(rows), n), ROLL), np.ones((len(rows), n))
    return (G, w_ext, mu, modes, slips, f_min, f_max)


def _feasible(check) -> bool:
    G, w_ext, mu, modes, slip, f_min, f_max = check
    one = refine_segment_forces(G[None], w_ext[None], mu, modes[None], slip[None], f_min, f_max)
    return one.solved


def _hat(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _sphere_grasp(frames) -> np.ndarray:
    """(6, 3n) grasp matrix of contacts on the sphere with contact frames ``frames``
    (n of (3, 3), columns x, y and z the outward normal, world axes); moments about
    the centre."""
    blocks = [np.vstack([C, _hat(SPHERE_RADIUS * C[:, 2]) @ C]) for C in frames]
    return np.concatenate(blocks, 1)


def _spatial_segment():
    rng = np.random.default_rng(SEED)
    mass, mu = 0.3, np.full(3, 0.6)
    G_steps = []
    for _ in range(SPATIAL_PROBLEMS):
        azimuth = np.array([0.0, 2.1, 4.2]) + rng.normal(0, 0.15, 3)
        elevation = rng.normal(0, 0.2, 3)
        frames = []
        for a, e in zip(azimuth, elevation, strict=True):
            z = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
            x = np.cross([0.0, 0.0, 1.0], z)
            x /= np.linalg.norm(x)
            frames.append(np.stack([x, np.cross(z, x), z], 1))
        G_steps.append(_sphere_grasp(frames))
    G_steps = np.stack(G_steps)
    w_ext = np.tile([0.0, 0.0, -mass * 9.81, 0.0, 0.0, 0.0], (SPATIAL_PROBLEMS, 1))
    modes, slips = np.full((SPATIAL_PROBLEMS, 3), ROLL), np.zeros((SPATIAL_PROBLEMS, 3, 2))
    return (G_steps, w_ext, mu, modes, slips, 0.1, 50.0)


def _rotation_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _spatial_path():
    """The sphere of :func:`_spatial_segment` carried along a path: its first grasp's
    three contacts fixed on it while it turns about the world x axis by
    ``PATH_STEP_ANGLE`` per step (``SPATIAL_PROBLEMS`` steps), under gravity."""
    G0, w_ext, mu, modes, slips, f_min, f_max = _spatial_segment()
    frames0 = [G0[0][:3, 3 * i : 3 * i + 3] for i in range(3)]  # contact frames C_i
    G_steps = [
        _sphere_grasp([_rotation_x(k * PATH_STEP_ANGLE) @ C for C in frames0])
        for k in range(SPATIAL_PROBLEMS)
    ]
    return (np.stack(G_steps), w_ext, mu, modes, slips, f_min, f_max)


def _time(refine, segment, repeats):
    """Per target: (median seconds per step, the last pass's result)."""
    results = {t: refine(*segment, target_margin=t) for t in TARGETS}  # warm
    times = {t: [] for t in TARGETS}
    for _ in range(repeats):
        for target in TARGETS:
            t0 = time.perf_counter()
            results[target] = refine(*segment, target_margin=target)
            times[target].append((time.perf_counter() - t0) / len(segment[0]))
    return {t: (float(np.median(times[t])), results[t]) for t in TARGETS}


def measure(repeats: int = 5):
    """Rows ``(name, value, unit, notes)``: microseconds per refined step by world and
    target margin, and the ratio to target 0."""
    rows = []
    worlds = (
        ("planar", refine_segment_forces, _planar_segment()),
        ("spatial", refine_spatial_segment, _spatial_segment()),
        ("spatial_path", refine_spatial_segment, _spatial_path()),
    )
    for world, refine, segment in worlds:
        steps = len(segment[0])
        timed = _time(refine, segment, repeats)
        baseline = timed[0.0][0]
        for target in TARGETS:
            seconds, result = timed[target]
            margins = result.margins[[s.solved for s in result.steps]]
            reached = (
                f"margin reached: median {np.median(margins):.3f}, smallest {np.min(margins):.3f}"
                if margins.size
                else "no step solved"
            )
            what = f"{world} refinement, target_margin {target:g}, {steps} steps"
            notes = f"{what}; median of {repeats} warm passes; {reached}"
            rows.append((f"refine.{world}_margin_{target:g}_us", 1e6 * seconds, "us", notes))
            if target > 0:
                rows.append(
                    (
                        f"refine.{world}_margin_{target:g}_ratio",
                        seconds / baseline,
                        "x",
                        f"{what}: time per step over target_margin 0's in the same run",
                    )
                )
    return rows
