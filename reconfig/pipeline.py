"""The whole planar pipeline: A* subgoals, local plans between them, the plan document.

:func:`plan_scene` searches the object's poses with A* (``reconfig.planar.lattice``),
shortcuts the path and cuts it into subgoals no longer than one segment of
``steps_per_segment`` steps of at most ``max_step_translation`` and
``max_step_rotation``. It then plans each segment with the annealing local planner from
the state the previous one reached. A segment that fails is split in half (up to
``MAX_SPLITS`` times, each half with twice the iterations); when its smallest piece
still fails, the motion is marked
blocked and A* replans from the last reached pose (up to ``planner.max_replans``
times). The reached steps are joined, their contact forces refined once more under the
plan's conventions (``reconfig.planar.document``), and written as a FORMATS.md document.

A failed plan keeps every step it reached and says which segment failed and why.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Protocol

import jax.numpy as jnp
import numpy as np

from kernels.lie import se2
from kernels.planar import contact as planar_contact
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.planar import lattice as global_planner
from reconfig.planar.document import plan_document, plan_external_wrenches
from reconfig.planar.grasp_check import validate_grasp
from reconfig.planar.local_planner import LocalPlanner, LocalPlanResult, LocalState

# A failing segment is halved at most this many times before its motion is blocked.
MAX_SPLITS = 2
# Subgoal pieces use this fraction of a segment's step budget: a screw's arc is a little
# longer than its chord, and the plan's steps must stay within the step limits.
STEP_BUDGET = 0.95


class Progress(Protocol):
    """What :func:`plan_scene` reports while it works (all optional to act on)."""

    def search(self, expansions: int) -> None: ...
    def segment(self, index: int, total: int, start, target, depth: int) -> None: ...
    def block(self, block: int, blocks: int, best_energy: float) -> None: ...
    def segment_done(self, result: LocalPlanResult) -> None: ...


class _Silent:
    def search(self, expansions):
        pass

    def segment(self, index, total, start, target, depth):
        pass

    def block(self, block, blocks, best_energy):
        pass

    def segment_done(self, result):
        pass


@dataclass(frozen=True)
class SegmentAttempt:
    """One local-planner run between two poses."""

    start: np.ndarray
    target: np.ndarray
    depth: int
    """0 for a subgoal segment; +1 per halving."""
    replan: int
    """Which global path it belongs to (0: the first)."""
    result: LocalPlanResult
    state: LocalState | None = None
    """The full state the attempt started from (pose, contacts, joint angles)."""

    @property
    def accepted(self) -> bool:
        return self.result.admissible


@dataclass
class PlanResult:
    """Everything ``reconfig plan`` writes: the plan document and what made it."""

    status: str
    """"solved" or "failed"."""
    message: str
    document: dict
    attempts: list[SegmentAttempt]
    searches: list[global_planner.GlobalPath]
    timings: dict = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def subgoals_along(scene: sc.Scene, waypoints: np.ndarray) -> np.ndarray:
    """(M, 3) subgoals: ``waypoints`` with every straight piece cut into equal parts that
    one segment can cover (``steps_per_segment`` steps within the step limits)."""
    p, K = scene.planner, scene.annealer.steps_per_segment
    reach_t = K * p.max_step_translation * STEP_BUDGET
    reach_r = K * p.max_step_rotation * STEP_BUDGET
    out = [np.asarray(waypoints[0], np.float64)]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        pieces = max(
            1,
            math.ceil(np.linalg.norm(b[:2] - a[:2]) / reach_t),
            math.ceil(abs(b[2] - a[2]) / reach_r),
        )
        out += [_interpolate(a, b, i / pieces) for i in range(1, pieces + 1)]
    return np.stack(out)


def _interpolate(a, b, fraction) -> np.ndarray:
    return np.asarray(se2.interpolate(jnp.asarray(a), jnp.asarray(b), fraction), np.float64)


def plan_scene(scene: sc.Scene, progress: Progress | None = None) -> PlanResult:
    """Plan ``scene`` from its start to its goal (see the module docstring). Raises
    :class:`ReconfigError` before any work when the scene cannot be planned at all (not
    planar, or its start is not a valid grasp)."""
    if scene.dimension != 2:
        raise ReconfigError("reconfig plan handles planar scenes (dimension = 2) only")
    progress = progress or _Silent()
    t_total = time.perf_counter()
    validate_grasp(scene)
    planner = LocalPlanner(scene)  # rejects what the annealer cannot handle, before work
    goal = np.asarray(scene.object.goal, np.float64)
    state = LocalState.initial(scene)
    timings = dict(search_s=0.0, local_s=0.0, compile_s=0.0, forces_s=0.0)

    def search(start, blocked) -> global_planner.GlobalPath:
        return global_planner.search(
            scene, start=start, goal=goal, blocked=blocked, progress=progress.search
        )

    def subgoals_of(path, blocked) -> np.ndarray:
        return subgoals_along(scene, global_planner.shortcut(scene, path.poses, blocked))

    def local_plan(settings, state, target):
        return LocalPlanner(scene, settings).plan(state, target, on_block=progress.block)

    state, accepted, attempts, searches, all_subgoals, failure = plan_segments(
        scene, state, search, subgoals_of, local_plan, _interpolate, progress, timings
    )

    t0 = time.perf_counter()
    steps = _join(scene, state, accepted)
    w_ext = plan_external_wrenches(steps["poses"], scene)
    forces = planner.refine_forces(
        steps["poses"], steps["u"], steps["q"], steps["modes"], steps["advances"], w_ext
    )
    timings["forces_s"] = time.perf_counter() - t0
    if not failure and not forces.solved:
        failure = f"final force refinement: {forces.reason}"
    if not failure and not np.allclose(steps["poses"][-1], goal, atol=1e-12):
        failure = "the last segment did not end at the goal"  # a pipeline bug, never silent
    status = "failed" if failure else "solved"
    timings["total_s"] = time.perf_counter() - t_total
    document = plan_document(
        scene,
        poses=steps["poses"],
        u=steps["u"],
        q=steps["q"],
        modes=steps["modes"],
        forces=forces.forces,
        external_wrenches=w_ext,
        status=status,
        message=failure,
        seed=scene.annealer.seed,
        subgoals=np.asarray(all_subgoals) if all_subgoals else steps["poses"][:1],
        stats=_stats(searches, attempts, accepted, forces),
    )
    return PlanResult(status, failure, document, attempts, searches, timings)


def plan_segments(scene, state, search, subgoals_of, local_plan, interpolate, progress, timings):
    """The search-and-repair loop shared by planar and spatial plans (module docstring).

    ``search(start, blocked) -> GlobalPath``; ``subgoals_of(path, blocked) -> (M, d)``
    subgoals, the first the path's start; ``local_plan(settings, state, target)`` runs
    the local planner (its result has ``admissible``, ``reason``, ``end_state`` and
    ``timings``); ``interpolate(a, b, fraction)`` halves a segment. Adds the seconds of
    search, local planning and compilation to ``timings``. Returns ``(state, accepted,
    attempts, searches, subgoals, failure)``: the last reached state, the accepted local
    results in order, every attempt, every search, every subgoal and the failure message
    ("" when the goal was reached)."""
    searches: list = []
    attempts: list[SegmentAttempt] = []
    accepted: list = []
    blocked: list[tuple[np.ndarray, np.ndarray]] = []
    all_subgoals: list[np.ndarray] = []
    failure = ""

    def searched(start):
        t0 = time.perf_counter()
        path = search(start, blocked)
        timings["search_s"] += time.perf_counter() - t0
        searches.append(path)
        return path

    path = searched(state.pose)
    queue: deque[tuple[np.ndarray, int]] = deque()
    if path.found:
        subgoals = subgoals_of(path, blocked)
        all_subgoals += list(subgoals)
        queue.extend((g, 0) for g in subgoals[1:])
    else:
        failure = f"global planner: {path.reason}"

    attempt_index = 0
    while queue and not failure:
        target, depth = queue[0]
        progress.segment(len(accepted) + 1, len(accepted) + len(queue), state.pose, target, depth)
        # A halved segment is harder than it looks (it failed once): it gets twice the
        # iterations per halving (a traced budget: nothing recompiles).
        settings = dataclasses.replace(
            scene.annealer,
            seed=_attempt_seed(scene.annealer.seed, attempt_index),
            iterations=scene.annealer.iterations * 2**depth,
        )
        attempt_index += 1
        t0 = time.perf_counter()
        result = local_plan(settings, state, target)
        timings["local_s"] += time.perf_counter() - t0
        timings["compile_s"] += result.timings.get("compile_s", 0.0)
        attempts.append(SegmentAttempt(state.pose, target, depth, len(searches) - 1, result, state))
        progress.segment_done(result)
        if result.admissible:
            queue.popleft()
            accepted.append(result)
            state = result.end_state
            continue
        if depth < MAX_SPLITS:
            queue.appendleft((interpolate(state.pose, target, 0.5), depth + 1))
            continue
        where = f"segment {len(accepted) + 1} (from {_show(state.pose)} to {_show(target)})"
        if len(searches) - 1 >= scene.planner.max_replans:
            failure = (
                f"{where}: the local planner failed after {MAX_SPLITS} halvings and "
                f"{len(searches) - 1} replans: {result.reason}"
            )
            break
        blocked.append((state.pose.copy(), np.asarray(target, np.float64)))
        path = searched(state.pose)
        if not path.found:
            failure = f"{where}: local planner: {result.reason}; replanning: {path.reason}"
            break
        subgoals = subgoals_of(path, blocked)
        all_subgoals += list(subgoals[1:])
        queue = deque((g, 0) for g in subgoals[1:])
    return state, accepted, attempts, searches, all_subgoals, failure


def _attempt_seed(seed: int, attempt: int) -> int:
    """A distinct, reproducible seed per local-planner attempt."""
    return (seed * 1_000_003 + attempt * 7_919) % 2**32


def _show(pose) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in np.asarray(pose)) + ")"


def _join(scene: sc.Scene, start: LocalState, segments: list[LocalPlanResult]) -> dict:
    """The plan's states: every accepted segment's rollout, each boundary state once.
    With no segment, the start alone (a failed plan still reports where it stands)."""
    if not segments:
        initial = LocalState.initial(scene)
        n = len(scene.agents)
        return dict(
            poses=initial.pose[None],
            u=initial.u[None],
            q=initial.q[None],
            modes=np.full((1, n), planar_contact.FIXED),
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
    modes.append(np.full((1, n), planar_contact.FIXED))  # the last step: at rest
    advances.append(np.zeros((1, n)))
    return dict(
        poses=np.concatenate(poses),
        u=np.concatenate(u),
        q=np.concatenate(q),
        modes=np.concatenate(modes).astype(int),
        advances=np.concatenate(advances),
    )


def _finite(x) -> float | None:
    """JSON has no inf or NaN: None stands for them."""
    x = float(x)
    return x if math.isfinite(x) else None


def _stats(searches, attempts, accepted, forces) -> dict[str, Any]:
    """Deterministic figures of how the plan was made (timings go elsewhere, so the same
    seed gives the same plan file)."""
    return {
        "astar_expansions": int(sum(p.expansions for p in searches)),
        "astar_searches": len(searches),
        "replans": len(searches) - 1,
        "segments": len(accepted),
        "attempts": [
            {
                "start": [float(x) for x in a.start],
                "target": [float(x) for x in a.target],
                "depth": a.depth,
                "replan": a.replan,
                "status": a.result.status,
                "reason": a.result.reason,
                "energy": _finite(a.result.energy),
                "iterations": int(a.result.traces.shape[0]),
                "nonfinite_proposals": a.result.nonfinite_proposals,
            }
            for a in attempts
        ],
        "nonfinite_proposals": int(sum(a.result.nonfinite_proposals for a in attempts)),
        "force_status": forces.status,
        "energy_traces": "traces.npz",
    }
