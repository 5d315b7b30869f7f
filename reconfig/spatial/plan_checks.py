"""``reconfig verify`` for spatial plans (dimension 3): every MODEL.md §2 constraint from
the plan and its scene alone, after "scene identity" (``reconfig.verify`` builds the
report, :func:`reconfig.verify.format_report` prints it).

It uses the scene loader, the scene's robots
(``reconfig.spatial.robot_model``: every agent's robot as one tree, its bodies),
the geometric kernels (``kernels.spatial.robots`` for forward kinematics and contact
Jacobians, ``kernels.spatial.distance`` for segment distances, ``reconfig.spatial.mesh``
for meshes and object surface samples) and NumPy, never the planner
(``reconfig.spatial.local_planner``, ``reconfig.spatial.document``,
``kernels.spatial.rollout``, ``kernels.spatial.energy``).

Every check runs over every step and contact and reports its worst residual and where.
Equality checks report ``|error|``; inequalities the signed excess over their limit
(negative: the tightest margin); a check passes when ``worst <= tolerance``.

Notation per step ``k`` and contact: the object pose ``(R_O, p_O)``; the fingertip frame
``(R_F, p_F)`` = the fingertip's tip link by forward kinematics of the robots' joint
vector (a DH arm's ``contacts[].q``, a URDF robot's ``steps[].robots``; ``p_F`` the
fingertip sphere's centre); ``R_rel = R_O^T R_F``; the contact point in the object frame
``p_o = R_O^T (point - p_O)`` and in the fingertip frame ``p_f = -r R_F^T normal``;
``n_o`` the true outward normal at ``p_o`` (object frame); ``r`` the tip radius. The
rotation of a motion is ``w``, the rotation vector of ``R_rel,k+1 R_rel,k^T`` (object
frame); ``n_mid`` the normalised mean of ``n_o`` at ``k`` and ``k + 1``; ``c_o = R_O^T
(point + r normal - p_O)`` the fingertip centre the plan's contact implies, object frame.
Rotations enter kinematic residuals as the arc ``r * angle`` they move the fingertip's
surface, m. What limits each tolerance: positions and normals are the plan's own
(float64 rounding, ~1e-16 m, the 1e-6 tolerances); the fingertip's rotation ``R_F`` only
comes from forward kinematics of ``q``, which the planner's IK places only to its reach
tolerance, so every residual with ``w`` or ``p_f`` is held to KINEMATICS_TOLERANCE = 2
REACH_TOLERANCE (two steps' misses), and ``p_F`` itself to REACH_TOLERANCE.

Checks, with residual and tolerance constant:

- scene identity: mismatches of sha256, name, dimension, agents in order, joint counts
  (DH arms' ``q``; ``robot_tip`` contacts without one; each step's ``robots`` listing the
  scene's URDF robots in order with their joint names) (0;
  :func:`reconfig.verify.scene_identity`).
- start pose: position (max |d|, m) and rotation angle (rad, quaternion sign ignored) of
  ``steps[0].object_pose`` vs the scene's start (POSE_TOLERANCE); start contacts: step-0
  points vs the chart points of the agents' scene ``contact = [u, v]`` at the start pose,
  m (START_CONTACT_TOLERANCE); goal pose: a solved plan's last pose (POSE_TOLERANCE).
- step translation ``|dp_O|`` (m), step rotation (angle of ``R_O,k^T R_O,k+1``, rad),
  against the planner limits times ``1 + STEP_RELATIVE_TOLERANCE``; joint step: per
  robot the largest ``|dq|`` against ``planner.max_joint_step`` (a prismatic joint's
  against ``max_prismatic_step``, its excess reported as the revolute limit's), rad.
- contact on object: ``|signed distance|`` of ``p_o`` from the surface (sphere and
  cylinder's lateral surface exact, ellipsoid by a converged closest-point solve), m
  (ON_OBJECT_TOLERANCE); contact normal: ``|normal - R_O n_o|`` (NORMAL_TOLERANCE);
  contact on band (cylinder): ``|z_o| - length / 2``, m (ON_OBJECT_TOLERANCE).
- fingertip on contact: ``|p_F - (point + r normal)|``, m (REACH_TOLERANCE).
- fixed kinematics: ``|dp_o|``, plan data only (CONTACT_KINEMATICS_TOLERANCE); fixed
  rotation: ``r angle(dR_rel)``; sliding kinematics: ``r angle(dR_rel)`` (no relative
  rotation); rolling kinematics (no slip):
  ``max(|dc_o - r w x n_mid|, | |ds_o| - |ds_f| |)`` where ``ds`` are the arc lengths
  the contact moves on the object (``p_o``) and on the fingertip (``p_f``), each its
  chord times ``(theta / 2) / sin(theta / 2)`` with ``theta`` the angle between the
  normals at its ends; rolling spin: ``r |w . n_mid|`` (all m, KINEMATICS_TOLERANCE).
  A hand's fingertips (``robot_tip`` agents sharing a robot with another fingertip)
  may spin about the contact normal (a point contact has no torsional friction; three
  or four finger joints cannot also hold the spin): for them "fixed rotation" and
  "sliding kinematics" take the tangential part of ``w``, ``r |w - (w . n_mid) n_mid|``,
  and "rolling spin" does not apply.
- last step at rest: last-step contacts whose mode is not "fixed" (0).
- external wrench: ``|plan's - recomputed|`` (gravity ``(m g, 0)`` at the COM, the object
  frame's origin), N or N m (WRENCH_TOLERANCE); equilibrium: ``|sum f + F_ext|`` (N) and
  ``|sum (point - p_O) x f + tau_ext|`` (N m) with the recomputed wrench
  (EQUILIBRIUM_TOLERANCE).
- normal force: excess of ``-f_n`` outside ``[min_normal_force, max_normal_force]``;
  friction (roll/fixed): ``|f_t| + mu f_n``; friction (slide): ``| |f_t| + mu f_n |``;
  slip direction (every sliding contact): ``|f_t - mu |f_n| s_hat| - mu |f_n| a`` with
  ``s_hat`` the unit slip of the (translating) fingertip relative to the object, ``c_o,k+1
  - c_o,k`` projected on the tangent plane at k (plan data), and the allowance ``a =
  SLIP_ANGLE_FLOOR + SLIP_TURN_FACTOR theta`` rad, ``theta`` the normal's turn over the
  step (the planner's force follows the slip at step k, the chord is measured): a force
  within about ``a`` of the Coulomb ray along the slip passes; a slip no longer than
  MIN_SLIP reports ``|f_t|`` (:func:`slip_direction_excess`); ``f_n = f . normal``,
  ``f_t = f - f_n normal`` with the plan's normal; all N (FORCE_TOLERANCE).
- joint limits: excess of ``q`` over the limits (the agent's, or a URDF's tightened by
  the scene), per robot, rad (JOINT_LIMIT_TOLERANCE); torque limits: with
  ``forces.torque_limits``, ``|tau_j| - max_torque_j`` with ``tau = sum_t J_c,t^T f_t``
  over the fingertips on the joint's robot, N m (TORQUE_TOLERANCE), ``J_c`` the velocity
  Jacobian of the contact point ``-r normal`` from the fingertip centre as a material
  point of the tip link (the plan's normal; the moment of the contact force about the
  fingertip centre included, MODEL.md §4).
- collisions, ``planner.clearance - distance``, m (PENETRATION_TOLERANCE). Bodies
  (``reconfig.spatial.robot_model``): a DH arm's link capsules (``link_radius`` about
  consecutive frame origins), a URDF robot's collision capsules, and the fingertip
  spheres. agent-agent: every pair of bodies on different robots, and on one URDF robot
  every pair of links that are not adjacent (exact segment distances); agent-obstacle:
  every body against every obstacle (spheres exact; boxes and meshes by minimising the
  obstacle's signed distance along the capsule's axis, see :func:`segment_field_minimum`;
  meshes by exact point-triangle distances, inside by winding number); agent-object:
  every body but the fingertips against the object, a DH arm's last link shortened by
  the tip radius at the fingertip (as ``planar_arm.clearance_segments``; the fingertip
  touches by design); object-obstacle: a sphere object exactly against sphere and box
  obstacles, otherwise OBJECT_SAMPLES surface points
  (``reconfig.spatial.mesh.surface_samples``) against each obstacle.
- swept collisions: the same four checks at samples between consecutive steps (joints
  linear in q, the object along its screw; no body point moves more than half its
  radius between samples: ``reconfig.spatial.swept_collisions``), per step interval the
  worst, m (PENETRATION_TOLERANCE).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels.spatial import distance as sd
from kernels.spatial import robots as kr
from reconfig import plan_check_tools as tools
from reconfig import swept_motion
from reconfig.config import scene as sc
from reconfig.plan_check_tools import PlanSteps, Residual
from reconfig.spatial import scene as sp
from reconfig.spatial import swept_collisions as swept
from reconfig.spatial.mesh import load_mesh, point_triangle_distances, surface_samples
from reconfig.spatial.robot_model import joint_vectors, scene_robots
from reconfig.verify import (
    ConstraintCheck,
    named_checks,
    not_checked,
    start_goal_residuals,
)

__all__ = [
    "CHECKS",
    "CONTACT_KINEMATICS_TOLERANCE",
    "KINEMATICS_TOLERANCE",
    "MIN_SLIP",
    "SLIP_ANGLE_FLOOR",
    "SLIP_TURN_FACTOR",
    "external_wrenches",
    "plan_checks",
    "slip_direction_excess",
]

# ------------------------------------------------------------------------ tolerances

CONTACT_KINEMATICS_TOLERANCE = 1e-6
"""m: "fixed kinematics", ``|dp_o|`` of a fixed contact, from the plan's points and
object poses alone (no forward kinematics). The planner writes a fixed contact's point
from unchanged chart coordinates, so only float64 rounding of ``R_O^T (point - p_O)``
remains (~1e-16 m); 1e-6 m is the planar verifier's kinematics tolerance."""

KINEMATICS_TOLERANCE = 2.0 * tools.REACH_TOLERANCE
"""m: every residual that compares the fingertip's rotation at two steps ("fixed
rotation", "sliding kinematics", "rolling kinematics", "rolling spin"). The fingertip
rotation ``R_F`` exists only through forward kinematics of ``q``, and the planner's IK
reaches each step's fingertip pose only to ``position + r angle <= REACH_TOLERANCE``
(``reconfig.spatial.local_planner.REACH_TOLERANCE``): an orientation miss of up to
REACH_TOLERANCE / r rad per step, ``r angle`` up to REACH_TOLERANCE, and two steps' misses
add. This tolerance cannot go below 2 REACH_TOLERANCE unless the planner's IK tolerance
does. Positions in these residuals are the plan's own (``point + r normal``, not
forward kinematics; the position miss is "fingertip on contact", REACH_TOLERANCE). An
exactly integrated plan leaves far less: every rolling residual is evaluated at the
motion's midpoint (``n_mid``) so its truncation error is third order, e.g.
``(R + r) alpha^3 / 24 ~ 3e-6 m`` for a 12 mm fingertip rolling 5 mm on a 50 mm sphere
(``alpha = 0.1`` rad), and fixed and sliding residuals are exactly zero."""

SLIP_ANGLE_FLOOR = 1e-3
"""rad: the least angle a sliding contact's friction force may lie off the measured slip
(:func:`slip_direction_excess`; it grows with the step, SLIP_TURN_FACTOR)."""

SLIP_TURN_FACTOR = 1.0
"""rad per rad of the contact normal's turn over the step: how much more angle a sliding
force may lie off the measured slip. The planner's force follows the slip direction at
step k; the verifier measures the chord of the fingertip's path over the step (plan
data). The planner holds the slip constant in the fingertip's contact frame ``C_f``,
which turns about the normal, relative to the translating fingertip, by the fingertip
chart's connection: ``tan(u_f)`` times the normal's turn ``theta`` on a sphere in
latitude-longitude charts, ``|tan u_f| <= sqrt(3)`` as the charts switch at ``|cos u_f|
< 0.5`` (``kernels.spatial.surfaces.recharted``). The chord bisects that turn (``sqrt(3)
/ 2 theta``); the object's own curvature enters only at second order (the chord's
normal part is projected out). Measured on the shipped cylinder plan: 4e-5 rad off for
an 11.5 mm slip that turns the normal by 0.038 rad."""

MIN_SLIP = 1e-9
"""m: a sliding contact whose measured slip per step is no longer has no slip direction
and is reported. The slip is a difference of the plan's fingertip centres (~0.3 m,
float64: ~1e-16 m of rounding), so a slip of 1e-9 m still has its direction to ~1e-7
rad; the planner's zero-advance slides (``X = 0``) measure ~1e-17 m."""

OBJECT_SAMPLES = 2000
"""Object surface points checked against obstacles (non-sphere objects, meshes): about
2.7 mm apart on a 5 cm sphere, so a convex obstacle can come closer than the samples
show by ~ spacing^2 / (8 R) ~ 2e-5 m."""
SEGMENT_SAMPLES = 33
"""Evenly spaced axis points that seed :func:`segment_field_minimum`."""
GOLDEN_ITERATIONS = 48
"""Golden-section steps after the seeding: the bracket (two sample gaps) shrinks by
0.618^48 ~ 1e-10."""
ELLIPSOID_BISECTIONS = 200
"""Bisection steps of the ellipsoid closest-point solve (then Newton polishes)."""

CHECKS = (
    *tools.MOTION_CHECKS,
    *tools.CONTACT_CHECKS,
    tools.CheckSpec("contact on band", tools.ON_OBJECT_TOLERANCE, "m"),
    tools.FINGERTIP_CHECK,
    tools.CheckSpec("fixed kinematics", CONTACT_KINEMATICS_TOLERANCE, "m"),
    tools.CheckSpec("fixed rotation", KINEMATICS_TOLERANCE, "m"),
    tools.CheckSpec("rolling kinematics", KINEMATICS_TOLERANCE, "m"),
    tools.CheckSpec("rolling spin", KINEMATICS_TOLERANCE, "m"),
    tools.CheckSpec("sliding kinematics", KINEMATICS_TOLERANCE, "m"),
    *tools.FORCE_CHECKS,
    *tools.COLLISION_CHECKS,
    swept_motion.SWEPT_CHECK,
)
"""The spatial checks after "scene identity", in report order."""


# ------------------------------------------------------------------------ entry point


def plan_checks(plan: dict, scene: sc.Scene, *, reason: str = "") -> list[ConstraintCheck]:
    """The checks of :data:`CHECKS` on ``plan`` (FORMATS.md, already valid) against the
    spatial ``scene``, in report order; with ``reason`` (why the agents cannot be
    checked, from ``reconfig.verify.scene_identity``) every check is reported not
    checked."""
    if reason:
        return not_checked(CHECKS, scene, reason)
    steps = PlanSteps.from_plan(plan, scene)
    steps = dataclasses.replace(steps, joints=joint_vectors(scene_robots(scene), scene, plan))
    kin = _Kinematics.evaluate(steps, scene)
    frames = _ContactFrames.of(steps, scene, kin)
    residuals = {
        **start_goal_residuals(plan, scene, steps, _pose_error, _start_points(scene)),
        **_motion(steps, scene, kin),
        **_contact(steps, scene, kin, frames),
        **_kinematics(steps, scene, kin, frames),
        **tools.rest_residual(steps),
        **_wrenches(steps, scene, kin),
        **_friction(steps, scene, _slips(steps, scene, kin)),
        **_limits(steps, scene, kin),
        **_collisions(steps, scene, kin),
        "swept collisions": _swept_collisions(steps, scene),
    }
    return named_checks(CHECKS, scene, residuals)


def external_wrenches(poses: np.ndarray, scene: sc.Scene) -> np.ndarray:
    """(N, 6) external wrench per step, world frame about the COM (the object frame's
    origin): gravity only, ``(m g, 0, 0, 0)`` (MODEL.md §5; no support plane in space)."""
    gravity = scene.object.mass * np.asarray(scene.environment.gravity, np.float64)
    return np.tile(np.concatenate([gravity, np.zeros(3)]), (len(poses), 1))


# ------------------------------------------------------------------------ rotations (NumPy)


def quat_matrices(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions (..., 4), scalar first."""
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def rotation_vectors(R: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors (rad, angle in [0, pi]) of rotation matrices (..., 3, 3),
    accurate for small angles (the axis from the skew part)."""
    skew = 0.5 * np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    s = np.linalg.norm(skew, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(s, c)
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 1.0)
    out = scale[..., None] * skew
    # Near pi the skew part vanishes: take the axis from R + I (the largest column).
    near_pi = (s <= 1e-6) & (c < 0)
    if np.any(near_pi):
        for index in zip(*np.nonzero(near_pi), strict=True):
            B = R[index] + np.eye(3)
            column = B[:, int(np.argmax(np.linalg.norm(B, axis=0)))]
            out[index] = angle[index] * column / np.linalg.norm(column)
    return out


def rotation_angles(R: np.ndarray) -> np.ndarray:
    """(...) angles (rad, [0, pi]) of rotation matrices (..., 3, 3)."""
    return np.linalg.norm(rotation_vectors(R), axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)


def _pose_error(pose, target) -> float:
    """Largest of the position components' |d| (m) and the rotation angle (rad)."""
    pose, target = np.asarray(pose, np.float64), np.asarray(target, np.float64)
    R = quat_matrices(pose[3:]).T @ quat_matrices(target[3:])
    return float(max(np.max(np.abs(pose[:3] - target[:3])), rotation_angles(R)))


# ------------------------------------------------------------------------ object geometry


def chart_points(shape: sp.SpatialShape, uv: np.ndarray) -> np.ndarray:
    """(n, 3) object-frame points of chart 0 at ``uv`` (n, 2) (MODEL.md §3.2)."""
    u, v = np.asarray(uv, np.float64).T
    if isinstance(shape, sp.Cylinder):
        r = shape.radius
        return np.stack([r * np.cos(u), r * np.sin(u), v], axis=1)
    a, b, c = _semi_axes(shape)
    return np.stack([a * np.cos(u) * np.cos(v), -b * np.cos(u) * np.sin(v), c * np.sin(u)], 1)


def _semi_axes(shape) -> np.ndarray:
    if isinstance(shape, sp.Sphere):
        return np.full(3, float(shape.radius))
    return np.asarray(shape.semi_axes, np.float64)


def _ellipsoid_closest(axes: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(distance (...), closest point (..., 3))``: the exact signed distance of object
    points ``p`` (..., 3) from the ellipsoid surface and the closest surface point, by
    solving ``x = p a^2 / (a^2 + t)`` on the surface for the Lagrange multiplier ``t``
    (bisection on the monotone ``g(t) = sum (p a / (a^2 + t))^2 - 1`` over
    ``(-a_min^2, ...)``, then Newton). Valid near the surface (every contact point): deep
    inside, the nearest point may lie on the other root branch."""
    a2 = axes**2
    lo = np.full(p.shape[:-1], -np.min(a2) * (1 - 1e-15))
    hi = np.full(p.shape[:-1], np.max(axes) * np.linalg.norm(p, axis=-1) + np.max(a2))

    def g(t):
        return np.sum((p * axes / (a2 + t[..., None])) ** 2, axis=-1) - 1.0

    for _ in range(ELLIPSOID_BISECTIONS):
        mid = 0.5 * (lo + hi)
        positive = g(mid) > 0
        lo = np.where(positive, mid, lo)
        hi = np.where(positive, hi, mid)
        if np.all(hi - lo <= 1e-15 * np.max(a2)):
            break
    t = 0.5 * (lo + hi)
    for _ in range(3):
        dg = -2.0 * np.sum((p * axes) ** 2 / (a2 + t[..., None]) ** 3, axis=-1)
        t = t - g(t) / dg
    x = p * a2 / (a2 + t[..., None])
    level = np.sum((p / axes) ** 2, axis=-1) - 1.0
    return np.sign(level) * np.linalg.norm(p - x, axis=-1), x


def surface_geometry(shape: sp.SpatialShape, p: np.ndarray):
    """``(distance (...), outward normal (..., 3))`` of object-frame points ``p`` (..., 3):
    the signed distance from the contact surface (a cylinder's lateral surface) and the
    outward unit normal at the closest surface point."""
    if isinstance(shape, sp.Sphere):
        return np.linalg.norm(p, axis=-1) - shape.radius, _unit(p)
    if isinstance(shape, sp.Cylinder):
        radial = p * np.array([1.0, 1.0, 0.0])
        return np.linalg.norm(radial, axis=-1) - shape.radius, _unit(radial)
    axes = _semi_axes(shape)
    distance, x = _ellipsoid_closest(axes, p)
    return distance, _unit(x / axes**2)


def object_field(shape: sp.SpatialShape, p: np.ndarray) -> np.ndarray:
    """Signed distance (...) of object-frame points ``p`` (..., 3) from the solid object
    (exact; the ellipsoid's by :func:`_ellipsoid_closest`, where deep inside points fall
    back to the conservative kernel value)."""
    if isinstance(shape, sp.Sphere):
        return np.linalg.norm(p, axis=-1) - shape.radius
    if isinstance(shape, sp.Cylinder):
        radial = np.linalg.norm(p[..., :2], axis=-1) - shape.radius
        axial = np.abs(p[..., 2]) - shape.length / 2
        excess = np.stack([radial, axial], axis=-1)
        outside = np.linalg.norm(np.maximum(excess, 0.0), axis=-1)
        return outside + np.minimum(np.max(excess, axis=-1), 0.0)
    axes = _semi_axes(shape)
    distance, _ = _ellipsoid_closest(axes, p)
    k0 = np.linalg.norm(p / axes, axis=-1)
    deep = k0 < 0.5
    return np.where(deep, np.minimum(distance, -(1 - k0) * np.min(axes)), distance)


# ------------------------------------------------------------------------ obstacle fields


def box_field(obstacle: sp.BoxObstacle):
    center = np.asarray(obstacle.center, np.float64)
    half = np.asarray(obstacle.half_extents, np.float64)
    R = quat_matrices(np.asarray(obstacle.quat))

    def field(p):
        excess = np.abs((p - center) @ R) - half
        outside = np.linalg.norm(np.maximum(excess, 0.0), axis=-1)
        return outside + np.minimum(np.max(excess, axis=-1), 0.0)

    return field


@functools.lru_cache(maxsize=8)
def _mesh_triangles(obstacle: sp.MeshObstacle) -> np.ndarray:
    """(F, 3, 3) the mesh's triangles in the WORLD frame."""
    mesh = load_mesh(obstacle.resolved.name, obstacle.resolved.parent)
    pose = np.asarray(obstacle.pose, np.float64)
    triangles = np.asarray(mesh.triangles, np.float64)
    return triangles @ quat_matrices(pose[3:]).T + pose[:3]


def _winding_numbers(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(P,) generalised winding numbers (solid angles over 4 pi, Van Oosterom and
    Strackee) of closed ``triangles`` (F, 3, 3) around ``points`` (P, 3): +-1 inside, 0
    outside."""
    out = np.empty(len(points))
    step = max(1, 2_000_000 // len(triangles))
    for start in range(0, len(points), step):
        rel = triangles[None] - points[start : start + step, None, None, :]
        a, b, c = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        dots = (
            la * lb * lc
            + np.einsum("pfi,pfi->pf", a, b) * lc
            + np.einsum("pfi,pfi->pf", a, c) * lb
            + np.einsum("pfi,pfi->pf", b, c) * la
        )
        out[start : start + step] = np.sum(2.0 * np.arctan2(det, dots), axis=1) / (4 * np.pi)
    return out


def mesh_field(obstacle: sp.MeshObstacle):
    triangles = _mesh_triangles(obstacle)

    def field(p):
        flat = p.reshape(-1, 3)
        distance = np.empty(len(flat))
        step = max(1, 2_000_000 // len(triangles))
        for start in range(0, len(flat), step):
            chunk = flat[start : start + step]
            distance[start : start + step] = point_triangle_distances(chunk, triangles).min(1)
        inside = np.abs(_winding_numbers(flat, triangles)) > 0.5
        return np.where(inside, -distance, distance).reshape(p.shape[:-1])

    return field


def segment_field_minimum(field, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(...) the least of ``field`` (a signed distance of world points (..., 3)) over the
    segments ``a``-``b`` (..., 3): SEGMENT_SAMPLES evenly spaced seeds, then golden-section
    search within two gaps around the best seed. Exact (to ~1e-10 of the length) for a
    convex set, whose signed distance is convex along a line (boxes, the object shapes,
    convex meshes); for a non-convex mesh a minimum narrower than a gap could be missed."""
    t = np.linspace(0.0, 1.0, SEGMENT_SAMPLES)
    d = b - a
    seeds = field(a[..., None, :] + t[:, None] * d[..., None, :])  # (..., S)
    best = np.argmin(seeds, axis=-1)
    gap = 1.0 / (SEGMENT_SAMPLES - 1)
    lo = np.clip(best * gap - gap, 0.0, 1.0)
    hi = np.clip(best * gap + gap, 0.0, 1.0)
    ratio = (math.sqrt(5.0) - 1.0) / 2.0

    def at(s):
        return field(a + s[..., None] * d)

    x1, x2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    f1, f2 = at(x1), at(x2)
    for _ in range(GOLDEN_ITERATIONS):
        left = f1 < f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        new_x1 = hi - ratio * (hi - lo)
        new_x2 = lo + ratio * (hi - lo)
        f_new = at(np.where(left, new_x1, new_x2))
        x2, f2, x1, f1 = (
            np.where(left, x1, new_x2),
            np.where(left, f1, f_new),
            np.where(left, new_x1, x2),
            np.where(left, f_new, f2),
        )
    return np.minimum(np.min(seeds, axis=-1), np.minimum(f1, f2))


# ------------------------------------------------------------------------ kernels (jitted)


@jax.jit
def _robot_kinematics(robots, q, forces, normals):
    """Per step: every link's world pose (N, L, 4, 4), the bodies' axes (N, B, 2, 3) and
    their ends against the object (N, B, 2, 3), and the joint torques ``sum_t J_c,t^T
    f_t`` (N, J) of the contact forces (``kernels.spatial.robots.joint_torques``: each
    contact ``-tip_radius normal`` from its fingertip centre)."""

    def one(qk, fk, nk):
        poses = kr.link_poses(robots, qk)
        return (
            poses,
            kr.bodies(robots, poses),
            kr.bodies(robots, poses, against_object=True),
            kr.joint_torques(robots, qk, fk, nk),
        )

    return jax.vmap(one)(q, forces, normals)


@jax.jit
def _segment_distances(a0, a1, b0, b1):
    return jax.vmap(sd.segment_segment_distance)(a0, a1, b0, b1)


@jax.jit
def _point_segment_distances(p, a, b):
    return jax.vmap(sd.point_segment_distance)(p, a, b)


def _padded_call(function, *arrays):
    """``function`` on flat arrays padded to a multiple of STEP_BUCKET, cut back."""
    count = len(arrays[0])
    result = function(*(jnp.asarray(tools.pad_steps(np.asarray(x, np.float64))) for x in arrays))
    return np.asarray(result)[:count]


# ------------------------------------------------------------------------ plan frames


@dataclass(frozen=True)
class _Kinematics:
    """The object's and the robots' frames per step (world frame)."""

    R_O: np.ndarray
    """(N, 3, 3) object rotations."""
    p_O: np.ndarray
    """(N, 3) object positions (the COM), m."""
    torques: np.ndarray
    """(N, J) joint torques ``sum_t J_c,t^T f_t`` of the contact forces, N m."""
    R_F: np.ndarray
    """(N, n, 3, 3) fingertip rotations (their tip links')."""
    p_F: np.ndarray
    """(N, n, 3) fingertip sphere centres, m."""
    bodies: np.ndarray
    """(N, B, 2, 3) every body's axis (``reconfig.spatial.robot_model``), m."""
    object_bodies: np.ndarray
    """(N, B, 2, 3) the same, with the ends used against the object, m."""

    @classmethod
    def evaluate(cls, steps: PlanSteps, scene: sc.Scene) -> _Kinematics:
        robots = scene_robots(scene).kernel
        layout = robots.layout
        poses, bodies, object_bodies, torques = (
            np.asarray(x)[: steps.N]
            for x in _robot_kinematics(
                robots,
                jnp.asarray(tools.pad_steps(steps.joints)),
                jnp.asarray(tools.pad_steps(steps.forces)),
                jnp.asarray(tools.pad_steps(steps.normals)),
            )
        )
        tips = poses[:, list(layout.tip_links)]
        return cls(
            R_O=quat_matrices(steps.poses[:, 3:]),
            p_O=steps.poses[:, :3],
            torques=torques,
            R_F=tips[:, :, :3, :3],
            p_F=tips[:, :, :3, 3],
            bodies=bodies,
            object_bodies=object_bodies,
        )


@dataclass(frozen=True)
class _ContactFrames:
    """Each contact point in the object's frame, per step."""

    p_o: np.ndarray
    """(N, n, 3) contact points in the object frame, m."""
    distance: np.ndarray
    """(N, n) their signed distance from the contact surface, m."""
    n_o: np.ndarray
    """(N, n, 3) the true outward normal at each (object frame)."""

    @classmethod
    def of(cls, steps: PlanSteps, scene: sc.Scene, kin: _Kinematics) -> _ContactFrames:
        p_o = np.einsum("kji,knj->kni", kin.R_O, steps.points - kin.p_O[:, None])
        distance, n_o = surface_geometry(scene.object.shape, p_o)
        return cls(p_o=p_o, distance=distance, n_o=n_o)


# ------------------------------------------------------------------------ the checks


def _start_points(scene: sc.Scene) -> np.ndarray:
    """(n, 3) world chart points of the agents' scene ``contact`` at the start pose."""
    start = np.asarray(scene.object.start, np.float64)
    local = chart_points(scene.object.shape, np.array([a.contact for a in scene.agents]))
    return start[:3] + local @ quat_matrices(start[3:]).T


def _motion(steps: PlanSteps, scene: sc.Scene, kin: _Kinematics) -> dict[str, Residual]:
    """Step translation ``|dp_O|`` (m), step rotation (angle of ``R_O,k^T R_O,k+1``,
    rad) and joint steps: per robot, the largest ``|dq_j| - max_step_j`` plus
    ``planner.max_joint_step`` (``max_prismatic_step`` on prismatic joints: the excess
    reads as a revolute joint's step), rad."""
    translation = np.linalg.norm(np.diff(kin.p_O, axis=0), axis=1)
    relative = np.einsum("kji,kjl->kil", kin.R_O[:-1], kin.R_O[1:])
    residuals = tools.motion_residuals(steps, translation, rotation_angles(relative))
    robots = scene_robots(scene)
    limit = np.asarray(robots.kernel.max_step)
    excess = np.abs(np.diff(steps.joints, axis=0)) - limit + scene.planner.max_joint_step
    residuals["joint step"] = Residual(
        _per_robot(robots, excess, np.max), _robot_where(robots, True)
    )
    return residuals


def _per_robot(robots, values: np.ndarray, reduce) -> np.ndarray:
    """(N, R) ``reduce`` of ``values`` (N, J) over each robot's joints."""
    out = np.full((values.shape[0], len(robots.robots)), np.nan)
    for r, entry in enumerate(robots.robots):
        if entry.joints.stop > entry.joints.start:
            out[:, r] = reduce(values[:, entry.joints], axis=1)
    return out


def _robot_where(robots, motion: bool):
    """Where an entry indexed ``(step, robot)`` is: "step k[ (to k + 1)], agent 'a'" for
    a DH arm, "..., robot 'hand'" for a URDF robot."""

    def where(index):
        k, r = int(index[0]), int(index[1])
        step = f"step {k} (to {k + 1})" if motion else f"step {k}"
        entry = robots.robots[r]
        return f"{step}, {'robot' if entry.from_urdf else 'agent'} {entry.name!r}"

    return where


def _limits(steps: PlanSteps, scene: sc.Scene, kin: _Kinematics) -> dict[str, Residual]:
    """ "joint limits": the excess of ``q`` over the limits (the scene's, or a URDF's
    tightened by it), rad or m; "torque limits": with ``forces.torque_limits``,
    ``|tau_j| - max_torque_j`` (``tau = sum_t J_c,t^T f_t``: fingertips sharing a robot's
    joints add up), N m, per robot."""
    robots = scene_robots(scene)
    lower, upper = np.asarray(robots.kernel.lower), np.asarray(robots.kernel.upper)
    over = np.maximum(lower - steps.joints, steps.joints - upper)
    at_step = _robot_where(robots, False)
    torque = np.full((steps.N, len(robots.robots)), np.nan)
    if scene.forces.torque_limits and robots.max_torque is not None:
        excess = np.abs(kin.torques) - robots.max_torque  # inf limits: -inf
        torque = _per_robot(robots, excess, np.max)
        torque[np.isneginf(torque)] = np.nan
    return {
        "joint limits": Residual(_per_robot(robots, over, np.max), at_step),
        "torque limits": Residual(torque, at_step),
    }


def _contact(
    steps: PlanSteps, scene: sc.Scene, kin: _Kinematics, frames: _ContactFrames
) -> dict[str, Residual]:
    """Contact on the object (distance, normal, cylinder band) and fingertip on it."""
    at_step = tools.agent_where(steps.names, motion=False)
    shape = scene.object.shape
    n_world = np.einsum("kij,knj->kni", kin.R_O, frames.n_o)
    if isinstance(shape, sp.Cylinder):
        band = np.abs(frames.p_o[..., 2]) - shape.length / 2
    else:
        band = np.full(frames.distance.shape, np.nan)
    r = np.array([a.tip_radius for a in scene.agents])
    centres = steps.points + r[None, :, None] * steps.normals
    return {
        "contact on object": Residual(np.abs(frames.distance), at_step),
        "contact normal": Residual(np.linalg.norm(steps.normals - n_world, axis=2), at_step),
        "contact on band": Residual(band, at_step),
        "fingertip on contact": Residual(np.linalg.norm(kin.p_F - centres, axis=2), at_step),
    }


def _kinematics(
    steps: PlanSteps, scene: sc.Scene, kin: _Kinematics, frames: _ContactFrames
) -> dict[str, Residual]:
    """Contact kinematics of the motion from step k to k + 1, by the mode of step k: the
    contact's motion on the object from the plan's points, normals and poses alone
    (``p_o``, ``c_o``), the fingertip's rotation from forward kinematics (``R_F``)."""
    in_motion = tools.agent_where(steps.names, motion=True)
    nan = np.full((max(steps.N - 1, 0), len(scene.agents)), np.nan)
    if steps.N < 2:
        fixed = rotation = rolling = spin = sliding = nan
    else:
        R_O, p_o, n_o = kin.R_O, frames.p_o, frames.n_o
        r = np.array([a.tip_radius for a in scene.agents])
        R_rel = np.einsum("kji,knjl->knil", R_O, kin.R_F)  # (N, n, 3, 3)
        c_o = _plan_centres(steps, scene, kin)
        dR = np.einsum("knij,knlj->knil", R_rel[1:], R_rel[:-1])  # R_rel,k+1 R_rel,k^T
        w = rotation_vectors(dR)  # object frame, rad
        turn = r[None] * np.linalg.norm(w, axis=-1)
        dp_o = np.linalg.norm(np.diff(p_o, axis=0), axis=-1)
        # The contact on the fingertip sphere, fingertip frame: -r R_rel^T (plan normal).
        n_plan = np.einsum("kji,knj->kni", R_O, steps.normals)
        p_f = -r[None, :, None] * np.einsum("knji,knj->kni", R_rel, n_plan)
        dp_f = np.linalg.norm(np.diff(p_f, axis=0), axis=-1)
        leaving = steps.modes[:-1]
        n_mid = _unit(n_o[:-1] + n_o[1:])
        # A hand's fingertip may spin about the normal: its turn is the tangential part.
        spin_free = np.array(scene_robots(scene).kernel.layout.spin_free, bool)
        w_spin = np.sum(w * n_mid, -1)
        tangential = np.linalg.norm(w - w_spin[..., None] * n_mid, axis=-1)
        turn = np.where(spin_free[None], r[None] * tangential, turn)
        fixed = np.where(leaving == "fixed", dp_o, np.nan)
        rotation = np.where(leaving == "fixed", turn, np.nan)
        sliding = np.where(leaving == "slide", turn, np.nan)
        slip = np.diff(c_o, axis=0) - r[None, :, None] * np.cross(w, n_mid)
        arc_o = _arc(dp_o, n_o[:-1], n_o[1:])
        arc_f = _arc(dp_f, _unit(p_f[:-1]), _unit(p_f[1:]))
        rolling = np.where(
            leaving == "roll",
            np.maximum(np.linalg.norm(slip, axis=-1), np.abs(arc_o - arc_f)),
            np.nan,
        )
        spin = np.where((leaving == "roll") & ~spin_free[None], r[None] * np.abs(w_spin), np.nan)
    return {
        "fixed kinematics": Residual(fixed, in_motion),
        "fixed rotation": Residual(rotation, in_motion),
        "rolling kinematics": Residual(rolling, in_motion),
        "rolling spin": Residual(spin, in_motion),
        "sliding kinematics": Residual(sliding, in_motion),
    }


def _plan_centres(steps: PlanSteps, scene: sc.Scene, kin: _Kinematics) -> np.ndarray:
    """(N, n, 3) the fingertip centres the plan's contacts imply, ``point + r normal``,
    in the object frame of each step, m (no forward kinematics)."""
    r = np.array([a.tip_radius for a in scene.agents])
    centres = steps.points + r[None, :, None] * steps.normals
    return np.einsum("kji,knj->kni", kin.R_O, centres - kin.p_O[:, None])


def _slips(steps: PlanSteps, scene: sc.Scene, kin: _Kinematics) -> np.ndarray:
    """(N - 1, n, 3) world slip of each contact per motion, m: a sliding fingertip
    translates relative to the object (its rotation is "sliding kinematics"), so every
    material point of it, the one at the contact included, moves by the plan's centre's
    displacement ``c_o,k+1 - c_o,k`` (object frame, :func:`_plan_centres`); projected on
    the tangent plane at step k (the plan's normal), in the world axes of step k."""
    if steps.N < 2:
        return np.zeros((0, len(steps.names), 3))
    c_o = _plan_centres(steps, scene, kin)
    n_o = np.einsum("kji,knj->kni", kin.R_O[:-1], steps.normals[:-1])
    moved = np.diff(c_o, axis=0)
    tangent = moved - np.sum(moved * n_o, -1, keepdims=True) * n_o
    return np.einsum("kij,knj->kni", kin.R_O[:-1], tangent)  # world, m


def _wrenches(steps: PlanSteps, scene: sc.Scene, kin: _Kinematics) -> dict[str, Residual]:
    """External wrench (gravity) and equilibrium about the COM (the object's origin)."""
    expected = external_wrenches(steps.poses, scene)
    lever = steps.points - kin.p_O[:, None]
    moment_sum = np.sum(np.cross(lever, steps.forces), axis=1) + expected[:, 3:]
    return tools.wrench_residuals(steps, expected, np.linalg.norm(moment_sum, axis=1))


def _friction(steps: PlanSteps, scene: sc.Scene, slips: np.ndarray) -> dict[str, Residual]:
    """Normal force, friction per mode and slip direction (``f_t = f - f_n normal``, the
    plan's normal; :func:`slip_direction_excess` against the unit slip, with the
    allowance SLIP_ANGLE_FLOOR + SLIP_TURN_FACTOR times the normal's turn over the step)."""
    f_n = np.sum(steps.forces * steps.normals, axis=-1)
    f_t = steps.forces - f_n[..., None] * steps.normals
    mu = np.array([a.friction for a in scene.agents])[None]
    n_a, n_b = steps.normals[:-1], steps.normals[1:]
    turn = np.arctan2(np.linalg.norm(np.cross(n_a, n_b), axis=-1), np.sum(n_a * n_b, axis=-1))
    allowance = SLIP_ANGLE_FLOOR + SLIP_TURN_FACTOR * turn
    excess = slip_direction_excess(f_t[:-1], mu * np.abs(f_n[:-1]), slips, allowance)
    # Every sliding contact gets its residual (no slip threshold: a slip too short to
    # have a direction is reported by slip_direction_excess itself).
    return tools.friction_residuals(
        steps, scene, f_n, np.linalg.norm(f_t, axis=-1), np.ones(excess.shape), excess, 0.0
    )


def slip_direction_excess(
    f_t: np.ndarray, ray: np.ndarray, slips: np.ndarray, allowance: np.ndarray
) -> np.ndarray:
    """(...) N: how far a sliding contact's tangential force ``f_t`` (..., 3, world) lies
    from the Coulomb ray along its slip, beyond the allowance: ``|f_t - ray s_hat| - ray
    allowance`` with ``ray = mu |f_n|`` (...), N, ``s_hat`` the unit slip of ``slips``
    (..., 3, world, m) and ``allowance`` (...) rad. The force on the object points along
    the agent's slip relative to the object (MODEL.md §2.4; ``reconfig.forces.cone_qp``:
    ``f_t = -mu f_z s_hat``, ``f_z < 0``). A force on the ray ``phi`` off the slip has
    ``|f_t - ray s_hat| = 2 ray sin(phi / 2)``, so it passes (``<= FORCE_TOLERANCE``) up
    to ``phi ~ allowance``; a force off the ray by ``d`` N adds up to ``d``. A slip no
    longer than MIN_SLIP has no direction: the residual is then ``|f_t|``, the whole
    tangential force unexplained (a sliding contact that does not slip is reported)."""
    size = np.linalg.norm(slips, axis=-1)
    moving = size > MIN_SLIP
    s_hat = slips / np.where(moving, size, 1.0)[..., None]
    off = np.linalg.norm(f_t - ray[..., None] * s_hat, axis=-1) - ray * allowance
    return np.where(moving, off, np.linalg.norm(f_t, axis=-1))


# ------------------------------------------------------------------------ collisions


def _collisions(steps: PlanSteps, scene: sc.Scene, kin: _Kinematics) -> dict[str, Residual]:
    """The collision checks: ``planner.clearance - distance``, m, per body
    (``reconfig.spatial.robot_model``: its names in the where-strings)."""
    robots = scene_robots(scene)
    layout = robots.kernel.layout
    radii = np.asarray(robots.kernel.body_radius, np.float64)
    names = robots.body_names
    clearance = scene.planner.clearance
    pairs = list(layout.body_pairs)
    on_object = list(layout.object_bodies)

    def pair_where(index):
        i, j = pairs[int(index[1])]
        return f"step {int(index[0])}, {names[i]} and {names[j]}"

    def obstacle_where(index):
        k, b, m = (int(x) for x in index)
        return f"step {k}, {names[b]}, obstacle {m}"

    def object_where(index):
        return f"step {int(index[0])}, {names[on_object[int(index[1])]]}"

    return {
        "collision: agent-agent": Residual(
            clearance - _pair_distances(kin.bodies, radii, pairs), pair_where
        ),
        "collision: agent-obstacle": Residual(
            clearance - _body_obstacle_distances(kin.bodies, radii, scene), obstacle_where
        ),
        "collision: agent-object": Residual(
            clearance - _body_object_distances(kin, radii, on_object, scene), object_where
        ),
        "collision: object-obstacle": Residual(
            clearance - _object_obstacle_distances(scene, kin),
            lambda index: f"step {int(index[0])}, obstacle {int(index[1])}",
        ),
    }


def _swept_collisions(steps: PlanSteps, scene: sc.Scene) -> Residual:
    """The collision checks between the steps: :func:`_collisions` at the samples of
    ``reconfig.spatial.swept_collisions`` (joints linear, the object along its screw)."""
    return swept_motion.swept_residual(
        steps,
        swept.motion_samples(steps, scene),
        lambda at: _collisions(at, scene, _Kinematics.evaluate(at, scene)),
    )


def _pair_distances(bodies: np.ndarray, radii: np.ndarray, pairs) -> np.ndarray:
    """(N, P) the distance between the bodies of each pair (exact segment distances), m."""
    N = len(bodies)
    if not pairs:
        return np.zeros((N, 0))
    i, j = (np.array(x) for x in zip(*pairs, strict=True))
    A, B = bodies[:, i], bodies[:, j]  # (N, P, 2, 3)
    d = _padded_call(
        _segment_distances,
        A[..., 0, :].reshape(-1, 3),
        A[..., 1, :].reshape(-1, 3),
        B[..., 0, :].reshape(-1, 3),
        B[..., 1, :].reshape(-1, 3),
    ).reshape(N, len(pairs))
    return d - radii[i][None] - radii[j][None]


def _body_obstacle_distances(bodies: np.ndarray, radii: np.ndarray, scene: sc.Scene):
    """(N, B, M) the distance of each body to each obstacle, m."""
    obstacles = scene.environment.obstacles
    N, B = bodies.shape[:2]
    out = np.full((N, B, len(obstacles)), np.nan)
    for m, obstacle in enumerate(obstacles):
        if isinstance(obstacle, sp.SphereObstacle):
            centre = np.broadcast_to(np.asarray(obstacle.center, np.float64), (N, B, 3))
            d = _padded_call(
                _point_segment_distances,
                centre.reshape(-1, 3),
                bodies[..., 0, :].reshape(-1, 3),
                bodies[..., 1, :].reshape(-1, 3),
            ).reshape(N, B)
            d = d - obstacle.radius
        else:
            field = (
                box_field(obstacle)
                if isinstance(obstacle, sp.BoxObstacle)
                else mesh_field(obstacle)
            )
            d = segment_field_minimum(field, bodies[..., 0, :], bodies[..., 1, :])
        out[:, :, m] = d - radii[None]
    return out


def _body_object_distances(kin: _Kinematics, radii, on_object, scene: sc.Scene) -> np.ndarray:
    """(N, B') the distance of each body but the fingertips to the object (a DH arm's
    last link stops a tip radius short of the fingertip centre), m."""
    shape = scene.object.shape
    axes = kin.object_bodies[:, on_object]  # (N, B', 2, 3)
    local = np.einsum("kji,kasj->kasi", kin.R_O, axes - kin.p_O[:, None, None])
    d = segment_field_minimum(lambda p: object_field(shape, p), local[..., 0, :], local[..., 1, :])
    return d - radii[on_object][None]


def _object_obstacle_distances(scene: sc.Scene, kin: _Kinematics) -> np.ndarray:
    """(N, M) the object's distance to each obstacle: a sphere exactly against sphere and
    box obstacles, otherwise the least over OBJECT_SAMPLES surface points, m."""
    shape, obstacles, p_O = scene.object.shape, scene.environment.obstacles, kin.p_O
    object_distance = np.full((len(p_O), len(obstacles)), np.nan)
    samples = None
    for m, obstacle in enumerate(obstacles):
        if isinstance(shape, sp.Sphere) and isinstance(obstacle, sp.SphereObstacle):
            centre = np.asarray(obstacle.center, np.float64)
            d = np.linalg.norm(p_O - centre, axis=1) - obstacle.radius - shape.radius
        elif isinstance(shape, sp.Sphere) and isinstance(obstacle, sp.BoxObstacle):
            d = box_field(obstacle)(p_O) - shape.radius
        else:
            if samples is None:
                name, dims = _shape_dims(shape)
                local = surface_samples(name, dims, OBJECT_SAMPLES)
                samples = np.einsum("kij,sj->ksi", kin.R_O, local) + p_O[:, None]
            if isinstance(obstacle, sp.SphereObstacle):
                centre = np.asarray(obstacle.center, np.float64)
                values = np.linalg.norm(samples - centre, axis=-1) - obstacle.radius
            elif isinstance(obstacle, sp.BoxObstacle):
                values = box_field(obstacle)(samples)
            else:
                values = mesh_field(obstacle)(samples)
            d = values.min(axis=1)
        object_distance[:, m] = d
    return object_distance


def _arc(chord: np.ndarray, n_a: np.ndarray, n_b: np.ndarray) -> np.ndarray:
    """Arc lengths (m) of chords ``chord`` whose ends have unit normals ``n_a``, ``n_b``:
    ``chord (theta / 2) / sin(theta / 2)``, ``theta`` the angle between the normals (exact
    on a circle; the curvature's variation along the arc enters at third order)."""
    half = 0.5 * np.arctan2(np.linalg.norm(np.cross(n_a, n_b), axis=-1), np.sum(n_a * n_b, axis=-1))
    return chord * np.where(half > 1e-8, half / np.where(half > 1e-8, np.sin(half), 1.0), 1.0)


def _shape_dims(shape: sp.SpatialShape) -> tuple[str, dict]:
    if isinstance(shape, sp.Sphere):
        return "sphere", {"radius": shape.radius}
    if isinstance(shape, sp.Ellipsoid):
        return "ellipsoid", {"semi_axes": shape.semi_axes}
    return "cylinder", {"radius": shape.radius, "length": shape.length}
