"""A spatial scene as the arrays of the spatial kernels (``kernels.spatial.rollout``).

:func:`obstacles` packs boxes, spheres and meshes (a signed-distance grid each,
``reconfig.spatial.mesh``), :func:`segment` builds one segment's
:class:`~kernels.spatial.rollout.SpatialSegment` between two object poses (the robots
from ``reconfig.spatial.robot_model``), and :func:`external_wrenches` is gravity at the
COM (world frame, N and N m). Mesh grids are built once per scene and kept.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se3
from kernels.spatial import rollout as spatial_rollout
from kernels.spatial import surfaces as ss
from reconfig.config import scene as sc
from reconfig.spatial import scene as sp
from reconfig.spatial.mesh import distance_grid, load_mesh, surface_samples
from reconfig.spatial.robot_model import scene_robots

OBJECT_SAMPLES = 96  # object surface points checked against obstacles
FAR = 1e3  # m: where the dummy of an empty obstacle kind sits


def object_surface(shape: sp.SpatialShape, dtype=jnp.float64):
    """The object's surface for the contact kernels."""
    if isinstance(shape, sp.Sphere):
        return ss.Sphere(jnp.asarray(shape.radius, dtype))
    if isinstance(shape, sp.Ellipsoid):
        return ss.Ellipsoid(jnp.asarray(shape.semi_axes, dtype))
    return ss.Cylinder(jnp.asarray(shape.radius, dtype))


def half_length(shape: sp.SpatialShape) -> float:
    """m: the cylinder's half length (contacts stay within it); infinite otherwise."""
    return shape.length / 2 if isinstance(shape, sp.Cylinder) else float("inf")


def bounding_radius(shape: sp.SpatialShape) -> float:
    """m: the largest distance of an object point from its frame origin."""
    if isinstance(shape, sp.Sphere):
        return shape.radius
    if isinstance(shape, sp.Ellipsoid):
        return max(shape.semi_axes)
    return float(np.hypot(shape.radius, shape.length / 2))


def shape_dims(shape: sp.SpatialShape) -> tuple[str, dict]:
    """``(shape name, its scene-file keys)``, e.g. ``("sphere", {"radius": 0.05})``."""
    if isinstance(shape, sp.Sphere):
        return "sphere", {"radius": shape.radius}
    if isinstance(shape, sp.Ellipsoid):
        return "ellipsoid", {"semi_axes": shape.semi_axes}
    return "cylinder", {"radius": shape.radius, "length": shape.length}


def object_points(shape: sp.SpatialShape, count: int = OBJECT_SAMPLES) -> np.ndarray:
    """(count, 3) points on the object's surface, object frame, m."""
    name, dims = shape_dims(shape)
    return surface_samples(name, dims, count)


@functools.lru_cache(maxsize=8)
def _mesh_grids(meshes: tuple[sp.MeshObstacle, ...]):
    return tuple(
        distance_grid(load_mesh(m.resolved.name, m.resolved.parent), m.pose) for m in meshes
    )


def obstacles(scene: sc.Scene, dtype=jnp.float64) -> spatial_rollout.Obstacles:
    """The scene's obstacles as kernel arrays."""
    items = scene.environment.obstacles
    boxes = [o for o in items if isinstance(o, sp.BoxObstacle)]
    balls = [o for o in items if isinstance(o, sp.SphereObstacle)]
    meshes = tuple(o for o in items if isinstance(o, sp.MeshObstacle))
    box_center = np.array([b.center for b in boxes] or [[FAR, FAR, FAR]])
    box_half = np.array([b.half_extents for b in boxes] or [[1e-3] * 3])
    box_R = np.stack(
        [np.asarray(se3.quat_to_matrix(jnp.asarray(b.quat))) for b in boxes] or [np.eye(3)]
    )
    sphere_center = np.array([b.center for b in balls] or [[FAR, FAR, -FAR]])
    sphere_radius = np.array([b.radius for b in balls] or [1e-3])
    grids = tuple(
        jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), g) for g in _mesh_grids(meshes)
    )
    return spatial_rollout.Obstacles(
        *(jnp.asarray(x, dtype) for x in (box_center, box_half, box_R, sphere_center)),
        jnp.asarray(sphere_radius, dtype),
        grids,
    )


def external_wrenches(scene: sc.Scene, poses) -> np.ndarray:
    """(S, 6) gravity's wrench ``(f, tau)`` about the COM per step, world, N and N m."""
    poses = np.asarray(poses)
    force = scene.object.mass * np.asarray(scene.environment.gravity, np.float64)
    return np.broadcast_to(np.r_[force, 0.0, 0.0, 0.0], (poses.shape[0], 6)).copy()


def segment_poses(start, target, steps: int) -> np.ndarray:
    """(steps+1, 7) poses from ``start`` to ``target`` (linear position, slerp)."""
    f = np.linspace(0.0, 1.0, steps + 1)
    a, b = jnp.asarray(start, jnp.float64), jnp.asarray(target, jnp.float64)
    return np.asarray(jax.vmap(lambda t: se3.interpolate(a, b, t))(jnp.asarray(f)))


def segment(scene: sc.Scene, poses, dtype=jnp.float64) -> spatial_rollout.SpatialSegment:
    """One segment through the object poses ``poses`` (K+1, 7)."""
    shape = scene.object.shape
    agents = scene.agents
    return spatial_rollout.SpatialSegment(
        poses=jnp.asarray(poses, dtype),
        robots=scene_robots(scene).kernel.astype(dtype),
        finger=ss.Sphere(jnp.asarray([a.tip_radius for a in agents], dtype)),
        surface=object_surface(shape, dtype),
        half_length=jnp.asarray(min(half_length(shape), FAR), dtype),
        mu=jnp.asarray([a.friction for a in agents], dtype),
        holding_mu=jnp.asarray(
            [(1.0 - scene.forces.target_margin) * a.friction for a in agents], dtype
        ),
        w_ext=jnp.asarray(external_wrenches(scene, poses), dtype),
        obstacles=obstacles(scene, dtype),
        object_points=jnp.asarray(object_points(shape), dtype),
        clearance=jnp.asarray(scene.planner.clearance, dtype),
    )
