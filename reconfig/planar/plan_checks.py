"""``reconfig verify`` for planar plans (dimension 2): every MODEL.md §2 constraint after
"scene identity" from the plan and its scene alone (``reconfig.verify`` builds the
report).

It recomputes everything through the scene loader and the geometric kernels of
``kernels/`` (shapes, arm kinematics, collision distances), never from planner internals
(``reconfig.planar.local_planner``, ``reconfig.planar.document``). The external wrench
and the equilibrium residual are computed here with plain NumPy. Residual conventions:
``reconfig.verify``; tolerances: ``reconfig.plan_check_tools`` (and
KINEMATICS_TOLERANCE here).

Checks, each with its residual (worst over steps and agents) and tolerance constant:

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
- swept collisions: the same four checks at samples between consecutive steps (joints
  linear in q, the object along its screw; no body point moves more than half its
  radius between samples: ``reconfig.planar.swept_collisions``), per step interval the
  worst, m (PENETRATION_TOLERANCE).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels.planar import arm as planar_arm
from kernels.planar import collision as planar_collision
from kernels.planar import shapes as planar_shapes
from kernels.planar.contact import STANDARD_GRAVITY
from reconfig import plan_check_tools as tools
from reconfig import swept_motion
from reconfig.config import scene as sc
from reconfig.plan_check_tools import PlanSteps, Residual
from reconfig.planar import model as geometry
from reconfig.planar import swept_collisions as swept
from reconfig.verify import (
    ConstraintCheck,
    named_checks,
    not_checked,
    start_goal_residuals,
)

__all__ = ["CHECKS", "KINEMATICS_TOLERANCE", "contact_geometry", "external_wrenches", "plan_checks"]

KINEMATICS_TOLERANCE = 1e-6
"""m (arc lengths) and rad (relative rotation): contact kinematics per mode."""

AT_REST = 1e-30
"""N^2 m^2: below this ``f_max^2 |v|^2 + m_max^2 omega^2`` (the twist being one step's
displacement and rotation) the object is at rest and the support friction zero; the same
threshold as ``kernels.planar.contact.support_friction_wrench``."""
PARAMETER_GRID = 1024
"""Samples of the boundary parameter that seed the closest-point search."""
PARAMETER_NEWTON_STEPS = 10
"""Gauss-Newton steps of the closest-point search (quadratic on the boundary)."""

TWO_PI = 2.0 * math.pi

CHECKS = (
    *tools.MOTION_CHECKS,
    *tools.CONTACT_CHECKS,
    tools.FINGERTIP_CHECK,
    tools.CheckSpec("fixed kinematics", KINEMATICS_TOLERANCE, "m | rad"),
    tools.CheckSpec("rolling kinematics", KINEMATICS_TOLERANCE, "m"),
    tools.CheckSpec("sliding kinematics", KINEMATICS_TOLERANCE, "rad"),
    *tools.FORCE_CHECKS,
    *tools.COLLISION_CHECKS,
    swept_motion.SWEPT_CHECK,
)
"""The planar checks after "scene identity", in report order."""


# ------------------------------------------------------------------------ entry point


def plan_checks(plan: dict, scene: sc.Scene, *, reason: str = "") -> list[ConstraintCheck]:
    """The checks of :data:`CHECKS` on ``plan`` (FORMATS.md, already valid) against the
    planar ``scene``, in report order; with ``reason`` (why the agents cannot be checked,
    from ``reconfig.verify.scene_identity``) every check is reported not checked."""
    if reason:
        return not_checked(CHECKS, scene, reason)
    steps = PlanSteps.from_plan(plan, scene)
    terms = _Terms.evaluate(steps, scene)
    residuals = {
        **start_goal_residuals(plan, scene, steps, _pose_error, _start_points(scene, terms)),
        **_motion(steps),
        **_contact(steps, scene, terms),
        **_kinematics(steps, scene, terms),
        **tools.rest_residual(steps),
        **_wrenches(steps, scene),
        **_friction(steps, scene, terms),
        **tools.limit_residuals(steps, scene, terms.torques),
        **_collisions(steps, scene, terms),
        "swept collisions": _swept_collisions(steps, scene),
    }
    return named_checks(CHECKS, scene, residuals)


# ------------------------------------------------------------------------ kernels (jitted)


def contact_geometry(shape, poses, points):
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


# ------------------------------------------------------------------------ NumPy helpers


def _wrap(angle):
    """Angles (rad) wrapped to (-pi, pi]."""
    wrapped = math.pi - np.mod(math.pi - np.asarray(angle, np.float64), TWO_PI)
    return np.where(wrapped <= -math.pi, wrapped + TWO_PI, wrapped)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


# ------------------------------------------------------------------------ kernel terms


@dataclass(frozen=True)
class _Terms:
    """The jitted kernels' values for one plan, per step (N) and agent (n)."""

    shape: planar_shapes.Shape
    poses: jnp.ndarray
    """(N padded, 3) object poses, padded (:func:`_padded`)."""
    distance: np.ndarray
    """(N, n) signed distance of each contact point from the boundary, m."""
    object_normals: np.ndarray
    """(N, n, 2) the object's outward unit normal at each contact (world)."""
    arc: np.ndarray
    """(N, n) arc length of each contact's boundary parameter (object frame), m."""
    perimeter: float
    tips: np.ndarray
    """(N, n, 2) fingertip centres (forward kinematics), m."""
    tip_angles: np.ndarray
    """(N, n) fingertip orientations ``phi``, rad."""
    torques: list[np.ndarray]
    """Per agent, (N, L) joint torques of its contact force, N m."""
    to_object: np.ndarray
    """(N, n) clearance of each agent's links to the object, m."""
    obstacle_clearance: np.ndarray
    """(N, n, M) clearance of each agent's links and fingertip to each obstacle, m."""
    obstacle_groups: list
    """The obstacles grouped by vertex count: (original indices, stacked vertices)."""
    arms: list

    @classmethod
    def evaluate(cls, steps: PlanSteps, scene: sc.Scene) -> _Terms:
        N, n = steps.N, len(scene.agents)
        shape = geometry.object_shape(scene.object.shape)
        # Obstacles grouped by vertex count (original indices, stacked vertices): one
        # compiled kernel per count. Padding polygons to one count by repeating a vertex
        # would leave zero-length edges, whose normals shape_polygon_distance divides by.
        polygons = geometry.obstacle_polygons(scene.environment)
        groups = [
            (indices, jnp.asarray(np.stack([polygons[m] for m in indices])))
            for count in sorted({len(v) for v in polygons})
            for indices in [[m for m, v in enumerate(polygons) if len(v) == count]]
        ]
        poses = _padded(steps.poses)
        distance, _, object_normals, arc = _evaluate(
            N, contact_geometry, shape, poses, _padded(steps.points)
        )
        tips, tip_angles, torques, to_object, arms = [], [], [], [], []
        obstacle_clearance = np.full((N, n, len(polygons)), np.nan)
        for agent, q_i, i in zip(scene.agents, steps.q, range(n), strict=True):
            arm = geometry.arm_model(agent)
            arms.append(arm)
            terms = _evaluate(
                N,
                _agent_terms,
                arm,
                _padded(q_i),
                _padded(steps.points[:, i]),
                _padded(steps.forces[:, i]),
                poses,
                shape,
            )
            for store, value in zip((tips, tip_angles, torques, to_object), terms, strict=True):
                store.append(value)
            for indices, vertices in groups:
                obstacle_clearance[:, i, indices] = _evaluate(
                    N, _agent_obstacle_clearance, arm, _padded(q_i), vertices
                )
        return cls(
            shape=shape,
            poses=poses,
            distance=distance,
            object_normals=object_normals,
            arc=arc,
            perimeter=float(geometry.evaluate(_perimeter, shape)),
            tips=np.stack(tips, axis=1),
            tip_angles=np.stack(tip_angles, axis=1),
            torques=torques,
            to_object=np.stack(to_object, axis=1),
            obstacle_clearance=obstacle_clearance,
            obstacle_groups=groups,
            arms=arms,
        )

    @property
    def ds(self) -> np.ndarray:
        """(N - 1, n) each contact's arc-length step on the object, wrapped to half a
        perimeter, m."""
        perimeter = self.perimeter
        return (np.diff(self.arc, axis=0) + perimeter / 2) % perimeter - perimeter / 2


def _padded(steps: np.ndarray) -> jnp.ndarray:
    """A per-step array padded to a multiple of STEP_BUCKET steps (``tools.pad_steps``), for
    the jitted kernels."""
    return jnp.asarray(tools.pad_steps(np.asarray(steps, np.float64)))


def _evaluate(N: int, function, *args):
    """``geometry.evaluate`` on padded per-step arguments, its results cut back to N."""
    return jax.tree_util.tree_map(lambda x: x[:N], geometry.evaluate(function, *args))


# ------------------------------------------------------------------------ the checks


def _start_points(scene: sc.Scene, terms: _Terms) -> np.ndarray:
    """(n, 2) world boundary points of the agents' scene ``contact`` at the start pose."""
    return geometry.evaluate(
        _boundary_points,
        terms.shape,
        jnp.asarray(scene.object.start, jnp.float64),
        jnp.asarray([a.contact for a in scene.agents], jnp.float64),
    )


def _motion(steps: PlanSteps) -> dict[str, Residual]:
    """Step translation (m), wrapped step rotation (rad) and joint steps."""
    translation = np.linalg.norm(np.diff(steps.poses[:, :2], axis=0), axis=1)
    rotation = np.abs(_wrap(np.diff(steps.poses[:, 2])))
    return tools.motion_residuals(steps, translation, rotation)


def _contact(steps: PlanSteps, scene: sc.Scene, terms: _Terms) -> dict[str, Residual]:
    """Contact on the object (distance, normal) and fingertip on the contact."""
    at_step = tools.agent_where(steps.names, motion=False)
    tip_radius = np.array([a.tip_radius for a in scene.agents])
    centres = steps.points + tip_radius[None, :, None] * steps.normals
    return {
        "contact on object": Residual(np.abs(terms.distance), at_step),
        "contact normal": Residual(
            np.linalg.norm(steps.normals - terms.object_normals, axis=2), at_step
        ),
        "fingertip on contact": Residual(np.linalg.norm(terms.tips - centres, axis=2), at_step),
    }


def _kinematics(steps: PlanSteps, scene: sc.Scene, terms: _Terms) -> dict[str, Residual]:
    """Contact kinematics of the motion from step k to k + 1, by the mode of step k."""
    in_motion = tools.agent_where(steps.names, motion=True)
    tip_radius = np.array([a.tip_radius for a in scene.agents])
    ds = terms.ds
    phi_rel = terms.tip_angles - steps.poses[:, 2:3]
    dphi = _wrap(np.diff(phi_rel, axis=0))
    alpha = np.arctan2(-steps.normals[..., 1], -steps.normals[..., 0]) - terms.tip_angles
    dalpha = _wrap(np.diff(alpha, axis=0))
    leaving = steps.modes[:-1]
    return {
        "fixed kinematics": Residual(
            np.where(leaving == "fixed", np.maximum(np.abs(ds), np.abs(dphi)), np.nan), in_motion
        ),
        "rolling kinematics": Residual(
            np.where(leaving == "roll", np.abs(ds + tip_radius[None] * dalpha), np.nan),
            in_motion,
        ),
        "sliding kinematics": Residual(
            np.where(leaving == "slide", np.abs(dphi), np.nan), in_motion
        ),
    }


def _wrenches(steps: PlanSteps, scene: sc.Scene) -> dict[str, Residual]:
    """External wrench and equilibrium about the COM (NumPy)."""
    mass = geometry.mass_properties(scene.object)
    expected = external_wrenches(steps.poses, scene, mass)
    coms = _com(steps.poses, mass.com_object)
    moment_sum = (
        np.sum(_cross(steps.points - coms[:, None, :], steps.forces), axis=1) + expected[:, 2]
    )
    return tools.wrench_residuals(steps, expected, np.abs(moment_sum))


def _friction(steps: PlanSteps, scene: sc.Scene, terms: _Terms) -> dict[str, Residual]:
    """Normal force, friction per mode and slip direction, with the tangent
    ``t = (-n_y, n_x)`` of the plan's normal; a sliding contact slips along ``ds_o``."""
    tangents = np.stack([-steps.normals[..., 1], steps.normals[..., 0]], axis=-1)
    f_n = np.sum(steps.forces * steps.normals, axis=-1)
    f_t = np.sum(steps.forces * tangents, axis=-1)
    ds = terms.ds
    return tools.friction_residuals(
        steps, scene, f_n, np.abs(f_t), np.abs(ds), -f_t[:-1] * np.sign(ds), KINEMATICS_TOLERANCE
    )


def _collisions(steps: PlanSteps, scene: sc.Scene, terms: _Terms) -> dict[str, Residual]:
    """Collisions, the planner's rules (``kernels.planar.rollout.step_residuals``)."""
    N = steps.N
    pairs = tools.agent_pairs(len(scene.agents))
    pair_clearance = np.full((N, len(pairs)), np.nan)
    for j, (a, b) in enumerate(pairs):
        pair_clearance[:, j] = _evaluate(
            N,
            _pair_clearance,
            terms.arms[a],
            _padded(steps.q[a]),
            terms.arms[b],
            _padded(steps.q[b]),
        )
    object_clearance = np.full((N, terms.obstacle_clearance.shape[2]), np.nan)
    for indices, vertices in terms.obstacle_groups:
        object_clearance[:, indices] = _evaluate(
            N, _object_obstacle_clearance, terms.shape, terms.poses, vertices
        )
    return tools.collision_residuals(
        steps, -pair_clearance, -terms.obstacle_clearance, -terms.to_object, -object_clearance
    )


def _swept_collisions(steps: PlanSteps, scene: sc.Scene) -> Residual:
    """The collision checks between the steps: :func:`_collisions` at the samples of
    ``reconfig.planar.swept_collisions`` (joints linear, the object along its screw)."""
    return swept_motion.swept_residual(
        steps,
        swept.motion_samples(steps, scene),
        lambda at: _collisions(at, scene, _Terms.evaluate(at, scene)),
    )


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
