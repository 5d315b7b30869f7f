"""What the planar world (``dimension = 2``) does its own way behind
:class:`reconfig.world.World`: poses ``(x, y, theta)`` in SE(2), its lattice, planner and
state types, and ``reconfig show``. The other stages are the same-named functions of
the planar modules."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kernels.lie import se2
from reconfig.planar.grasp_check import GraspReport, check_grasp
from reconfig.planar.lattice import PlanarLattice
from reconfig.planar.local_planner import LocalPlanner, LocalState
from reconfig.planar.scene_view import save_scene_figure as draw_scene_figure


def interpolate(a, b, fraction: float) -> np.ndarray:
    """The pose ``fraction`` of the way from ``a`` to ``b`` (3,) along their screw."""
    return np.asarray(se2.interpolate(jnp.asarray(a), jnp.asarray(b), fraction), np.float64)


def motion_size(a, b) -> tuple[float, float]:
    """``(translation m, rotation rad)`` from pose ``a`` to ``b`` (float64 (3,))."""
    return np.linalg.norm(b[:2] - a[:2]), abs(b[2] - a[2])


def lattice(scene) -> PlanarLattice:
    return PlanarLattice(scene)


def initial_state(scene) -> LocalState:
    return LocalState.initial(scene)


def local_planner(scene, settings=None) -> LocalPlanner:
    return LocalPlanner(scene, settings)


def joint_mismatches(plan: dict, scene) -> list[str]:
    """Contacts whose ``q`` is not as long as their agent's joint count."""
    problems = []
    for k, step in enumerate(plan["steps"]):
        for i, (contact, agent) in enumerate(zip(step["contacts"], scene.agents, strict=True)):
            got = len(contact.get("q", []))
            if got != len(agent.links):
                problems.append(
                    f"steps[{k}].contacts[{i}].q has {got} angles; agent {agent.name!r} has "
                    f"{len(agent.links)} joints"
                )
    return problems


def save_scene_figure(scene, output) -> GraspReport:
    """Draw the scene with the at-rest holding forces of ``reconfig check`` (world
    vectors on the object, N); returns its report."""
    report = check_grasp(scene)
    forces = None
    if report.holding and report.holding[0].solution.solved:
        forces = [
            f[0] * p.tangent + f[1] * p.normal
            for f, p in zip(report.holding[0].solution.forces, report.placements, strict=True)
        ]
    draw_scene_figure(scene, output, placements=report.placements, forces=forces)
    return report
