"""The FORMATS.md plan document (a JSON-ready ``dict``) from world-frame arrays, for
either world: each world's ``document`` module converts its states (contact parameters,
contact-frame forces) to these arrays, and this module lays them out as the plan file
does (``reconfig.io.plan_file`` reads and writes it)."""

from __future__ import annotations

from typing import Any

import numpy as np

from kernels.modes import FIXED, MODE_NAMES
from reconfig.forces.holding_margin import min_margins, world_friction_usages
from reconfig.io.plan_file import FORMAT


def floats(values) -> list[float]:
    """``values`` flattened to a list of Python floats (JSON numbers)."""
    return [float(x) for x in np.asarray(values, np.float64).ravel()]


def _json_number(value: float) -> float | None:
    """A finite float, or None (JSON null) for a usage with no friction to use."""
    return float(value) if np.isfinite(value) else None


def plan_document(
    scene,
    *,
    poses: np.ndarray,
    q: np.ndarray,
    modes: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    forces: np.ndarray,
    external_wrenches: np.ndarray,
    status: str,
    message: str,
    seed: int,
    subgoals: np.ndarray,
    stats: dict[str, Any],
    scene_file: str | None = None,
    robots: list | None = None,
) -> dict:
    """The document of S steps, world frame: ``poses`` (S, P) object poses (P = 3 planar,
    7 spatial); ``q`` (S, n, L) joint angles; ``modes`` (S, n) of the motion from each
    step to the next (the last step's is written "fixed"), or per agent its (S, L) or None
    (a ``robot_tip``: no ``q``); ``robots``: per URDF robot ``(name, joint names,
    (S, J_r))``, each step's ``robots`` key (spatial scenes with robots); ``points``,
    ``normals`` (outward,
    unit) and ``forces`` (on the object, N) (S, n, d); ``external_wrenches`` (S, W) about
    the COM, N and N m; ``subgoals`` (M, P). Each contact also gets its
    ``friction_usage`` ``|f_t| / (mu |f_n|)`` and each step its ``min_margin`` (1 minus
    the largest usage of its fixed and rolling contacts; FORMATS.md, "Holding margin")."""
    names = [a.name for a in scene.agents]
    per_agent = [q[:, i] for i in range(len(names))] if isinstance(q, np.ndarray) else list(q)
    modes = np.array(modes, copy=True)
    modes[-1] = FIXED  # the last step is at rest
    usages = world_friction_usages(forces, normals, [a.friction for a in scene.agents])
    margins = min_margins(usages, modes)
    steps = []
    for k in range(len(poses)):
        contacts = []
        for i in range(len(names)):
            contact = {"agent": names[i], "mode": MODE_NAMES[int(modes[k, i])]}
            if per_agent[i] is not None:
                contact["q"] = floats(per_agent[i][k])
            contact.update(
                point=floats(points[k, i]),
                normal=floats(normals[k, i]),
                force=floats(forces[k, i]),
                friction_usage=_json_number(usages[k, i]),
            )
            contacts.append(contact)
        step = {
            "object_pose": floats(poses[k]),
            "external_wrench": floats(external_wrenches[k]),
            "contacts": contacts,
        }
        if robots:
            step["robots"] = [
                {"name": name, "joints": list(joints), "q": floats(values[k])}
                for name, joints, values in robots
            ]
        step["min_margin"] = _json_number(margins[k])
        steps.append(step)
    pose_length = np.asarray(poses).shape[-1]
    document = {
        "format": FORMAT,
        "scene": scene.name,
        "scene_sha256": scene.sha256,
        "dimension": scene.dimension,
        "status": status,
        "message": message,
        "seed": int(seed),
        "subgoals": [floats(p) for p in np.asarray(subgoals, np.float64).reshape(-1, pose_length)],
        "steps": steps,
        "stats": stats,
    }
    if scene_file is not None:
        document["scene_file"] = scene_file
    return document
