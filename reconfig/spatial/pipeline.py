"""The whole spatial pipeline: A* subgoals, spatial local plans, the plan document.

The same procedure as the planar :func:`reconfig.pipeline.plan_scene` (and its result
types): A* over spatial poses (``reconfig.spatial.lattice``) with a validity test
of the object against obstacles and a cheap reach test of every arm, shortcut and cut
into subgoals one segment of ``steps_per_segment`` steps can cover within
``max_step_translation`` and ``max_step_rotation``; each segment planned by the spatial
annealer from the state the previous one reached; a failing segment halved up to
``MAX_SPLITS`` times, then blocked and A* replans (``planner.max_replans``). The reached
steps are joined, their forces refined once more in the exact cone (the last step at
rest) and written as a FORMATS.md document with spatial poses, 6-vector wrenches and
world 3-vector forces.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se3
from kernels.planar.contact import FIXED
from kernels.spatial.energy import object_clearance
from reconfig.config import scene as sc
from reconfig.pipeline import STEP_BUDGET, PlanResult, Progress, _Silent, _stats, plan_segments
from reconfig.spatial import lattice as sgp
from reconfig.spatial import model as sg
from reconfig.spatial.document import spatial_plan_document
from reconfig.spatial.grasp_check import validate_spatial_grasp
from reconfig.spatial.local_planner import SpatialLocalPlanner, SpatialPlanResult, SpatialState

POINT_STEP = 0.005  # m: how far any object point moves between A* validity samples


def reach_radius(agent) -> float:
    """m: an upper bound of the distance from an arm's base to its fingertip centre."""
    return float(sum(math.hypot(a, d) for a, _, d, _ in agent.dh))


def pose_validity(scene: sc.Scene):
    """``valid(poses (N, 7)) -> (N,) bool``: the object clears every obstacle by
    ``planner.clearance`` and every arm's base is within its reach (plus the object's
    radius and the tip's) of the object's centre."""
    obstacles = sg.obstacles(scene)
    points = jnp.asarray(sg.object_points(scene.object.shape))
    bases = jnp.asarray([a.base[:3] for a in scene.agents])
    reach = jnp.asarray(
        [
            reach_radius(a) + a.tip_radius + sg.bounding_radius(scene.object.shape)
            for a in scene.agents
        ]
    )
    clearance = scene.planner.clearance

    @jax.jit
    def valid(poses):
        clear = jax.vmap(lambda T: object_clearance(obstacles, points, T))(poses)
        centres = poses[:, :3]
        near = jnp.linalg.norm(centres[:, None] - bases[None], axis=2) <= reach[None]
        return (clear >= clearance) & jnp.all(near, axis=1)

    return lambda poses: np.asarray(valid(jnp.asarray(poses, jnp.float64)))


def subgoals_along(scene: sc.Scene, waypoints: np.ndarray) -> np.ndarray:
    """(M, 7) subgoals: every straight piece of ``waypoints`` cut into equal parts one
    segment can cover."""
    p, K = scene.planner, scene.annealer.steps_per_segment
    reach_t = K * p.max_step_translation * STEP_BUDGET
    reach_r = K * p.max_step_rotation * STEP_BUDGET
    out = [np.asarray(waypoints[0], np.float64)]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        angle = float(se3.rotation_angle(jnp.asarray(a[3:]), jnp.asarray(b[3:])))
        pieces = max(
            1, math.ceil(np.linalg.norm(b[:3] - a[:3]) / reach_t), math.ceil(angle / reach_r)
        )
        out += [_interpolate(a, b, i / pieces) for i in range(1, pieces + 1)]
    return np.stack(out)


def _interpolate(a, b, fraction) -> np.ndarray:
    return np.asarray(se3.interpolate(jnp.asarray(a), jnp.asarray(b), fraction), np.float64)


def plan_spatial_scene(scene: sc.Scene, progress: Progress | None = None) -> PlanResult:
    """Plan a spatial ``scene`` from its start to its goal (module docstring). Raises
    :class:`~reconfig.errors.SceneError` before any work when the start is not a valid
    grasp (``reconfig check``'s problems)."""
    progress = progress or _Silent()
    t_total = time.perf_counter()
    validate_spatial_grasp(scene)  # a start that is no valid grasp fails before any work
    goal = np.asarray(scene.object.goal, np.float64)
    timings = dict(search_s=0.0, local_s=0.0, compile_s=0.0, forces_s=0.0)
    t0 = time.perf_counter()
    state = SpatialState.initial(scene)
    timings["placement_s"] = time.perf_counter() - t0
    valid = pose_validity(scene)
    radius = sg.bounding_radius(scene.object.shape)

    def search(start, blocked):
        return sgp.search(
            start, goal, valid, scene.planner, radius, POINT_STEP, blocked, progress.search
        )

    def subgoals_of(path, blocked):
        waypoints = sgp.shortcut(path.poses, valid, scene.planner, radius, POINT_STEP, blocked)
        return subgoals_along(scene, waypoints)

    def local_plan(settings, state, target):
        return SpatialLocalPlanner(scene, settings).plan(state, target, on_block=progress.block)

    state, accepted, attempts, searches, all_subgoals, failure = plan_segments(
        scene, state, search, subgoals_of, local_plan, _interpolate, progress, timings
    )

    t0 = time.perf_counter()
    steps = _join(scene, accepted)
    planner = SpatialLocalPlanner(scene)
    segment = sg.segment(scene, steps["poses"])
    # Per step the motion to the next one; the plan's last step is at rest.
    n = len(scene.agents)
    X_at = np.concatenate([steps["X"], np.zeros((n, 1, 2))], axis=1)
    modes_at = np.concatenate([steps["modes"], np.full((n, 1), FIXED)], axis=1)
    forces = planner.refine(segment, steps["rollout"], X_at, modes_at)
    timings["forces_s"] = time.perf_counter() - t0
    if not failure and not forces.solved:
        failure = f"final force refinement: {forces.reason}"
    if not failure and not np.allclose(steps["poses"][-1], goal, atol=1e-12):
        failure = "the last segment did not end at the goal"
    status = "failed" if failure else "solved"
    timings["total_s"] = time.perf_counter() - t_total
    document = spatial_plan_document(
        scene,
        poses=steps["poses"],
        contacts=steps["rollout"].contacts,
        q=steps["rollout"].q,
        modes=modes_at.T,
        forces=np.asarray(forces.forces),
        status=status,
        message=failure,
        seed=scene.annealer.seed,
        subgoals=np.asarray(all_subgoals) if all_subgoals else steps["poses"][:1],
        stats=_stats(searches, attempts, accepted, forces),
    )
    return PlanResult(status, failure, document, attempts, searches, timings)


def _join(scene: sc.Scene, segments: list[SpatialPlanResult]) -> dict:
    """The plan's states: every accepted segment's rollout, each boundary state once; the
    last step at rest. With no segment, the start alone."""
    if not segments:
        start = SpatialState.initial(scene)
        n = len(scene.agents)
        contacts = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], start.contacts)
        rollout = _Rollout(contacts, start.q[None])
        return dict(
            poses=start.pose[None],
            rollout=rollout,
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
    X = np.concatenate(X, axis=1)
    modes = np.concatenate(modes, axis=1)
    joined = jax.tree_util.tree_map(lambda *x: np.concatenate(x, axis=0), *contacts)
    return dict(
        poses=np.concatenate(poses),
        rollout=_Rollout(joined, np.concatenate(q)),
        X=X,
        modes=modes,
    )


@dataclasses.dataclass(frozen=True)
class _Rollout:
    """The joined plan's states (what :meth:`SpatialLocalPlanner.refine` reads)."""

    contacts: object
    q: np.ndarray
