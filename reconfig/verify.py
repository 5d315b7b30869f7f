"""``reconfig verify PLAN``: re-check every constraint of a plan from the plan and its scene.

A plan file (FORMATS.md) with its scene must be enough to re-check MODEL.md §2 without
the planner. This module recomputes everything from those two alone: the scene through
the scene loader and the geometric kernels of ``kernels/`` (shapes, arm kinematics,
collision distances), never from planner internals (``reconfig.planar.local_planner``,
``reconfig.planar.document``). The external wrench and the equilibrium residual are
computed here with plain NumPy.

Every check runs over every step and every contact and reports its worst residual and
where it occurs. Equality checks report ``|error|``; inequality checks report the signed
excess over their limit (negative: the margin left, the tightest one); step sizes report
the size itself against the limit. A check passes when ``worst <= tolerance``.

Checks, each with its residual (worst over steps and agents) and tolerance constant:

- scene identity: mismatches of scene sha256, name, dimension, agents in order, joint
  counts (0).
- start pose: ``steps[0].object_pose`` vs the scene's start, angle mod 2 pi, m or rad
  (POSE_TOLERANCE); start contacts: step-0 points vs the boundary points of the agents'
  scene ``contact`` parameters, m (START_CONTACT_TOLERANCE).
- goal pose: a solved plan's last pose vs the goal, angle mod 2 pi (POSE_TOLERANCE).
- step translation, step rotation: the object's displacement (m) and wrapped rotation
  (rad) per step, against ``planner.max_step_translation`` and ``max_step_rotation``
  times ``1 + STEP_RELATIVE_TOLERANCE``; joint step: joint angle change per step, rad
  against ``planner.max_joint_step`` (an IK branch flip is a jump, not a motion).
- contact on object: ``|signed distance|`` of the point from the boundary at the step's
  pose, m (ON_OBJECT_TOLERANCE); contact normal: ``|normal - the object's outward unit
  normal there|`` (NORMAL_TOLERANCE).
- fingertip on contact: forward kinematics' fingertip centre vs ``point + tip_radius
  normal``, m (REACH_TOLERANCE; with a disc fingertip this also makes the normals
  opposite).
- fixed kinematics: ``max(|ds_o|, |dphi_rel|)``, m or rad; rolling kinematics:
  ``|ds_o + tip_radius dalpha_f|`` (equal arc lengths, MODEL.md §3.1), m; sliding
  kinematics: ``|dphi_rel|`` (no relative rotation), rad (all KINEMATICS_TOLERANCE).
- last step at rest: last-step contacts whose mode is not "fixed" (0).
- external wrench: ``|plan's external_wrench - recomputed|``, N or N m
  (WRENCH_TOLERANCE); equilibrium: ``|sum f + F_ext|`` (N) and ``|sum (p - com) x f +
  tau_ext|`` (N m) with the recomputed wrench (EQUILIBRIUM_TOLERANCE).
- normal force: excess of ``-f_n`` outside ``[forces.min_normal_force,
  max_normal_force]`` (so ``f_n < 0``: pushing), N; friction (roll/fixed): ``|f_t| + mu
  f_n`` (<= 0 inside the cone), N; friction (slide): ``| |f_t| + mu f_n |`` (on the cone
  boundary), N; slip direction: sliding contacts that move, ``-f_t sign(ds_o)`` (< 0 when
  the force on the object points along the agent's slip, MODEL.md §2.4), N (all
  FORCE_TOLERANCE).
- joint limits: excess of ``q`` over ``joint_limits``, rad (JOINT_LIMIT_TOLERANCE);
  torque limits: with ``forces.torque_limits``, ``|J^T f| - max_torque`` for the agents
  that have one, N m (TORQUE_TOLERANCE).
- collisions, the planner's rules (``kernels.planar.rollout.step_residuals``), minus the
  clearance, m (PENETRATION_TOLERANCE): agent-agent (links and fingertip discs of two
  agents), agent-obstacle (every link and the fingertip), agent-object (the links, the
  last one shortened by the tip radius, ``planar_arm.clearance_segments``; the fingertip
  touches by design), object-obstacle.

Conventions checked (``reconfig.io.plan_file``): a step's contact ``mode`` and its
``external_wrench`` belong to the motion from that step to the next, so the contact
kinematics of step ``k`` compare steps ``k`` and ``k + 1``; the last step is at rest
(gravity only, every mode "fixed"). Contact kinematics use, per contact, the arc length
``s_o`` of the contact point on the object (object frame; its boundary parameter is
recovered from the point), the fingertip orientation ``phi = base theta + sum(q)``,
``phi_rel = phi - object theta`` and the contact point's angle on the fingertip disc
``alpha_f = angle(-normal) - phi``; differences of angles are wrapped to (-pi, pi] and
those of ``s_o`` to half a perimeter. Friction uses the plan's normal ``n``, tangent
``t = (-n_y, n_x)``, ``f_n = f . n``, ``f_t = f . t``.

A plan whose contacts do not list the scene's agents in order (or another dimension) is
reported by "scene identity", and every check that needs the agents as not checked
(``worst = inf``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from kernels.planar import arm as planar_arm
from kernels.planar import collision as planar_collision
from kernels.planar import shapes as planar_shapes
from kernels.planar.contact import STANDARD_GRAVITY
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.io.plan_file import PlanError, plan_problems, read_plan
from reconfig.planar import model as geometry

__all__ = [
    "ConstraintCheck",
    "VerifyReport",
    "format_report",
    "verify_file",
    "verify_plan",
]

# ------------------------------------------------------------------------ tolerances

POSE_TOLERANCE = 1e-9
"""m and rad: steps[0] against the scene's start; a solved plan's last step against its
goal (the angle compared modulo 2 pi)."""
START_CONTACT_TOLERANCE = 1e-6
"""m: a step-0 contact point against the boundary point of the agent's scene ``contact``."""
STEP_RELATIVE_TOLERANCE = 1e-6
"""Dimensionless: relative slack on ``planner.max_step_translation`` and
``planner.max_step_rotation``."""
ON_OBJECT_TOLERANCE = 1e-6
"""m: |signed distance| of a contact point from the object's boundary."""
NORMAL_TOLERANCE = 1e-6
"""Dimensionless: |plan normal - the object's outward unit normal at the point|."""
REACH_TOLERANCE = 1e-4
"""m: the fingertip centre (forward kinematics of ``q``) against ``point + tip_radius
normal``; the planner's reach tolerance (``reconfig.planar.local_planner.REACH_TOLERANCE``)."""
KINEMATICS_TOLERANCE = 1e-6
"""m (arc lengths) and rad (relative rotation): contact kinematics per mode."""
WRENCH_TOLERANCE = 1e-9
"""N and N m: the plan's external wrench against the one recomputed from the scene."""
EQUILIBRIUM_TOLERANCE = 1e-6
"""N (force balance) and N m (moment balance about the COM)."""
FORCE_TOLERANCE = 1e-6
"""N: friction law per mode, slip direction and normal-force bounds."""
JOINT_LIMIT_TOLERANCE = 1e-6
"""rad: excess of a joint angle over its limits."""
TORQUE_TOLERANCE = 1e-6
"""N m: excess of a joint torque over the agent's ``max_torque``."""
PENETRATION_TOLERANCE = 1e-6
"""m: overlap between two bodies (the planner's ``PENETRATION_TOLERANCE``)."""

AT_REST = 1e-30
"""N^2 m^2: below this ``f_max^2 |v|^2 + m_max^2 omega^2`` (the twist being one step's
displacement and rotation) the object is at rest and the support friction zero; the same
threshold as ``kernels.planar.contact.support_friction_wrench``."""
PARAMETER_GRID = 1024
"""Samples of the boundary parameter that seed the closest-point search."""
PARAMETER_NEWTON_STEPS = 10
"""Gauss-Newton steps of the closest-point search (quadratic on the boundary)."""

STEP_BUCKET = 16
"""Per-step arrays are padded to a multiple of this many steps before the jitted kernels
(one compilation serves plans of similar lengths)."""

TWO_PI = 2.0 * math.pi


# ------------------------------------------------------------------------ results


@dataclass(frozen=True)
class ConstraintCheck:
    """One constraint's worst residual over the plan."""

    name: str
    worst: float
    """The worst residual over all steps and agents (0.0 if nothing to check; inf if it
    could not be checked); its meaning per check is in the module docstring."""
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
    return sc.load_scene(scene_path_for_plan(plan_path, plan, scene_path))


def verify_file(
    plan_path: str | os.PathLike[str], scene_path: str | os.PathLike[str] | None = None
) -> VerifyReport:
    """Verify the plan file ``plan_path`` against ``scene_path``, or, without one, the
    scene its ``scene_file`` names (relative to the plan's folder)."""
    plan = read_plan(plan_path)
    path = scene_path_for_plan(plan_path, plan, scene_path)
    scene = sc.load_scene(path)
    return verify_plan(plan, scene, plan_path=str(plan_path), scene_path=str(path))


def verify_plan(
    plan: dict, scene: sc.Scene, plan_path: str = "", scene_path: str | None = None
) -> VerifyReport:
    """Check ``plan`` (a FORMATS.md plan document) against ``scene``; see the module
    docstring. Raises :class:`~reconfig.io.plan_file.PlanError` when ``plan`` does not follow
    FORMATS.md at all (a constraint violation is a failed check, never an error)."""
    problems = plan_problems(plan)
    if problems:
        raise PlanError(problems, plan_path or None)
    if plan["dimension"] == 3 and scene.dimension == 3:
        from reconfig.spatial.plan_checks import verify_spatial_plan

        return verify_spatial_plan(plan, scene, plan_path, scene_path)
    if scene_path is None:
        scene_path = scene.source or ""
    steps = plan["steps"]
    identity, reason = _identity(plan, scene)
    checks = [identity]
    if reason:
        checks += [
            ConstraintCheck(
                name, math.inf, _tolerance(tolerance, scene), unit, f"not checked: {reason}"
            )
            for name, tolerance, unit in _AGENT_CHECKS
        ]
    else:
        checks += _Checker(plan, scene).checks()
    return VerifyReport(
        plan_path=str(plan_path),
        scene_path=str(scene_path),
        status=plan["status"],
        steps=len(steps),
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


# ------------------------------------------------------------------------ scene identity

# The checks after "scene identity", with their tolerance and unit (order of the report).
_AGENT_CHECKS = (
    ("start pose", POSE_TOLERANCE, "m | rad"),
    ("start contacts", START_CONTACT_TOLERANCE, "m"),
    ("goal pose", POSE_TOLERANCE, "m | rad"),
    ("step translation", "planner.max_step_translation", "m"),
    ("step rotation", "planner.max_step_rotation", "rad"),
    ("joint step", "planner.max_joint_step", "rad"),
    ("contact on object", ON_OBJECT_TOLERANCE, "m"),
    ("contact normal", NORMAL_TOLERANCE, "1"),
    ("fingertip on contact", REACH_TOLERANCE, "m"),
    ("fixed kinematics", KINEMATICS_TOLERANCE, "m | rad"),
    ("rolling kinematics", KINEMATICS_TOLERANCE, "m"),
    ("sliding kinematics", KINEMATICS_TOLERANCE, "rad"),
    ("last step at rest", 0.0, "contacts"),
    ("external wrench", WRENCH_TOLERANCE, "N | N m"),
    ("equilibrium", EQUILIBRIUM_TOLERANCE, "N | N m"),
    ("normal force", FORCE_TOLERANCE, "N"),
    ("friction (roll/fixed)", FORCE_TOLERANCE, "N"),
    ("friction (slide)", FORCE_TOLERANCE, "N"),
    ("slip direction", FORCE_TOLERANCE, "N"),
    ("joint limits", JOINT_LIMIT_TOLERANCE, "rad"),
    ("torque limits", TORQUE_TOLERANCE, "N m"),
    ("collision: agent-agent", PENETRATION_TOLERANCE, "m"),
    ("collision: agent-obstacle", PENETRATION_TOLERANCE, "m"),
    ("collision: agent-object", PENETRATION_TOLERANCE, "m"),
    ("collision: object-obstacle", PENETRATION_TOLERANCE, "m"),
)


_SPECS = {name: (tolerance, unit) for name, tolerance, unit in _AGENT_CHECKS}


def _tolerance(tolerance: float | str, scene: sc.Scene) -> float:
    """A tolerance of :data:`_AGENT_CHECKS`: a number, or a planner setting's name."""
    if isinstance(tolerance, str):
        value = getattr(scene.planner, tolerance.removeprefix("planner."))
        return value * (1 + STEP_RELATIVE_TOLERANCE)
    return tolerance


def _identity(plan: dict, scene: sc.Scene) -> tuple[ConstraintCheck, str]:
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
    for k, step in enumerate(plan["steps"]):
        listed = [c["agent"] for c in step["contacts"]]
        if listed != names:
            mismatches.append(
                f"steps[{k}].contacts list agents {listed}, not the scene's {names} in order"
            )
            reason = reason or "the contacts do not list the scene's agents in order"
            continue
        for i, (contact, agent) in enumerate(zip(step["contacts"], scene.agents, strict=True)):
            if len(contact["q"]) != len(agent.links):
                mismatches.append(
                    f"steps[{k}].contacts[{i}].q has {len(contact['q'])} angles; agent "
                    f"{agent.name!r} has {len(agent.links)} joints"
                )
                reason = reason or "joint angles do not match the agents' joints"
    where = mismatches[0] if mismatches else ""
    if len(mismatches) > 1:
        where += f" (and {len(mismatches) - 1} more)"
    return ConstraintCheck(
        "scene identity", float(len(mismatches)), 0.0, "mismatches", where
    ), reason


# ------------------------------------------------------------------------ kernels (jitted)


def _contact_geometry(shape, poses, points):
    """Per step (N) and contact (n): signed distance of the point from the boundary (m),
    its boundary parameter (the closest boundary point's, in [0, period)), the outward
    unit normal there (world) and the arc length of that parameter (object frame)."""
    period = planar_shapes.parameter_period(shape)
    grid = jnp.arange(PARAMETER_GRID, dtype=poses.dtype) * (period / PARAMETER_GRID)
    grid_points = jax.vmap(lambda u: planar_shapes.boundary(shape, u).point)(grid)

    def one(T, p_world):
        c, s = jnp.cos(T[2]), jnp.sin(T[2])
        R = jnp.stack([jnp.stack([c, -s]), jnp.stack([s, c])])
        p = R.T @ (p_world - T[:2])
        u = grid[jnp.argmin(jnp.sum((grid_points - p) ** 2, axis=1))]
        for _ in range(PARAMETER_NEWTON_STEPS):
            b = planar_shapes.boundary(shape, u)
            u = u + jnp.dot(p - b.point, b.tangent) / planar_shapes.parameter_speed(shape, u)
        u = jnp.mod(u, period)
        u = jnp.where(u >= period, u - period, u)  # mod rounds -tiny up to the period
        distance = planar_shapes.signed_distance(shape, p)
        normal = R @ planar_shapes.boundary(shape, u).normal
        return distance, u, normal, planar_shapes.arc_length(shape, u)

    return jax.vmap(jax.vmap(one, in_axes=(None, 0)))(poses, points)


def _boundary_points(shape, T, u):
    """World boundary points (n, 2) at parameters ``u`` (n,) with the object at ``T``."""
    c, s = jnp.cos(T[2]), jnp.sin(T[2])
    R = jnp.stack([jnp.stack([c, -s]), jnp.stack([s, c])])
    local = jax.vmap(lambda ui: planar_shapes.boundary(shape, ui).point)(u)
    return T[:2] + local @ R.T


def _perimeter(shape):
    return planar_shapes.perimeter(shape)


def _bodies(arm, q):
    """Capsule axes (L+1, 2, 2) and radii (L+1,): the links, then the fingertip disc."""
    segments = planar_arm.link_segments(arm, q)
    tip = segments[-1, 1]
    axes = jnp.concatenate([segments, jnp.stack([tip, tip])[None]], axis=0)
    radii = jnp.concatenate(
        [jnp.broadcast_to(arm.link_radius, segments.shape[:1]), arm.tip_radius[None]]
    )
    return axes, radii


def _agent_terms(arm, q, points, forces, poses, shape):
    """Per step (N) for one agent: fingertip centre (2,) and orientation, joint torques
    (L,) of its contact force, and the clearance of its links to the object (the last
    link shortened by the tip radius, the fingertip excluded: ``clearance_segments``)."""

    def one(qk, pk, fk, T):
        joints, tip = planar_arm.forward_kinematics(arm, qk)
        torques = planar_arm.joint_torques(arm, qk, fk, pk)
        segments = planar_arm.clearance_segments(arm, qk)
        to_object = jnp.min(
            jax.vmap(
                lambda s: planar_collision.capsule_shape_distance(
                    shape, T, s[0], s[1], arm.link_radius
                )
            )(segments)
        )
        return tip[:2], tip[2], torques, to_object

    return jax.vmap(one)(q, points, forces, poses)


def _agent_obstacle_clearance(arm, q, obstacles):
    """(N, M) smallest distance of an agent's links and fingertip to each obstacle
    ``obstacles`` (M, V, 2), per step."""

    def one(qk):
        axes, radii = _bodies(arm, qk)
        return jax.vmap(
            lambda v: jnp.min(
                jax.vmap(lambda s, r: planar_collision.capsule_polygon_distance(v, s[0], s[1], r))(
                    axes, radii
                )
            )
        )(obstacles)

    return jax.vmap(one)(q)


def _pair_clearance(arm_a, q_a, arm_b, q_b):
    """(N,) smallest distance between two agents' links and fingertips, per step."""

    def one(qa, qb):
        axes_a, radii_a = _bodies(arm_a, qa)
        axes_b, radii_b = _bodies(arm_b, qb)
        d = jax.vmap(
            lambda a, ra: jax.vmap(
                lambda b, rb: planar_collision.capsule_capsule_distance(
                    a[0], a[1], ra, b[0], b[1], rb
                )
            )(axes_b, radii_b)
        )(axes_a, radii_a)
        return jnp.min(d)

    return jax.vmap(one)(q_a, q_b)


def _object_obstacle_clearance(shape, poses, obstacles):
    """(N, M) signed distance of the object to each obstacle ``obstacles`` (M, V, 2), per
    step."""

    def one(T):
        return jax.vmap(lambda v: planar_collision.shape_polygon_distance(shape, T, v))(obstacles)

    return jax.vmap(one)(poses)


# ------------------------------------------------------------------------ the checks


def _wrap(angle):
    """Angles (rad) wrapped to (-pi, pi]."""
    wrapped = math.pi - np.mod(math.pi - np.asarray(angle, np.float64), TWO_PI)
    return np.where(wrapped <= -math.pi, wrapped + TWO_PI, wrapped)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class _Checker:
    """The checks after "scene identity", for a plan whose contacts match the scene's
    agents."""

    def __init__(self, plan: dict, scene: sc.Scene):
        self.plan = plan
        self.scene = scene
        self.agents = scene.agents
        self.names = [a.name for a in scene.agents]
        steps = plan["steps"]
        self.N = len(steps)
        self.poses = np.array([s["object_pose"] for s in steps], np.float64)
        self.wrenches = np.array([s["external_wrench"] for s in steps], np.float64)
        contacts = [s["contacts"] for s in steps]
        self.points = np.array([[c["point"] for c in cs] for cs in contacts], np.float64)
        self.normals = np.array([[c["normal"] for c in cs] for cs in contacts], np.float64)
        self.forces = np.array([[c["force"] for c in cs] for cs in contacts], np.float64)
        self.modes = np.array([[c["mode"] for c in cs] for cs in contacts], dtype=object)
        self.q = [
            np.array([cs[i]["q"] for cs in contacts], np.float64) for i in range(len(self.agents))
        ]
        self.shape = geometry.object_shape(scene.object.shape)
        # Obstacles grouped by vertex count (original indices, stacked vertices): one
        # compiled kernel per count. Padding polygons to one count by repeating a vertex
        # would leave zero-length edges, whose normals shape_polygon_distance divides by.
        polygons = geometry.obstacle_polygons(scene.environment)
        self.obstacle_count = len(polygons)
        self.obstacle_groups = [
            (indices, jnp.asarray(np.stack([polygons[m] for m in indices])))
            for count in sorted({len(v) for v in polygons})
            for indices in [[m for m, v in enumerate(polygons) if len(v) == count]]
        ]

    # -- evaluation helpers

    def _padded(self, steps: np.ndarray) -> jnp.ndarray:
        """A per-step array (N, ...) padded to a multiple of STEP_BUCKET steps by
        repeating its last step, so plans of similar lengths share compiled kernels."""
        pad = -self.N % STEP_BUCKET
        steps = np.asarray(steps, np.float64)
        return jnp.asarray(np.concatenate([steps, np.repeat(steps[-1:], pad, axis=0)]))

    def _evaluate(self, function, *args):
        """``geometry.evaluate`` on padded per-step arguments, its results cut back to N."""
        return jax.tree_util.tree_map(lambda x: x[: self.N], geometry.evaluate(function, *args))

    # -- reporting helpers

    def _agent_where(self, motion: bool):
        def where(index):
            k = int(index[0])
            step = f"step {k} (to {k + 1})" if motion else f"step {k}"
            if len(index) > 1:
                return f"{step}, agent {self.names[int(index[1])]!r}"
            return step

        return where

    def _check(self, name, residual, where) -> ConstraintCheck:
        """Check ``name`` (tolerance and unit from :data:`_AGENT_CHECKS`): the worst entry
        of ``residual`` (NaN: not applicable) and ``where(index)`` it is."""
        tolerance, unit = _SPECS[name]
        tolerance = _tolerance(tolerance, self.scene)
        residual = np.asarray(residual, np.float64)
        if residual.size == 0 or np.all(np.isnan(residual)):
            return ConstraintCheck(name, 0.0, tolerance, unit, "")
        flat = int(np.nanargmax(residual))
        index = np.unravel_index(flat, residual.shape)
        return ConstraintCheck(name, float(residual[index]), tolerance, unit, where(index))

    # -- all checks

    def checks(self) -> list[ConstraintCheck]:
        at_step = self._agent_where(motion=False)
        in_motion = self._agent_where(motion=True)
        scene, N = self.scene, self.N
        n = len(self.agents)
        poses = self._padded(self.poses)
        distance, u, object_normals, arc = self._evaluate(
            _contact_geometry, self.shape, poses, self._padded(self.points)
        )
        perimeter = float(geometry.evaluate(_perimeter, self.shape))
        tips, tip_angles, torques, to_object = [], [], [], []
        obstacle_clearance = np.full((N, n, self.obstacle_count), np.nan)
        for agent, q_i, i in zip(self.agents, self.q, range(n), strict=True):
            arm = geometry.arm_model(agent)
            terms = self._evaluate(
                _agent_terms,
                arm,
                self._padded(q_i),
                self._padded(self.points[:, i]),
                self._padded(self.forces[:, i]),
                poses,
                self.shape,
            )
            for store, value in zip((tips, tip_angles, torques, to_object), terms, strict=True):
                store.append(value)
            for indices, vertices in self.obstacle_groups:
                obstacle_clearance[:, i, indices] = self._evaluate(
                    _agent_obstacle_clearance, arm, self._padded(q_i), vertices
                )
        tips = np.stack(tips, axis=1)  # (N, n, 2)
        tip_angles = np.stack(tip_angles, axis=1)  # (N, n)
        motion = N > 1

        out: list[ConstraintCheck] = []

        # Start and goal.
        out.append(
            self._check(
                "start pose",
                np.array([_pose_error(self.poses[0], scene.object.start)]),
                lambda _: "step 0",
            )
        )
        start_points = geometry.evaluate(
            _boundary_points,
            self.shape,
            jnp.asarray(scene.object.start, jnp.float64),
            jnp.asarray([a.contact for a in self.agents], jnp.float64),
        )
        out.append(
            self._check(
                "start contacts",
                np.linalg.norm(self.points[0] - start_points, axis=1)[None],
                at_step,
            )
        )
        if self.plan["status"] == "solved":
            goal = np.array([_pose_error(self.poses[-1], scene.object.goal)])
        else:
            goal = np.full(1, np.nan)
        out.append(self._check("goal pose", goal, lambda _: f"step {N - 1}"))

        # Continuity.
        translation = np.linalg.norm(np.diff(self.poses[:, :2], axis=0), axis=1)
        rotation = np.abs(_wrap(np.diff(self.poses[:, 2])))
        out.append(self._check("step translation", translation, in_motion))
        out.append(self._check("step rotation", rotation, in_motion))
        joint_step = np.full((max(N - 1, 0), n), np.nan)
        for i, q_i in enumerate(self.q):
            if motion:
                joint_step[:, i] = np.max(np.abs(np.diff(q_i, axis=0)), axis=1)
        out.append(self._check("joint step", joint_step, in_motion))

        # Contact on the object, fingertip on the contact.
        out.append(self._check("contact on object", np.abs(distance), at_step))
        out.append(
            self._check(
                "contact normal", np.linalg.norm(self.normals - object_normals, axis=2), at_step
            )
        )
        tip_radius = np.array([a.tip_radius for a in self.agents])
        centres = self.points + tip_radius[None, :, None] * self.normals
        out.append(
            self._check("fingertip on contact", np.linalg.norm(tips - centres, axis=2), at_step)
        )

        # Contact kinematics of the motion from step k to k + 1, by the mode of step k.
        ds = (np.diff(arc, axis=0) + perimeter / 2) % perimeter - perimeter / 2  # (N-1, n)
        phi_rel = tip_angles - self.poses[:, 2:3]
        dphi = _wrap(np.diff(phi_rel, axis=0))
        alpha = np.arctan2(-self.normals[..., 1], -self.normals[..., 0]) - tip_angles
        dalpha = _wrap(np.diff(alpha, axis=0))
        leaving = self.modes[:-1]
        out.append(
            self._check(
                "fixed kinematics",
                np.where(leaving == "fixed", np.maximum(np.abs(ds), np.abs(dphi)), np.nan),
                in_motion,
            )
        )
        out.append(
            self._check(
                "rolling kinematics",
                np.where(leaving == "roll", np.abs(ds + tip_radius[None] * dalpha), np.nan),
                in_motion,
            )
        )
        out.append(
            self._check(
                "sliding kinematics", np.where(leaving == "slide", np.abs(dphi), np.nan), in_motion
            )
        )
        not_fixed = [
            name for name, m in zip(self.names, self.modes[-1], strict=True) if m != "fixed"
        ]
        listed = f", not fixed: {', '.join(map(repr, not_fixed))}" if not_fixed else ""
        out.append(
            self._check(
                "last step at rest", np.array([len(not_fixed)]), lambda _: f"step {N - 1}{listed}"
            )
        )

        # External wrench and equilibrium (NumPy).
        mass = geometry.mass_properties(scene.object)
        expected = external_wrenches(self.poses, scene, mass)
        out.append(
            self._check(
                "external wrench", np.max(np.abs(self.wrenches - expected), axis=1), at_step
            )
        )
        coms = _com(self.poses, mass.com_object)
        force_sum = np.sum(self.forces, axis=1) + expected[:, :2]
        moment_sum = (
            np.sum(_cross(self.points - coms[:, None, :], self.forces), axis=1) + expected[:, 2]
        )
        out.append(
            self._check(
                "equilibrium",
                np.maximum(np.linalg.norm(force_sum, axis=1), np.abs(moment_sum)),
                at_step,
            )
        )

        # Friction per mode of the motion each step starts.
        tangents = np.stack([-self.normals[..., 1], self.normals[..., 0]], axis=-1)
        f_n = np.sum(self.forces * self.normals, axis=-1)
        f_t = np.sum(self.forces * tangents, axis=-1)
        mu = np.array([a.friction for a in self.agents])[None]
        fs = scene.forces
        out.append(
            self._check(
                "normal force",
                np.maximum(fs.min_normal_force + f_n, -f_n - fs.max_normal_force),
                at_step,
            )
        )
        cone = np.abs(f_t) + mu * f_n
        sliding = self.modes == "slide"
        out.append(self._check("friction (roll/fixed)", np.where(sliding, np.nan, cone), at_step))
        out.append(
            self._check("friction (slide)", np.where(sliding, np.abs(cone), np.nan), at_step)
        )
        slipping = sliding[:-1] & (np.abs(ds) > KINEMATICS_TOLERANCE)
        out.append(
            self._check(
                "slip direction", np.where(slipping, -f_t[:-1] * np.sign(ds), np.nan), in_motion
            )
        )

        # Joint and torque limits.
        limit_excess = np.full((N, n), np.nan)
        torque_excess = np.full((N, n), np.nan)
        for i, (agent, q_i) in enumerate(zip(self.agents, self.q, strict=True)):
            limits = np.asarray(agent.joint_limits, np.float64)
            excess = np.maximum(limits[:, 0] - q_i, q_i - limits[:, 1])
            limit_excess[:, i] = np.max(excess, axis=1)
            if fs.torque_limits and agent.max_torque is not None:
                over = np.abs(torques[i]) - np.asarray(agent.max_torque, np.float64)
                torque_excess[:, i] = np.max(over, axis=1)
        out.append(self._check("joint limits", limit_excess, at_step))
        out.append(self._check("torque limits", torque_excess, at_step))

        # Collisions (the planner's rules: kernels.planar.rollout.step_residuals).
        pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
        pair_clearance = np.full((N, len(pairs)), np.nan)
        for j, (a, b) in enumerate(pairs):
            pair_clearance[:, j] = self._evaluate(
                _pair_clearance,
                geometry.arm_model(self.agents[a]),
                self._padded(self.q[a]),
                geometry.arm_model(self.agents[b]),
                self._padded(self.q[b]),
            )

        def pair_where(index):
            a, b = pairs[int(index[1])]
            return f"step {int(index[0])}, agents {self.names[a]!r} and {self.names[b]!r}"

        out.append(self._check("collision: agent-agent", -pair_clearance, pair_where))

        def obstacle_where(index):
            k, i, m = (int(x) for x in index)
            return f"step {k}, agent {self.names[i]!r}, obstacle {m}"

        out.append(self._check("collision: agent-obstacle", -obstacle_clearance, obstacle_where))
        out.append(self._check("collision: agent-object", -np.stack(to_object, axis=1), at_step))
        object_clearance = np.full((N, self.obstacle_count), np.nan)
        for indices, vertices in self.obstacle_groups:
            object_clearance[:, indices] = self._evaluate(
                _object_obstacle_clearance, self.shape, poses, vertices
            )
        out.append(
            self._check(
                "collision: object-obstacle",
                -object_clearance,
                lambda index: f"step {int(index[0])}, obstacle {int(index[1])}",
            )
        )
        return out


# ------------------------------------------------------------------------ external wrench


def _com(poses: np.ndarray, com_object: np.ndarray) -> np.ndarray:
    """(N, 2) world COM of the object at ``poses`` (N, 3)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x, y = np.asarray(com_object, np.float64)
    return poses[:, :2] + np.stack([c * x - s * y, s * x + c * y], axis=1)


def external_wrenches(
    poses: np.ndarray, scene: sc.Scene, mass: geometry.MassProperties | None = None
) -> np.ndarray:
    """(N, 3) external wrench ``(f_x, f_y, tau)`` at each step, world frame about the COM,
    N and N m, recomputed from the scene with NumPy (MODEL.md §5): gravity ``m g`` at the
    COM plus the table's friction for the motion from this step to the next, by the
    ellipsoidal limit surface (``f_max = mu_O m g``, ``g = STANDARD_GRAVITY``,
    ``m_max = f_max c``, ``c`` the mean distance of the support area from the COM), for
    the twist ``(COM displacement, wrapped rotation)``; the last step is at rest."""
    if mass is None:
        mass = geometry.mass_properties(scene.object)
    poses = np.asarray(poses, np.float64).reshape(-1, 3)
    coms = _com(poses, mass.com_object)
    twists = np.zeros((len(poses), 3))
    twists[:-1, :2] = np.diff(coms, axis=0)
    twists[:-1, 2] = _wrap(np.diff(poses[:, 2]))
    f_max = scene.environment.support_friction * mass.mass * STANDARD_GRAVITY
    m_max = f_max * mass.mean_distance
    scale_sq = f_max**2 * np.sum(twists[:, :2] ** 2, axis=1) + m_max**2 * twists[:, 2] ** 2
    moving = scale_sq > AT_REST
    denominator = np.sqrt(np.where(moving, scale_sq, 1.0))
    table = -np.concatenate([f_max**2 * twists[:, :2], m_max**2 * twists[:, 2:]], axis=1)
    table = np.where(moving[:, None], table / denominator[:, None], 0.0)
    gravity = np.array([*(mass.mass * np.asarray(scene.environment.gravity, np.float64)), 0.0])
    return gravity[None] + table


def _pose_error(pose, target) -> float:
    """Largest of |dx|, |dy| (m) and |d theta| modulo 2 pi (rad)."""
    pose = np.asarray(pose, np.float64)
    target = np.asarray(target, np.float64)
    return float(max(np.max(np.abs(pose[:2] - target[:2])), abs(float(_wrap(pose[2] - target[2])))))
