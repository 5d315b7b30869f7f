"""The replay's MJCF model: the scene's world parts, one fingertip body per agent, and
the contact pairs that carry each agent's friction.

- ``<option cone="elliptic">``: Coulomb's cone, not a pyramid; ``impratio`` (settings)
  stiffens friction against creep; ``implicitfast`` integration.
- Every geom has ``contype = conaffinity = 0``: contacts are only the listed ``<pair>``s,
  ``condim = 3`` (no torsional or rolling friction, as in the model): each fingertip with
  the object at exactly its agent's ``mu`` (or ``settings.mu``), and the object with the
  table and obstacles. Fingertips touch nothing else (arm links are not simulated).
- Fingertips: free bodies of ``settings.tip_mass`` with ``gravcomp = 1`` (the arm holds
  their weight), a sphere of the agent's ``tip_radius`` at the body origin, starting at
  the plan's first targets.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from reconfig.config import scene as sc
from reconfig.replay import planar_parts, spatial_parts
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.replay.scene_parts import PlanInWorld, WorldParts, numbers, wxyz_of_rotation

WORLD_PARTS = {"planar": planar_parts, "spatial": spatial_parts}
"""The module of each world (``reconfig.world``'s names) with ``world_parts`` and
``plan_in_world``."""


def world_parts_module(scene: sc.Scene):
    """The module that builds ``scene``'s world parts."""
    from reconfig.world import world_for

    return WORLD_PARTS[world_for(scene).name]


@dataclass(frozen=True)
class ReplayModel:
    """A compiled replay model and the ids the replay needs."""

    model: mujoco.MjModel
    xml: str
    object_body: int
    object_geom: int
    tip_bodies: tuple[int, ...]
    tip_geoms: tuple[int, ...]
    tip_qpos: tuple[int, ...]
    """Start of each fingertip's free joint in ``qpos`` (position, then wxyz)."""
    tip_qvel: tuple[int, ...]
    """Start of each fingertip's free joint in ``qvel`` (world linear, then local angular)."""
    mu: tuple[float, ...]
    """Each fingertip's friction coefficient with the object."""
    description: str


def fingertip_mu(scene: sc.Scene, settings: ReplaySettings) -> tuple[float, ...]:
    """Each agent's friction at its fingertip, or ``settings.mu`` for all."""
    return tuple(float(a.friction if settings.mu is None else settings.mu) for a in scene.agents)


def mjcf_xml(
    scene: sc.Scene,
    settings: ReplaySettings,
    parts: WorldParts,
    tip_centres: np.ndarray,
    tip_rotations: np.ndarray,
) -> str:
    """The MJCF text: ``parts``, and fingertips at ``tip_centres`` (n, 3) with
    ``tip_rotations`` (n, 3, 3)."""
    inertia = numbers([settings.tip_inertia] * 3)
    tips, pairs = [], []
    solref = f'solref="{settings.contact_timeconst!r} 1"'
    for i, (agent, mu) in enumerate(zip(scene.agents, fingertip_mu(scene, settings), strict=True)):
        tips.append(
            f'<body name="tip_{i}" pos="{numbers(tip_centres[i])}" '
            f'quat="{numbers(wxyz_of_rotation(tip_rotations[i]))}" gravcomp="1">'
            f'<freejoint name="tip_{i}"/>'
            f'<inertial pos="0 0 0" mass="{settings.tip_mass!r}" diaginertia="{inertia}"/>'
            f'<geom name="tip_{i}" type="sphere" size="{float(agent.tip_radius)!r}"/></body>'
        )
        pairs.append(
            f'<pair geom1="tip_{i}" geom2="object" condim="3" '
            f'friction="{numbers([mu, mu, 0, 0, 0])}" {solref}/>'
        )
    for name, mu in parts.object_pairs:
        pairs.append(
            f'<pair geom1="object" geom2="{name}" condim="3" '
            f'friction="{numbers([mu, mu, 0, 0, 0])}" {solref}/>'
        )
    return (
        f'<mujoco model="replay {scene.name}"><compiler angle="radian"/>'
        f'<option timestep="{settings.timestep!r}" gravity="{numbers(parts.gravity)}" '
        f'cone="elliptic" impratio="{settings.impratio!r}" integrator="implicitfast" '
        f'noslip_iterations="{settings.noslip_iterations}"/>'
        '<default><geom contype="0" conaffinity="0"/></default>'
        f"<asset>{parts.assets}</asset>"
        f"<worldbody>{parts.static_geoms}{parts.object_body}{''.join(tips)}</worldbody>"
        f"<contact>{''.join(pairs)}{parts.support_pair}</contact></mujoco>"
    )


def replay_model(
    scene: sc.Scene,
    settings: ReplaySettings,
    start_pose: np.ndarray,
    tip_centres: np.ndarray,
    tip_rotations: np.ndarray,
) -> ReplayModel:
    """The compiled model of ``scene`` with the object at plan pose ``start_pose`` and the
    fingertips at their first targets."""
    parts = world_parts_module(scene).world_parts(scene, settings, np.asarray(start_pose))
    xml = mjcf_xml(scene, settings, parts, tip_centres, tip_rotations)
    model = mujoco.MjModel.from_xml_string(xml)
    n = len(scene.agents)

    def body(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def geom(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"tip_{i}") for i in range(n)]
    return ReplayModel(
        model=model,
        xml=xml,
        object_body=body("object"),
        object_geom=geom("object"),
        tip_bodies=tuple(body(f"tip_{i}") for i in range(n)),
        tip_geoms=tuple(geom(f"tip_{i}") for i in range(n)),
        tip_qpos=tuple(int(model.jnt_qposadr[j]) for j in joints),
        tip_qvel=tuple(int(model.jnt_dofadr[j]) for j in joints),
        mu=fingertip_mu(scene, settings),
        description=parts.description,
    )


def plan_in_world(plan: dict, scene: sc.Scene, settings: ReplaySettings) -> PlanInWorld:
    """``plan``'s steps in MuJoCo's world frame (the scene's world's lifting)."""
    return world_parts_module(scene).plan_in_world(plan, scene, settings)
