"""``path.png`` of a spatial plan: the scene at the plan's last step, with the path.

The arms, object, contacts and forces are drawn at the last step
(``reconfig.spatial.scene_view.draw_spatial_scene``); the object centre's path over
every step is a line, the subgoals are dots and the start's centre a ring. World frame, m.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.drawing import check_output_path, free_figure, write_png
from reconfig.figures.plan_path import CONTACT_MODES, PlanArrays, plan_arrays
from reconfig.spatial.robot_model import joint_mismatches, joint_vectors, scene_robots
from reconfig.spatial.scene_view import DPI, FIGURE_SIZE, draw_spatial_scene

__all__ = ["save_plan_path_figure", "spatial_plan_arrays"]

PATH_COLOUR = "#222222"


def spatial_plan_arrays(scene: sc.Scene, plan: Mapping) -> PlanArrays:
    """The steps of a spatial plan document (FORMATS.md) as arrays
    (:func:`reconfig.figures.plan_path.plan_arrays`, every contact's mode checked), with
    the robots' joint vectors in ``joints``; :class:`ReconfigError` if the plan is not of
    the scene's dimension or its contacts or joints do not match the agents and robots."""
    arrays = plan_arrays(scene, plan, modes=CONTACT_MODES)
    robots = scene_robots(scene)
    problems = joint_mismatches(robots, scene, dict(plan))
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ReconfigError(f"{problems[0]}{more}; allowed: the scene's agents' and robots' joints")
    return dataclasses.replace(arrays, joints=joint_vectors(robots, scene, dict(plan)))


def save_plan_path_figure(
    path: str | os.PathLike[str], scene: sc.Scene, plan: Mapping, dpi: int = DPI
) -> Path:
    """Write the figure of ``plan`` (a spatial FORMATS.md document) as a PNG, atomically."""
    target = check_output_path(path, "figure")
    data = spatial_plan_arrays(scene, plan)
    last = data.steps - 1
    q = data.joints[last]
    with free_figure(figsize=FIGURE_SIZE, layout="constrained") as figure:
        ax = figure.add_subplot(projection="3d")
        draw_spatial_scene(
            ax,
            scene,
            data.poses[last],
            q,
            forces=data.forces[last],
            points=data.points[last],
            modes=list(data.modes[last]),
        )
        centres = data.poses[:, :3]
        ax.plot(*centres.T, color=PATH_COLOUR, linewidth=1.6, zorder=50, gid="path")
        ax.scatter(*centres[0], s=40, facecolors="none", edgecolors=PATH_COLOUR, zorder=51)
        if len(data.subgoals):
            ax.scatter(*data.subgoals[:, :3].T, s=10, color=PATH_COLOUR, zorder=51, gid="subgoals")
        status = plan.get("status", "")
        ax.set_title(f"{scene.name}: {status}, {data.steps} steps (shown: the last)")
        return write_png(figure, target, dpi)
