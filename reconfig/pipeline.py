"""The whole plan, for any world: A* subgoals, local plans between them, the plan document.

:func:`plan` is the one composer of the planner's stages; what depends on the dimension
comes from the scene's world (:func:`reconfig.world.world_for`). It searches the object's
poses with the world's A* lattice (``reconfig.search``), shortcuts the path and cuts it
into subgoals no longer than one segment of ``steps_per_segment`` steps of at most
``max_step_translation`` and ``max_step_rotation``. It then plans each segment with the
world's annealing local planner from the state the previous one reached: first with
``planner.preferred_holding_contacts`` contacts holding in every step where it asks for
more than ``min_holding_contacts``, then at ``min_holding_contacts``. A segment that
fails so is split in half (up to ``MAX_SPLITS`` times, each half with twice the
iterations). Every attempt after a segment's first (another holding count, a half) runs
the annealer's retry settings (``annealer.retry``). When its smallest piece still
fails, the motion is marked blocked and A* replans from the last reached pose (up to
``planner.max_replans`` times). The reached
steps are joined, their contact forces refined once more under the plan's conventions
(the world's ``join``), and written as a FORMATS.md document.

A failed plan keeps every step it reached and says which segment failed and why.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from reconfig.config import scene as sc
from reconfig.search import GlobalPath
from reconfig.world import world_for

# A failing segment is halved at most this many times before its motion is blocked.
MAX_SPLITS = 2
# Subgoal pieces use this fraction of a segment's step budget: a screw's arc is a little
# longer than its chord, and the plan's steps must stay within the step limits.
STEP_BUDGET = 0.95


class Progress(Protocol):
    """What :func:`plan` reports while it works (all optional to act on)."""

    def search(self, expansions: int) -> None: ...
    def segment(
        self, index: int, total: int, start, target, depth: int, holding: int | None = None
    ) -> None: ...
    def block(self, block: int, blocks: int, best_energy: float) -> None: ...
    def segment_done(self, result) -> None: ...


class SilentProgress:
    """A :class:`Progress` that reports nothing."""

    def search(self, expansions):
        pass

    def segment(self, index, total, start, target, depth, holding=None):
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
    result: Any
    """The world's local-planner result."""
    state: Any = None
    """The full state the attempt started from (pose, contacts, joint angles)."""
    min_holding: int | None = None
    """Contacts every step had to hold (None: the scene's ``min_holding_contacts``)."""
    retry: bool = False
    """Whether it ran the annealer's retry settings (``annealer.retry``)."""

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
    searches: list[GlobalPath]
    timings: dict = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def subgoals_along(scene: sc.Scene, waypoints: np.ndarray) -> np.ndarray:
    """(M, P) subgoals: ``waypoints`` with every straight piece cut into equal parts that
    one segment can cover (``steps_per_segment`` steps within the step limits)."""
    world = world_for(scene)
    p, K = scene.planner, scene.annealer.steps_per_segment
    reach_t = K * p.max_step_translation * STEP_BUDGET
    reach_r = K * p.max_step_rotation * STEP_BUDGET
    out = [np.asarray(waypoints[0], np.float64)]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        translation, rotation = world.motion_size(a, b)
        pieces = max(1, math.ceil(translation / reach_t), math.ceil(rotation / reach_r))
        out += [world.interpolate(a, b, i / pieces) for i in range(1, pieces + 1)]
    return np.stack(out)


def plan(scene: sc.Scene, progress: Progress | None = None) -> PlanResult:
    """Plan ``scene`` from its start to its goal (see the module docstring). Raises
    :class:`~reconfig.errors.ReconfigError` before any work when the scene cannot be
    planned at all (its start is not a valid grasp, or the local planner cannot handle
    its agents)."""
    world = world_for(scene)
    progress = progress or SilentProgress()
    t_total = time.perf_counter()
    world.validate_start(scene)  # a start that is no valid grasp fails before any work
    world.local_planner(scene)  # rejects what the annealer cannot handle, before work
    goal = np.asarray(scene.object.goal, np.float64)
    timings = dict(search_s=0.0, local_s=0.0, compile_s=0.0, forces_s=0.0)
    t0 = time.perf_counter()
    state = world.initial_state(scene)
    timings["placement_s"] = time.perf_counter() - t0
    lattice = world.lattice(scene)

    def search(start, blocked) -> GlobalPath:
        return lattice.search(start, goal, blocked, progress.search)

    def subgoals_of(path, blocked) -> np.ndarray:
        return subgoals_along(scene, lattice.shortcut(path.poses, blocked))

    def local_plan(settings, state, target, min_holding):
        return world.local_planner(scene, settings).plan(
            state, target, on_block=progress.block, min_holding=min_holding
        )

    state, accepted, attempts, searches, all_subgoals, failure = plan_segments(
        scene, state, search, subgoals_of, local_plan, world.interpolate, progress, timings
    )

    t0 = time.perf_counter()
    steps = world.join(scene, accepted)
    timings["forces_s"] = time.perf_counter() - t0
    forces = steps.forces
    if not failure and not forces.solved:
        failure = f"final force refinement: {forces.reason}"
    if not failure and not np.allclose(steps.poses[-1], goal, atol=1e-12):
        failure = "the last segment did not end at the goal"  # a pipeline bug, never silent
    status = "failed" if failure else "solved"
    stats = plan_stats(searches, attempts, accepted, forces, scene.forces.target_margin)
    message = failure or margin_shortfall(stats["friction_margin"])
    timings["total_s"] = time.perf_counter() - t_total
    document = steps.document(
        status=status,
        message=message,
        seed=scene.annealer.seed,
        subgoals=np.asarray(all_subgoals) if all_subgoals else steps.poses[:1],
        stats=stats,
    )
    return PlanResult(status, message, document, attempts, searches, timings)


def plan_segments(scene, state, search, subgoals_of, local_plan, interpolate, progress, timings):
    """The search-and-repair loop of :func:`plan` (module docstring).

    ``search(start, blocked) -> GlobalPath``; ``subgoals_of(path, blocked) -> (M, d)``
    subgoals, the first the path's start; ``local_plan(settings, state, target,
    min_holding)`` runs the local planner (its result has ``admissible``, ``reason``,
    ``end_state`` and ``timings``), each segment at :func:`holding_counts` in turn until
    one is admissible; ``interpolate(a, b, fraction)`` halves a segment. Adds the seconds
    of search, local planning and compilation to ``timings``. Returns ``(state,
    accepted, attempts, searches, subgoals, failure)``: the last reached state, the
    accepted local results in order, every attempt, every search, every subgoal and the
    failure message ("" when the goal was reached)."""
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
    counts = holding_counts(scene.planner)
    while queue and not failure:
        target, depth = queue[0]
        for tried, holding in enumerate(counts):
            progress.segment(
                len(accepted) + 1,
                len(accepted) + len(queue),
                state.pose,
                target,
                depth,
                holding if len(counts) > 1 else None,
            )
            # A retry (another holding count, a half) runs the annealer's retry settings.
            # A halved segment is harder than it looks (it failed once): it gets twice
            # the iterations per halving (a traced budget: nothing recompiles).
            retry = depth > 0 or tried > 0
            settings = dataclasses.replace(
                scene.annealer.for_retry() if retry else scene.annealer,
                seed=_attempt_seed(scene.annealer.seed, attempt_index),
                iterations=scene.annealer.iterations * 2**depth,
            )
            attempt_index += 1
            t0 = time.perf_counter()
            result = local_plan(settings, state, target, holding)
            timings["local_s"] += time.perf_counter() - t0
            timings["compile_s"] += result.timings.get("compile_s", 0.0)
            attempts.append(
                SegmentAttempt(
                    state.pose, target, depth, len(searches) - 1, result, state, holding, retry
                )
            )
            progress.segment_done(result)
            if result.admissible:
                break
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


def holding_counts(planner) -> tuple[int, ...]:
    """The holding counts a segment is tried at, in order: ``planner``'s
    ``preferred_holding_contacts`` first where it asks for more than
    ``min_holding_contacts``, then ``min_holding_contacts``."""
    required = planner.min_holding_contacts
    preferred = planner.preferred_holding_contacts
    return (preferred, required) if preferred > required else (required,)


def _attempt_seed(seed: int, attempt: int) -> int:
    """A distinct, reproducible seed per local-planner attempt."""
    return (seed * 1_000_003 + attempt * 7_919) % 2**32


def _show(pose) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in np.asarray(pose)) + ")"


def _finite(x) -> float | None:
    """JSON has no inf or NaN: None stands for them."""
    x = float(x)
    return x if math.isfinite(x) else None


def margin_stats(forces, target: float) -> dict[str, Any]:
    """The friction margin the refined forces reached (MODEL.md §4): the target, the
    smallest common margin over the solved steps and the steps below the target (0-based)."""
    solved = np.array([s.solved for s in forces.steps], bool)
    margins = np.asarray(forces.margins, np.float64)
    below = np.flatnonzero(solved & (margins < target - 1e-12))
    return {
        "target": float(target),
        "smallest": float(np.min(margins[solved])) if solved.any() else None,
        "steps_below_target": [int(k) for k in below],
    }


def margin_shortfall(margin: dict) -> str:
    """ "" when every step reached the target margin, else a sentence saying where not."""
    below = margin["steps_below_target"]
    if not below:
        return ""
    return (
        f"friction margin below forces.target_margin = {margin['target']:g} at "
        f"{len(below)} step(s) (smallest {margin['smallest']:.3f}, first at step {below[0]}): "
        "the grasp allows no more there"
    )


def plan_stats(searches, attempts, accepted, forces, target_margin: float) -> dict[str, Any]:
    """Deterministic figures of how the plan was made (timings go elsewhere, so the same
    seed gives the same plan file), with the friction margin the forces reached against
    ``target_margin`` (:func:`margin_stats`)."""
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
                "min_holding": a.min_holding,
                "retry": a.retry,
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
        "friction_margin": margin_stats(forces, target_margin),
        "energy_traces": "traces.npz",
    }
