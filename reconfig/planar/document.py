"""A planar plan's states as the FORMATS.md plan document (a JSON-ready ``dict``).

The planner works in contact coordinates (boundary parameters, forces in contact frames);
the plan file is in the world frame so that a checker needs only the plan and the scene.
This module is the one place that converts, and that fixes the plan's conventions for
the last step and the external wrench (see ``reconfig.io.plan_file``).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from kernels.planar import contact as planar_contact
from kernels.planar import energy as planar_energy
from reconfig.config import scene as sc
from reconfig.io.plan_document import plan_document as document_from_arrays
from reconfig.planar import model as geometry


def plan_external_wrenches(poses: np.ndarray, scene: sc.Scene) -> np.ndarray:
    """(N, 3) external wrench at each plan step, world frame about the COM, N and N m:
    gravity plus the table's friction for the motion from this step to the next; the
    last step is at rest, so gravity only (``planar_energy.external_wrenches``)."""
    return np.asarray(
        geometry.evaluate(
            _at_rest_end, jnp.asarray(poses, jnp.float64), geometry.force_model(scene)
        )
    )


def _at_rest_end(poses, model):
    return planar_energy.external_wrenches(poses, model, last_at_rest=True)


def contact_frames(scene: sc.Scene, poses: np.ndarray, u: np.ndarray):
    """World contact points, outward normals and tangents, each (N, n, 2), of contact
    parameters ``u`` (N, n) with the object at ``poses`` (N, 3)."""
    shape = geometry.object_shape(scene.object.shape)
    return geometry.evaluate(_frames, jnp.asarray(poses), shape, jnp.asarray(u))


def _frames(poses, shape, u):
    def one(T, u_step):
        return jax.vmap(lambda ui: planar_contact.contact_frame(T, shape, ui))(u_step)

    return jax.vmap(one)(poses, u)


def plan_document(
    scene: sc.Scene,
    *,
    poses: np.ndarray,
    u: np.ndarray,
    q: np.ndarray,
    modes: np.ndarray,
    forces: np.ndarray,
    external_wrenches: np.ndarray,
    status: str,
    message: str,
    seed: int,
    subgoals: np.ndarray,
    stats: dict[str, Any],
    scene_file: str | None = None,
) -> dict:
    """The plan document of N steps: ``poses`` (N, 3) object poses; ``u`` (N, n) contact
    parameters; ``q`` (N, n, L) joint angles; ``modes`` (N, n) the mode of the motion from
    each step to the next (the last step's is written "fixed"); ``forces`` (N, n, 2)
    ``(f_t, f_n)`` in the contact frames, on the object; ``external_wrenches`` (N, 3)."""
    poses = np.asarray(poses, np.float64)
    points, normals, tangents = (np.asarray(a) for a in contact_frames(scene, poses, u))
    forces = np.asarray(forces, np.float64)
    world = forces[..., :1] * tangents + forces[..., 1:] * normals
    return document_from_arrays(
        scene,
        poses=poses,
        q=q,
        modes=modes,
        points=points,
        normals=normals,
        forces=world,
        external_wrenches=external_wrenches,
        status=status,
        message=message,
        seed=seed,
        subgoals=subgoals,
        stats=stats,
        scene_file=scene_file,
    )
