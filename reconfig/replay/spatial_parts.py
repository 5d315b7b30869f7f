"""A spatial scene as MJCF pieces, and a spatial plan in MuJoCo's frame (the same frame).

The object is a free body, its shape as MuJoCo's primitive (sphere, ellipsoid, cylinder
about its z axis), with the mass and inertia the planner uses
(``reconfig.spatial.grasp_check.object_mass_properties``). Obstacles: boxes and spheres
as primitives, meshes from their files (MuJoCo collides with a mesh's convex hull).
"""

from __future__ import annotations

import numpy as np

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.replay.scene_parts import (
    PlanInWorld,
    WorldParts,
    contact_arrays,
    numbers,
)
from reconfig.spatial import scene as spatial_scene
from reconfig.spatial.grasp_check import object_mass_properties


def _shape_geom(shape) -> str:
    if isinstance(shape, spatial_scene.Sphere):
        return f'type="sphere" size="{shape.radius!r}"'
    if isinstance(shape, spatial_scene.Ellipsoid):
        return f'type="ellipsoid" size="{numbers(shape.semi_axes)}"'
    if isinstance(shape, spatial_scene.Cylinder):
        return f'type="cylinder" size="{numbers([shape.radius, shape.length / 2])}"'
    raise ReconfigError(f"the replay has no MuJoCo shape for {type(shape).__name__}")


def _obstacle(k: int, obstacle) -> tuple[str, str]:
    """``(asset XML, geom XML)`` of obstacle ``k``."""
    name = f"obstacle_{k}"
    if isinstance(obstacle, spatial_scene.BoxObstacle):
        return "", (
            f'<geom name="{name}" type="box" pos="{numbers(obstacle.center)}" '
            f'quat="{numbers(obstacle.quat)}" size="{numbers(obstacle.half_extents)}"/>'
        )
    if isinstance(obstacle, spatial_scene.SphereObstacle):
        return "", (
            f'<geom name="{name}" type="sphere" pos="{numbers(obstacle.center)}" '
            f'size="{obstacle.radius!r}"/>'
        )
    if isinstance(obstacle, spatial_scene.MeshObstacle):
        pose = obstacle.pose
        return f'<mesh name="{name}" file="{obstacle.resolved.resolve()}"/>', (
            f'<geom name="{name}" type="mesh" mesh="{name}" pos="{numbers(pose[:3])}" '
            f'quat="{numbers(pose[3:])}"/>'
        )
    raise ReconfigError(f"the replay has no MuJoCo geom for {type(obstacle).__name__}")


def world_parts(scene: sc.Scene, settings: ReplaySettings, start: np.ndarray) -> WorldParts:
    """The MJCF pieces of a spatial scene, the object at plan pose ``start``
    (x, y, z, qw, qx, qy, qz)."""
    mass = object_mass_properties(scene)
    inertia = mass.inertia
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2]]
    full.append(inertia[1, 2])
    body = (
        f'<body name="object" pos="{numbers(start[:3])}" quat="{numbers(start[3:])}">'
        f'<freejoint/><inertial pos="{numbers(mass.com)}" mass="{mass.mass!r}" '
        f'fullinertia="{numbers(full)}"/>'
        f'<geom name="object" {_shape_geom(scene.object.shape)}/></body>'
    )
    assets, geoms, pairs = [], [], []
    for k, obstacle in enumerate(scene.environment.obstacles):
        asset, geom = _obstacle(k, obstacle)
        assets.append(asset)
        geoms.append(geom)
        pairs.append((f"obstacle_{k}", settings.obstacle_friction))
    return WorldParts(
        assets="".join(assets),
        object_body=body,
        static_geoms="".join(geoms),
        object_pairs=tuple(pairs),
        gravity=tuple(float(g) for g in scene.environment.gravity),
        description="spatial object as a free body; obstacles static (meshes: convex hulls)",
    )


def plan_in_world(plan: dict, scene: sc.Scene, settings: ReplaySettings) -> PlanInWorld:
    """A spatial plan's steps: already in MuJoCo's world frame."""
    from scipy.spatial.transform import Rotation

    poses = np.array([s["object_pose"] for s in plan["steps"]], np.float64)
    points, normals, forces, modes = contact_arrays(plan)
    rotations = Rotation.from_quat(poses[:, [4, 5, 6, 3]]).as_matrix()
    return PlanInWorld(poses[:, :3], rotations, points, normals, forces, modes)
