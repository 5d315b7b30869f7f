"""What each world hands the replay: its MJCF pieces and its plan in MuJoCo's 3-D frame.

MuJoCo's world frame is the scene's world frame; a planar scene's plane is MuJoCo's
``z = z0`` plane (``z0`` the object's mid-height), its angles turns about ``+z``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WorldParts:
    """A scene's part of the MJCF model (world frame, SI units)."""

    assets: str
    """XML inside ``<asset>`` (meshes)."""
    object_body: str
    """XML of ``<body name="object">``: its joints, inertial and one geom named "object"."""
    static_geoms: str
    """XML of the table and obstacle geoms, children of the worldbody."""
    object_pairs: tuple[tuple[str, float], ...]
    """``(geom name, friction)`` of every static geom the object may touch."""
    gravity: tuple[float, float, float]
    """m/s^2, world frame."""
    description: str
    """One line: how the object is held (free body, planar joints, table)."""
    support_pair: str = ""
    """XML of the ``<pair>`` that carries a planar object's table friction ("" without a
    table)."""


@dataclass(frozen=True)
class PlanInWorld:
    """A plan's S steps in MuJoCo's world frame (n contacts, in the scene's agent order)."""

    positions: np.ndarray
    """(S, 3) m: the planned object frame origins."""
    rotations: np.ndarray
    """(S, 3, 3): the planned object orientations (columns: object axes in the world)."""
    points: np.ndarray
    """(S, n, 3) m: planned contact points."""
    normals: np.ndarray
    """(S, n, 3): the object's outward unit normals there."""
    forces: np.ndarray
    """(S, n, 3) N: the force each agent applies on the object."""
    modes: tuple[tuple[str, ...], ...]
    """(S, n) the mode of the motion from each step to the next ("fixed", "roll", "slide")."""


def numbers(values: Iterable[float]) -> str:
    """Space-separated numbers for an MJCF attribute, at full precision."""
    return " ".join(f"{float(v):.17g}" for v in values)


def wxyz_of_rotation(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` of a rotation matrix (MuJoCo's order)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(rotation, np.float64)).as_quat()
    return np.array([w, x, y, z])


def contact_arrays(plan: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """``(points, normals, forces, modes)`` of a plan's contacts as in the file, (S, n, d)."""
    steps = plan["steps"]
    points = np.array([[c["point"] for c in s["contacts"]] for s in steps], np.float64)
    normals = np.array([[c["normal"] for c in s["contacts"]] for s in steps], np.float64)
    forces = np.array([[c["force"] for c in s["contacts"]] for s in steps], np.float64)
    modes = tuple(tuple(c["mode"] for c in s["contacts"]) for s in steps)
    return points, normals, forces, modes
