"""A spatial plan's states as the FORMATS.md plan document (``dimension = 3``).

Per step, world frame: ``object_pose`` (x, y, z, qw, qx, qy, qz); ``external_wrench``
gravity's ``(f, tau)`` about the COM (the object frame's origin), N and N m; per contact
the joint angles ``q`` (DH arms; a URDF robot's joints are the step's ``robots``),
the contact ``point`` and the object's outward unit ``normal``
there, and the ``force`` (3,) the agent applies on the object, N: the contact-frame
force ``f`` turned into the world by the object's contact frame ``C_o`` (columns x, y, z,
z the outward normal).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from kernels.spatial import rollout as spatial_rollout
from reconfig.config import scene as sc
from reconfig.io.plan_document import plan_document as document_from_arrays
from reconfig.spatial import model as sg
from reconfig.spatial.robot_model import plan_joints, scene_robots


def world_contacts(scene: sc.Scene, poses: np.ndarray, contacts) -> tuple[np.ndarray, np.ndarray]:
    """``(points (S, n, 3), frames (S, n, 3, 3))``: world contact points and object
    contact frames for contact states ``contacts`` (fields (S, n, ...))."""
    surface = sg.object_surface(scene.object.shape)

    @jax.jit
    def frames(poses, contacts):
        def one(T, c):
            return jax.vmap(lambda ci: spatial_rollout.contact_in_world(surface, ci, T))(c)

        return jax.vmap(one)(poses, contacts)

    contacts = jax.tree_util.tree_map(jnp.asarray, contacts)
    points, C = frames(jnp.asarray(poses, jnp.float64), contacts)
    return np.asarray(points), np.asarray(C)


def plan_document(
    scene: sc.Scene,
    *,
    poses: np.ndarray,
    contacts,
    q: np.ndarray,
    modes: np.ndarray,
    forces: np.ndarray,
    status: str,
    message: str,
    seed: int,
    subgoals: np.ndarray,
    stats: dict[str, Any],
) -> dict:
    """The document of S steps: ``poses`` (S, 7); ``contacts`` contact states (fields
    (S, n, ...)); ``q`` (S, J) the robots' joint vectors
    (``reconfig.spatial.robot_model``: DH arms' joints go to their contacts' ``q``, URDF
    robots' to each step's ``robots``); ``modes`` (S, n) of the motion from each step (the
    last step's is written "fixed"); ``forces`` (S, n, 3) in the object contact frames, N."""
    poses = np.asarray(poses, np.float64)
    points, frames = world_contacts(scene, poses, contacts)
    per_agent, per_robot = plan_joints(scene_robots(scene), q)
    return document_from_arrays(
        scene,
        poses=poses,
        q=per_agent,
        robots=per_robot,
        modes=modes,
        points=points,
        normals=frames[..., :, 2],
        forces=np.einsum("snij,snj->sni", frames, np.asarray(forces, np.float64)),
        external_wrenches=sg.external_wrenches(scene, poses),
        status=status,
        message=message,
        seed=seed,
        subgoals=subgoals,
        stats=stats,
    )
