"""``reconfig verify PLAN``: re-check every constraint of a plan from the plan and its scene.

A plan file (FORMATS.md) with its scene must be enough to re-check MODEL.md §2 without
the planner. This module is the dimension-free part: the report (:class:`VerifyReport`
of :class:`ConstraintCheck`), the runner (:func:`verify_file`, :func:`verify_plan`,
:func:`format_report`), the checks every world shares (:func:`scene_identity`,
:func:`start_goal_residuals`) and :func:`named_checks`, which turns a world's named
residuals into report entries. The scene's world (``reconfig.world.world_for``) computes
the rest in its ``plan_checks`` (``reconfig.planar.plan_checks``,
``reconfig.spatial.plan_checks``, whose docstrings list their checks), from the scene
loader, the geometric kernels and NumPy, never from planner internals.

Every check runs over every step and every contact and reports its worst residual and
where it occurs. Equality checks report ``|error|``; inequality checks report the signed
excess over their limit (negative: the margin left, the tightest one); step sizes report
the size itself against the limit. A check passes when ``worst <= tolerance``.

Checks here, each with its residual and tolerance constant (``reconfig.plan_check_tools``):

- scene identity: mismatches of scene sha256, name, dimension, agents in order, joint
  counts (0).
- start pose: ``steps[0].object_pose`` vs the scene's start by the world's pose error,
  m or rad (POSE_TOLERANCE); start contacts: step-0 points vs the object points of the
  agents' scene ``contact`` parameters at the start pose, m (START_CONTACT_TOLERANCE).
- goal pose: a solved plan's last pose vs the goal (POSE_TOLERANCE).

A plan whose contacts do not list the scene's agents in order (or of another dimension)
is reported by "scene identity", and every check that needs the agents as not checked
(``worst = inf``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reconfig.config import loading
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.io.plan_file import PlanError, plan_problems, read_plan
from reconfig.plan_check_tools import (
    CheckSpec,
    PlanSteps,
    Residual,
    agent_where,
    resolve_tolerance,
)
from reconfig.world import world_for

__all__ = [
    "ConstraintCheck",
    "VerifyReport",
    "format_report",
    "named_checks",
    "not_checked",
    "scene_for_plan",
    "scene_identity",
    "scene_path_for_plan",
    "start_goal_residuals",
    "verify_file",
    "verify_plan",
]


# ------------------------------------------------------------------------ results


@dataclass(frozen=True)
class ConstraintCheck:
    """One constraint's worst residual over the plan."""

    name: str
    worst: float
    """The worst residual over all steps and agents (0.0 if nothing to check; inf if it
    could not be checked); its meaning per check is in the module docstrings."""
    tolerance: float
    unit: str
    where: str
    """Where the worst residual occurs, e.g. ``"step 12, agent 'left'"`` ("" when nothing
    to check)."""

    @property
    def ok(self) -> bool:
        return bool(self.worst <= self.tolerance)


@dataclass(frozen=True)
class VerifyReport:
    """Every check of one plan against its scene."""

    plan_path: str
    scene_path: str
    status: str
    """The plan's own status ("solved" or "failed")."""
    steps: int
    checks: tuple[ConstraintCheck, ...]
    message: str = ""
    """The plan's message (why a failed plan stopped)."""

    @property
    def ok(self) -> bool:
        """Every check within tolerance (a failed plan can still be consistent)."""
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> tuple[ConstraintCheck, ...]:
        return tuple(c for c in self.checks if not c.ok)

    def check(self, name: str) -> ConstraintCheck:
        """The check called ``name``."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"no check {name!r}; checks: {', '.join(c.name for c in self.checks)}")


# ------------------------------------------------------------------------ entry points


def scene_path_for_plan(
    plan_path: str | os.PathLike[str], plan: dict, scene_path: str | os.PathLike[str] | None
) -> Path:
    """``scene_path`` if given, else the scene the plan's ``scene_file`` names (relative
    to the plan's folder); :class:`ReconfigError` when there is none."""
    plan_path = Path(plan_path)
    if scene_path is not None:
        return Path(scene_path)
    named = plan.get("scene_file")
    if not named:
        raise ReconfigError(
            f"plan {str(plan_path)!r} names no scene file (no 'scene_file' key); "
            "give the scene explicitly (--scene SCENE)"
        )
    path = Path(named)
    if not path.is_absolute():
        path = plan_path.parent / path
    if not path.is_file():
        raise ReconfigError(
            f"plan {str(plan_path)!r} names the scene file {named!r}, but "
            f"{str(path)!r} does not exist; give the scene explicitly (--scene SCENE)"
        )
    return path


def scene_for_plan(plan_path, plan: dict, scene_path=None) -> sc.Scene:
    """The scene of a plan (see :func:`scene_path_for_plan`), loaded and validated."""
    return loading.load_scene(scene_path_for_plan(plan_path, plan, scene_path))


def verify_file(
    plan_path: str | os.PathLike[str], scene_path: str | os.PathLike[str] | None = None
) -> VerifyReport:
    """Verify the plan file ``plan_path`` against ``scene_path``, or, without one, the
    scene its ``scene_file`` names (relative to the plan's folder)."""
    plan = read_plan(plan_path)
    path = scene_path_for_plan(plan_path, plan, scene_path)
    scene = loading.load_scene(path)
    return verify_plan(plan, scene, plan_path=str(plan_path), scene_path=str(path))


def verify_plan(
    plan: dict, scene: sc.Scene, plan_path: str = "", scene_path: str | None = None
) -> VerifyReport:
    """Check ``plan`` (a FORMATS.md plan document) against ``scene``: "scene identity",
    then the checks of the scene's world. Raises :class:`~reconfig.io.plan_file.PlanError`
    when ``plan`` does not follow FORMATS.md at all (a constraint violation is a failed
    check, never an error)."""
    from reconfig.world import world_for

    problems = plan_problems(plan)
    if problems:
        raise PlanError(problems, plan_path or None)
    if scene_path is None:
        scene_path = scene.source or ""
    identity, reason = scene_identity(plan, scene)
    checks = [identity, *world_for(scene).plan_checks(plan, scene, reason=reason)]
    return VerifyReport(
        plan_path=str(plan_path),
        scene_path=str(scene_path),
        status=plan["status"],
        steps=len(plan["steps"]),
        checks=tuple(checks),
        message=plan.get("message", ""),
    )


def format_report(report: VerifyReport) -> str:
    """A table (constraint, worst residual, tolerance, unit, where, ok/FAIL) and a summary."""
    rows = [("constraint", "worst", "tolerance", "unit", "where", "")]
    for c in report.checks:
        rows.append(
            (
                c.name,
                _number(c.worst),
                _number(c.tolerance),
                c.unit,
                c.where or "-",
                "ok" if c.ok else "FAIL",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(5)]
    lines = [
        f"plan {report.plan_path or '(in memory)'} (scene {report.scene_path or '(in memory)'}): "
        f"status {report.status}, {report.steps} steps"
    ]
    for row in rows:
        name, worst, tolerance, unit, where, verdict = row
        lines.append(
            f"  {name:<{widths[0]}}  {worst:>{widths[1]}}  {tolerance:>{widths[2]}}  "
            f"{unit:<{widths[3]}}  {where:<{widths[4]}}  {verdict}".rstrip()
        )
    total = len(report.checks)
    failures = report.failures
    if failures:
        names = ", ".join(c.name for c in failures)
        summary = f"FAIL: {len(failures)} of {total} checks exceed their tolerance ({names})"
    else:
        summary = f"OK: all {total} checks within tolerance"
    if report.status != "solved":
        why = f": {report.message}" if report.message else ""
        summary += f"; the plan's status is {report.status!r}{why}"
    lines.append(summary)
    return "\n".join(lines)


def _number(x: float) -> str:
    if x == 0:
        return "0"
    if math.isinf(x) or math.isnan(x):
        return str(x)
    return f"{x:.3g}"


# ------------------------------------------------------------------------ named checks


def named_checks(
    specs: Sequence[CheckSpec], scene: sc.Scene, residuals: Mapping[str, Residual]
) -> list[ConstraintCheck]:
    """One check per spec, in their order: the worst entry of its residuals (NaN: not
    applicable; none, or all NaN: 0.0 with no place) and where it is."""
    out = []
    for spec in specs:
        tolerance = resolve_tolerance(spec.tolerance, scene)
        residual = residuals[spec.name]
        values = np.asarray(residual.values, np.float64)
        if values.size == 0 or np.all(np.isnan(values)):
            out.append(ConstraintCheck(spec.name, 0.0, tolerance, spec.unit, ""))
            continue
        index = np.unravel_index(int(np.nanargmax(values)), values.shape)
        out.append(
            ConstraintCheck(
                spec.name, float(values[index]), tolerance, spec.unit, residual.where(index)
            )
        )
    return out


def not_checked(specs: Sequence[CheckSpec], scene: sc.Scene, reason: str) -> list[ConstraintCheck]:
    """Every spec reported as not checked (``worst = inf``) for ``reason``."""
    return [
        ConstraintCheck(
            spec.name,
            math.inf,
            resolve_tolerance(spec.tolerance, scene),
            spec.unit,
            f"not checked: {reason}",
        )
        for spec in specs
    ]


# ------------------------------------------------------------------------ shared checks


def scene_identity(plan: dict, scene: sc.Scene) -> tuple[ConstraintCheck, str]:
    """The "scene identity" check, and why the agents cannot be checked ("" if they can)."""
    mismatches: list[str] = []
    if not scene.sha256:
        mismatches.append("scene_sha256: the scene was not read from a file (no hash)")
    elif plan["scene_sha256"] != scene.sha256:
        mismatches.append(
            f"scene_sha256 {plan['scene_sha256'][:12]}... is not the scene file's "
            f"{scene.sha256[:12]}..."
        )
    if plan["scene"] != scene.name:
        mismatches.append(f"scene {plan['scene']!r} is not the scene's name {scene.name!r}")
    reason = ""
    if plan["dimension"] != scene.dimension:
        mismatches.append(f"dimension {plan['dimension']} is not the scene's {scene.dimension}")
        reason = "the plan's dimension is not the scene's"
    names = [a.name for a in scene.agents]
    in_order = True
    for k, step in enumerate(plan["steps"]):
        listed = [c["agent"] for c in step["contacts"]]
        if listed != names:
            mismatches.append(
                f"steps[{k}].contacts list agents {listed}, not the scene's {names} in order"
            )
            reason = reason or "the contacts do not list the scene's agents in order"
            in_order = False
    if in_order and not reason:
        joints = world_for(scene).joint_mismatches(plan, scene)
        mismatches += joints
        if joints:
            reason = "joint angles do not match the agents' joints"
    where = mismatches[0] if mismatches else ""
    if len(mismatches) > 1:
        where += f" (and {len(mismatches) - 1} more)"
    return ConstraintCheck(
        "scene identity", float(len(mismatches)), 0.0, "mismatches", where
    ), reason


def start_goal_residuals(
    plan: dict,
    scene: sc.Scene,
    steps: PlanSteps,
    pose_error: Callable[[np.ndarray, np.ndarray], float],
    start_points: np.ndarray,
) -> dict[str, Residual]:
    """ "start pose" (``pose_error(steps[0] pose, scene start)``, the world's m | rad
    error), "start contacts" (``|step-0 point - start_points|``, ``start_points`` (n, d)
    the world points of the agents' scene ``contact`` at the start pose, m) and "goal
    pose" (a solved plan's last pose against the goal; not applicable otherwise)."""
    last = steps.N - 1
    if plan["status"] == "solved":
        goal = np.array([pose_error(steps.poses[-1], scene.object.goal)])
    else:
        goal = np.full(1, np.nan)
    return {
        "start pose": Residual(
            np.array([pose_error(steps.poses[0], scene.object.start)]), lambda _: "step 0"
        ),
        "start contacts": Residual(
            np.linalg.norm(steps.points[0] - start_points, axis=1)[None],
            agent_where(steps.names, motion=False),
        ),
        "goal pose": Residual(goal, lambda _: f"step {last}"),
    }
