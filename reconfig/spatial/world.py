"""What the spatial world (``dimension = 3``) does its own way behind
:class:`reconfig.world.World`: poses ``(x, y, z, qw, qx, qy, qz)`` in SE(3), its lattice,
planner and state types, and ``reconfig show``. The other stages are the same-named
functions of the spatial modules."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kernels.lie import se3
from reconfig.errors import ReconfigError
from reconfig.spatial.grasp_check import GraspReport, check_grasp
from reconfig.spatial.lattice import SpatialLattice
from reconfig.spatial.local_planner import SpatialLocalPlanner, SpatialState
from reconfig.spatial.robot_model import joint_mismatches as robot_joint_mismatches
from reconfig.spatial.robot_model import scene_robots
from reconfig.spatial.scene_view import save_scene_figure as draw_scene_figure


def interpolate(a, b, fraction: float) -> np.ndarray:
    """The pose ``fraction`` of the way from ``a`` to ``b`` (7,) along their screw."""
    return np.asarray(se3.interpolate(jnp.asarray(a), jnp.asarray(b), fraction), np.float64)


def motion_size(a, b) -> tuple[float, float]:
    """``(translation m, rotation rad)`` from pose ``a`` to ``b`` (float64 (7,))."""
    angle = float(se3.rotation_angle(jnp.asarray(a[3:]), jnp.asarray(b[3:])))
    return np.linalg.norm(b[:3] - a[:3]), angle


def lattice(scene) -> SpatialLattice:
    return SpatialLattice(scene)


def initial_state(scene) -> SpatialState:
    return SpatialState.initial(scene)


def local_planner(scene, settings=None) -> SpatialLocalPlanner:
    return SpatialLocalPlanner(scene, settings)


def joint_mismatches(plan: dict, scene) -> list[str]:
    """DH arms' ``contacts[].q`` of the wrong length, ``robot_tip`` contacts with a ``q``,
    steps whose ``robots`` do not match the scene's URDF robots
    (``reconfig.spatial.robot_model.joint_mismatches``)."""
    return robot_joint_mismatches(scene_robots(scene), scene, plan)


def save_scene_figure(scene, output) -> GraspReport:
    """Draw the arms placed by ``reconfig check`` with its holding forces; returns its
    report. Raises :class:`ReconfigError` when no arm placement was found."""
    report = check_grasp(scene)
    if report.q is None:
        raise ReconfigError("; ".join(report.problems))
    draw_scene_figure(scene, output, report.q, forces=report.forces, points=report.points)
    return report
