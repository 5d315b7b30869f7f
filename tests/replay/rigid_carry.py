"""Hand-built "rigid carry" plans: the start grasp's contacts carried rigidly with the
object along a short motion, every contact fixed, generous normal forces.

Spatial (:func:`spatial_rigid_carry`): ``examples/spatial-sphere.toml``'s three equator
contacts (normals horizontal, 120 degrees apart), each pushing ``normal`` N inward and
carrying a third of the weight upward (tangential): the forces are in equilibrium
(their normals sum to zero, the weight shares balance gravity, no torque). Planar
(:func:`planar_rigid_carry`): ``examples/three-arms-ellipse.toml`` on its table, normal
forces only (the table's friction is left to the replay's tangential tracking: the
replay feeds the planned normal force forward and tracks the path across it, so
equilibrium of the written forces is not needed). Contact points and normals come from
the shapes' closed forms here, not from the project's code.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from reconfig.config.loading import load_scene
from reconfig.io.plan_file import write_plan
from tests.paths import EXAMPLES

SPHERE_SCENE = EXAMPLES / "spatial-sphere.toml"
ELLIPSE_SCENE = EXAMPLES / "three-arms-ellipse.toml"


def _document(scene, poses, steps) -> dict:
    return {
        "format": "reconfig-plan/1",
        "scene": scene.name,
        "scene_sha256": scene.sha256,
        "dimension": scene.dimension,
        "status": "solved",
        "message": "",
        "seed": 0,
        "subgoals": [list(poses[0]), list(poses[-1])],
        "steps": steps,
        "stats": {},
        "scene_file": str(Path(scene.source).resolve()),
    }


def _contact(agent, point, normal, force) -> dict:
    return {
        "agent": agent.name,
        "mode": "fixed",
        "q": [0.0] * len(agent.links),
        "point": [float(x) for x in point],
        "normal": [float(x) for x in normal],
        "force": [float(x) for x in force],
    }


def spatial_rigid_carry(
    folder: Path, normal: float = 4.0, steps: int = 11, lift: float = 0.02, turn: float = 0.2
) -> Path:
    """Write ``folder/plan.json``: the sphere lifted ``lift`` m while turned ``turn`` rad
    about world z, in ``steps`` steps; returns its path."""
    scene = load_scene(SPHERE_SCENE)
    radius, mass = scene.object.shape.radius, scene.object.mass
    start = np.asarray(scene.object.start, np.float64)
    R0 = Rotation.from_quat(start[[4, 5, 6, 3]])
    local = []
    for agent in scene.agents:
        u, v = agent.contact
        local.append(np.array([math.cos(u) * math.cos(v), -math.cos(u) * math.sin(v), math.sin(u)]))
    weight = mass * np.asarray(scene.environment.gravity)
    plan_steps, poses = [], []
    for k in range(steps):
        f = k / (steps - 1)
        R = Rotation.from_rotvec([0.0, 0.0, f * turn]) * R0
        centre = start[:3] + [0.0, 0.0, f * lift]
        x, y, z, w = R.as_quat()
        poses.append([*centre, w, x, y, z])
        contacts = []
        for agent, n_local in zip(scene.agents, local, strict=True):
            n = R.apply(n_local)
            force = -normal * n - weight / len(scene.agents)
            contacts.append(_contact(agent, centre + radius * n, n, force))
        plan_steps.append(
            {"object_pose": poses[-1], "external_wrench": [*weight, 0, 0, 0], "contacts": contacts}
        )
    path = Path(folder) / "plan.json"
    write_plan(path, _document(scene, poses, plan_steps))
    return path


def planar_rigid_carry(
    folder: Path, normal: float = 4.0, steps: int = 11, shift: float = 0.02, turn: float = 0.2
) -> Path:
    """Write ``folder/plan.json``: the ellipse slid ``shift`` m along x on its table while
    turned ``turn`` rad, in ``steps`` steps; returns its path."""
    scene = load_scene(ELLIPSE_SCENE)
    a, b = scene.object.shape.semi_axes
    start = np.asarray(scene.object.start, np.float64)
    plan_steps, poses = [], []
    for k in range(steps):
        f = k / (steps - 1)
        pose = start + [f * shift, 0.0, f * turn]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        R = np.array([[c, -s], [s, c]])
        contacts = []
        for agent in scene.agents:
            t = agent.contact
            n = np.array([math.cos(t) / a, math.sin(t) / b])
            n = R @ (n / np.linalg.norm(n))
            point = pose[:2] + R @ np.array([a * math.cos(t), b * math.sin(t)])
            contacts.append(_contact(agent, point, n, -normal * n))
        poses.append(list(pose))
        plan_steps.append(
            {"object_pose": list(pose), "external_wrench": [0.0, 0.0, 0.0], "contacts": contacts}
        )
    path = Path(folder) / "plan.json"
    write_plan(path, _document(scene, poses, plan_steps))
    return path
