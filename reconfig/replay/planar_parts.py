"""A planar scene as MJCF pieces, and a planar plan lifted into MuJoCo's 3-D world.

The object is a prism of ``settings.planar_thickness`` extruded from its outline (a disc
is MuJoCo's cylinder; an ellipse or a rounded polygon a convex mesh of
:data:`OUTLINE_POINTS` boundary points), with the planner's mass and centre of mass
(``reconfig.planar.model.mass_properties``) and the prism's inertia. How it is held:

- ``support_friction > 0`` (a horizontal table, in-plane gravity zero): the prism on
  slide x, slide y, slide z and hinge z joints (it cannot tip) under
  ``-STANDARD_GRAVITY`` along ``z``, resting on the plane ``z = 0`` through one small
  foot sphere under its centre of mass whose contact has torsional friction
  (``condim = 4``) with coefficients ``(mu_O, mu_O, mu_O c)``, ``c`` the planner's
  limit-surface mean distance. With elliptic cones MuJoCo then bounds the table's
  wrench by ``(f / (mu_O N))^2 + (m / (mu_O c N))^2 <= 1``, ``N = m g``: the planner's
  ellipsoidal limit surface (MODEL.md §5) exactly. (A prism resting on its whole face
  would put MuJoCo's few contact points at the outline's corners, whose friction moment
  is larger than the uniform pressure the planner assumes.) The plane of motion is
  ``z = h/2``.
- otherwise (a vertical plane, or no support): slide x, slide y and hinge z joints, the
  scene's in-plane gravity as MuJoCo's gravity; the plane of motion is ``z = 0``.

Obstacles are prisms of their polygons (convex meshes), taller than the object.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from kernels.planar import shapes as planar_shapes
from kernels.planar.contact import STANDARD_GRAVITY
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.planar import model as planar_model
from reconfig.planar import scene as planar_scene
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.replay.scene_parts import (
    PlanInWorld,
    WorldParts,
    contact_arrays,
    numbers,
    wxyz_of_rotation,
)

FOOT_RADIUS = 0.001
"""m: the sphere under a table object's COM that carries its weight and table friction."""
OUTLINE_POINTS = 240
"""Boundary points of an ellipse's or a rounded polygon's mesh outline."""


def on_table(scene: sc.Scene) -> bool:
    """Whether the object slides on a horizontal table (support friction, no in-plane
    gravity); :class:`ReconfigError` for a support with in-plane gravity (an incline)."""
    environment = scene.environment
    tilted = any(g != 0.0 for g in environment.gravity)
    if environment.support_friction > 0 and tilted:
        raise ReconfigError(
            "the replay models support friction only on a horizontal table: got "
            f"support_friction = {environment.support_friction:g} with in-plane gravity "
            f"{list(environment.gravity)}; allowed: support_friction = 0, or gravity [0, 0]"
        )
    return environment.support_friction > 0


def plane_height(scene: sc.Scene, settings: ReplaySettings) -> float:
    """m: MuJoCo's ``z`` of the plane of motion (the object's mid-height)."""
    return 0.5 * settings.planar_thickness if on_table(scene) else 0.0


def _outline(shape) -> jnp.ndarray:
    u = jnp.arange(OUTLINE_POINTS) * (planar_shapes.parameter_period(shape) / OUTLINE_POINTS)
    return jax.vmap(lambda ui: planar_shapes.boundary(shape, ui).point)(u)


def outline(obj: planar_scene.PlanarObject) -> np.ndarray:
    """(OUTLINE_POINTS, 2) m: points along the object's boundary, object frame, CCW."""
    return np.asarray(planar_model.evaluate(_outline, planar_model.object_shape(obj.shape)))


def prism_inertia(points: np.ndarray, com: np.ndarray, mass: float, height: float) -> np.ndarray:
    """(3, 3) kg m^2: inertia about ``com`` (object frame, in-plane) of a uniform prism of
    the polygon ``points`` (CCW, m), ``height`` m thick, ``mass`` kg."""
    p = np.asarray(points, np.float64) - com
    x0, y0 = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    cross = x0 * y1 - x1 * y0
    area = cross.sum() / 2
    xx = (cross * (x0 * x0 + x0 * x1 + x1 * x1)).sum() / 12  # integral of x^2 dA
    yy = (cross * (y0 * y0 + y0 * y1 + y1 * y1)).sum() / 12
    xy = (cross * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0)).sum() / 24
    density = mass / area
    extra = mass * height * height / 12
    return np.array(
        [
            [density * yy + extra, -density * xy, 0.0],
            [-density * xy, density * xx + extra, 0.0],
            [0.0, 0.0, density * (xx + yy)],
        ]
    )


def _prism_mesh(name: str, polygon: np.ndarray, half_height: float) -> str:
    polygon = np.asarray(polygon, np.float64)
    bottom = np.c_[polygon, np.full(len(polygon), -half_height)]
    top = np.c_[polygon, np.full(len(polygon), half_height)]
    return f'<mesh name="{name}" vertex="{numbers(np.r_[bottom, top].ravel())}"/>'


def world_parts(scene: sc.Scene, settings: ReplaySettings, start: np.ndarray) -> WorldParts:
    """The MJCF pieces of a planar scene, the object at plan pose ``start`` (x, y, theta)."""
    obj = scene.object
    thickness = settings.planar_thickness
    z0 = plane_height(scene, settings)
    mass = planar_model.mass_properties(obj)
    boundary = outline(obj)
    inertia = prism_inertia(boundary, mass.com_object, obj.mass, thickness)
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], 0.0, 0.0]
    assets = []
    if isinstance(obj.shape, planar_scene.Disc):
        geom = f'type="cylinder" size="{numbers([obj.shape.radius, thickness / 2])}"'
    else:
        assets.append(_prism_mesh("object_outline", boundary, thickness / 2))
        geom = 'type="mesh" mesh="object_outline"'
    rotation = _turn(start[2])
    table = on_table(scene)
    joints = (
        '<joint name="x" type="slide" axis="1 0 0"/>'
        '<joint name="y" type="slide" axis="0 1 0"/>'
        + ('<joint name="z" type="slide" axis="0 0 1"/>' if table else "")
        + '<joint name="theta" type="hinge" axis="0 0 1"/>'
    )
    foot = ""
    if table:
        centre = [*mass.com_object, -thickness / 2 + FOOT_RADIUS]
        foot = f'<geom name="foot" type="sphere" size="{FOOT_RADIUS!r}" pos="{numbers(centre)}"/>'

    body = (
        f'<body name="object" pos="{numbers([start[0], start[1], z0])}" '
        f'quat="{numbers(wxyz_of_rotation(rotation))}">{joints}'
        f'<inertial pos="{numbers([*mass.com_object, 0.0])}" mass="{obj.mass!r}" '
        f'fullinertia="{numbers(full)}"/>'
        f'<geom name="object" {geom}/>{foot}</body>'
    )
    statics, pairs, support = [], [], ""
    if table:
        statics.append('<geom name="support" type="plane" size="0 0 1"/>')
        mu_o = float(scene.environment.support_friction)
        friction = [mu_o, mu_o, mu_o * float(mass.mean_distance), 0.0, 0.0]
        support = (
            f'<pair geom1="foot" geom2="support" condim="4" friction="{numbers(friction)}" '
            f'solref="{settings.support_timeconst!r} 1"/>'
        )
    for k, obstacle in enumerate(scene.environment.obstacles):
        name = f"obstacle_{k}"
        assets.append(_prism_mesh(name, obstacle.vertices, thickness))
        statics.append(f'<geom name="{name}" type="mesh" mesh="{name}" pos="0 0 {z0!r}"/>')
        pairs.append((name, settings.obstacle_friction))
    gravity = (0.0, 0.0, -STANDARD_GRAVITY) if table else (*scene.environment.gravity, 0.0)
    how = (
        f"prism on x, y, z slides and a z hinge, on a table z = 0 through a foot under "
        f"its COM (friction {scene.environment.support_friction:g}, torsional "
        f"{scene.environment.support_friction * float(mass.mean_distance):.3g} m: the "
        f"planner's limit surface), gravity {STANDARD_GRAVITY:g} m/s^2 down"
        if table
        else "prism on slide x, slide y, hinge z joints, the scene's in-plane gravity"
    )
    return WorldParts(
        assets="".join(assets),
        object_body=body,
        static_geoms="".join(statics),
        object_pairs=tuple(pairs),
        support_pair=support,
        gravity=tuple(float(g) for g in gravity),
        description=f"planar object as a {thickness:g} m thick {how}",
    )


def _turn(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def plan_in_world(plan: dict, scene: sc.Scene, settings: ReplaySettings) -> PlanInWorld:
    """A planar plan's steps in MuJoCo's frame: the plane of motion at the object's
    mid-height, angles about ``+z``."""
    z0 = plane_height(scene, settings)
    poses = np.array([s["object_pose"] for s in plan["steps"]], np.float64)
    points, normals, forces, modes = contact_arrays(plan)

    def lift(a, z):
        return np.concatenate([a, np.full(a.shape[:-1] + (1,), z)], axis=-1)

    return PlanInWorld(
        positions=lift(poses[:, :2], z0),
        rotations=np.stack([_turn(t) for t in poses[:, 2]]),
        points=lift(points, z0),
        normals=lift(normals, 0.0),
        forces=lift(forces, 0.0),
        modes=modes,
    )
