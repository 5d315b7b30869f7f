"""The scene's bodies as kernel models, and NumPy-in, NumPy-out host wrappers.

The physics lives once, in ``kernels/``; this module only converts scene dataclasses
into kernel pytrees (float64 on the host) and evaluates kernels for host code: the
checker, the figures and the planner's set-up. Points and poses are in the world frame
unless a name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from kernels.planar import arm as planar_arm
from kernels.planar import contact as planar_contact
from kernels.planar import energy as planar_energy
from kernels.planar import rollout as planar_rollout
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.planar import scene as planar_scene

# ---------------------------------------------------------------- host evaluation


@lru_cache(maxsize=64)
def _jitted(function):
    return jax.jit(function)


def to_numpy(tree):
    """A pytree of JAX arrays as NumPy arrays."""
    return jax.tree_util.tree_map(np.asarray, tree)


def cast_floats(tree, dtype):
    """A pytree with every floating-point leaf as ``dtype`` (integers kept), as JAX arrays."""

    def one(x):
        x = jnp.asarray(x)
        return x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x

    return jax.tree_util.tree_map(one, tree)


def evaluate(function, *args):
    """``function(*args)`` jitted once per function (and argument structure), as NumPy."""
    return to_numpy(_jitted(function)(*args))


def object_shape(
    shape: planar_scene.Disc | planar_scene.Ellipse | planar_scene.RoundedPolygon,
) -> planar_shapes.Shape:
    """The kernel shape of a scene object's shape (object frame, float64)."""
    if isinstance(shape, planar_scene.Disc):
        return planar_shapes.Disc(jnp.asarray(shape.radius, jnp.float64))
    if isinstance(shape, planar_scene.Ellipse):
        a, b = shape.semi_axes
        return planar_shapes.Ellipse(jnp.asarray(a, jnp.float64), jnp.asarray(b, jnp.float64))
    if isinstance(shape, planar_scene.RoundedPolygon):
        return planar_shapes.rounded_polygon(
            np.asarray(shape.vertices, np.float64), float(shape.corner_radius)
        )
    raise TypeError(f"unknown shape {type(shape).__name__}")


def arm_model(agent: planar_scene.PlanarArmSpec) -> planar_arm.PlanarArm:
    """The kernel model of a planar arm (float64)."""
    return planar_arm.planar_arm(
        agent.base,
        agent.links,
        agent.joint_limits,
        agent.tip_radius,
        agent.link_radius,
        dtype=jnp.float64,
    )


def obstacle_polygons(environment: planar_scene.Environment) -> list[np.ndarray]:
    """Each obstacle's vertices ``(V, 2)``, world frame, CCW."""
    return [np.asarray(o.vertices, np.float64) for o in environment.obstacles]


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a planar object of uniform density."""

    mass: float
    """kg."""
    area: float
    """m^2."""
    com_object: np.ndarray
    """(2,) centre of mass in the object frame, m (zero for a disc or an ellipse)."""
    mean_distance: float
    """Mean distance of the support area from the COM, m (limit surface, MODEL.md §5)."""


def _shape_moments(shape: planar_shapes.Shape):
    return (
        planar_shapes.area(shape),
        planar_shapes.centroid(shape),
        planar_shapes.mean_distance_from_centroid(shape),
    )


def mass_properties(obj: planar_scene.PlanarObject) -> MassProperties:
    """Area, COM and limit-surface mean distance of the object."""
    area, com, mean_distance = evaluate(_shape_moments, object_shape(obj.shape))
    return MassProperties(float(obj.mass), float(area), com, float(mean_distance))


def com_world(T_world_object: np.ndarray, com_object: np.ndarray) -> np.ndarray:
    """The COM in the world frame for object pose ``(x, y, theta)``."""
    c, s = np.cos(T_world_object[2]), np.sin(T_world_object[2])
    return np.asarray(T_world_object[:2]) + np.array([[c, -s], [s, c]]) @ com_object


def contact_frame(T_world_object, shape: planar_shapes.Shape, u: float):
    """World contact point, outward normal and tangent at boundary parameter ``u``."""
    return evaluate(
        planar_contact.contact_frame, jnp.asarray(T_world_object, jnp.float64), shape, u
    )


def forward_kinematics(arm: planar_arm.PlanarArm, q):
    """Joint positions ``(L+1, 2)`` (base, joints, fingertip centre) and tip pose (3,)."""
    return evaluate(planar_arm.forward_kinematics, arm, jnp.asarray(q, jnp.float64))


def stacked_arms(agents) -> planar_arm.PlanarArm:
    """The agents' arm models stacked along a leading agent axis (for the rollout).

    The rollout needs one link count for every agent; a scene mixing link counts gets a
    clear error naming them.
    """
    counts = sorted({len(a.links) for a in agents})
    if len(counts) != 1:
        raise ReconfigError(
            f"agents have different numbers of links {counts}; the planner needs one link "
            "count for every agent"
        )
    models = [arm_model(a) for a in agents]
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *models)


def pad_polygon(vertices: np.ndarray, count: int) -> np.ndarray:
    """(count, 2) the convex CCW polygon ``vertices`` with points added evenly along its
    closing edge (last vertex to first): the same polygon, with more vertices. Repeated
    vertices would make zero-length edges, whose normals are undefined (NaN distances)."""
    vertices = np.asarray(vertices, np.float64)
    extra = count - len(vertices)
    if extra <= 0:
        return vertices
    fractions = np.arange(1, extra + 1)[:, None] / (extra + 1)
    inserted = vertices[-1] + fractions * (vertices[0] - vertices[-1])
    return np.concatenate([vertices, inserted])


def segment(scene: sc.Scene, T_start, T_end) -> planar_rollout.Segment:
    """The rollout's fixed data for the object moving from ``T_start`` to ``T_end``."""
    polygons = obstacle_polygons(scene.environment)
    if polygons:
        most = max(len(v) for v in polygons)
        padded = [pad_polygon(v, most) for v in polygons]
        obstacles = jnp.asarray(np.stack(padded))
    else:
        obstacles = jnp.zeros((0, 3, 2))
    return planar_rollout.Segment(
        object_shape(scene.object.shape),
        jnp.asarray(T_start, jnp.float64),
        jnp.asarray(T_end, jnp.float64),
        stacked_arms(scene.agents),
        obstacles,
    )


def force_model(scene: sc.Scene, lever: float | None = None) -> planar_energy.ForceModel:
    """The energy's force model of a scene (float64). ``lever`` (m) scales the torque row
    of equilibrium to newtons; by default the object's mean distance from its COM."""
    mass = mass_properties(scene.object)
    return planar_energy.ForceModel(
        mass=jnp.asarray(mass.mass),
        com_object=jnp.asarray(mass.com_object),
        gravity=jnp.asarray(scene.environment.gravity, jnp.float64),
        support_friction=jnp.asarray(scene.environment.support_friction, jnp.float64),
        mean_distance=jnp.asarray(mass.mean_distance),
        mu=jnp.asarray([a.friction for a in scene.agents], jnp.float64),
        holding_mu=jnp.asarray(
            [(1.0 - scene.forces.target_margin) * a.friction for a in scene.agents], jnp.float64
        ),
        weight_floor=jnp.asarray(scene.forces.min_normal_force / 2, jnp.float64),
        lever=jnp.asarray(mass.mean_distance if lever is None else lever, jnp.float64),
    )
