"""A spatial plan (``dimension = 3``) as an animated GIF: per frame, the object at that
step's pose, the arms at the plan's joint angles, the contact points coloured by mode
(fixed / roll / slide), the contact forces as arrows, the object centre's path so far
and a caption ``step k / N`` with each contact's mode.

Units and frames as the plan (FORMATS.md): world frame, metres, poses
``(x, y, z, qw, qx, qy, qz)``, forces in newtons *on the object*. The camera, the axis
limits and the force scale (``1 cm = X N``, from the plan's largest force) are the same
in every frame; the drawing pieces are those of :mod:`reconfig.spatial.scene_view`.
The still artists (obstacles, goal, the whole path, subgoals) are drawn once; each frame
removes and redraws the moving ones, then the Agg canvas is read into a PIL image. Frames
share the first frame's palette (the legend holds every mode colour), so colours do not
flicker. When the plan has more than ``max_frames`` steps, evenly spaced steps are shown,
the first and the last included.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.lines import Line2D
from PIL import Image

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.drawing import (
    FAILED_COLOUR,
    PATH_COLOUR,
    force_scale,
    free_figure,
    legend_outside,
    mode_table,
    plot_faint_path,
    plot_subgoal_marks,
    step_heading,
)
from reconfig.figures.gif import (
    canvas_image,
    freeze_layout,
    one_palette,
    plan_animation_saver,
)
from reconfig.figures.plan_path import evenly_spaced, plan_title
from reconfig.spatial.model import bounding_radius
from reconfig.spatial.plan_path import spatial_plan_arrays
from reconfig.spatial.scene_view import (
    AXIS_LENGTH,
    FIGURE_SIZE,
    FORCE_LENGTH,
    Z_PATH,
    choose_view,
    draw_contacts,
    draw_goal,
    draw_object,
    draw_obstacles,
    draw_robots,
    legend_handles,
    robot_poses,
    robot_reach,
    scene_extent,
    set_view,
)

__all__ = ["render_plan_frames", "save_plan_animation"]

DPI = 80


def render_plan_frames(
    scene: sc.Scene, plan: Mapping, max_frames: int = 120, dpi: int = DPI
) -> tuple[list[Image.Image], np.ndarray]:
    """The animation's frames as palette images, and the plan step each shows."""
    if max_frames < 1:
        raise ReconfigError(f"max_frames: {max_frames}; allowed: an integer >= 1")
    data = spatial_plan_arrays(scene, plan)
    shown = evenly_spaced(data.steps, max_frames)
    at = robot_poses(scene, data.joints[shown])
    size = bounding_radius(scene.object.shape)
    largest = float(np.max(np.linalg.norm(data.forces, axis=-1)))
    metres_per_newton, force_label = force_scale(largest, size, FORCE_LENGTH)
    points, forces = data.points[shown], data.forces[shown]

    reach = [points, points + metres_per_newton * forces]
    for centre in (data.poses[:, :3], np.asarray(scene.object.goal, float)[None, :3]):
        reach += [centre - AXIS_LENGTH * size, centre + AXIS_LENGTH * size]
    reach += robot_reach(scene, at)
    extent = scene_extent(scene, reach)
    view = choose_view(scene, data.poses[0, :3])

    with free_figure(figsize=FIGURE_SIZE, dpi=dpi, layout="constrained") as figure:
        ax = figure.add_subplot(projection="3d")
        draw_obstacles(ax, view, scene, extent)
        draw_goal(ax, view, scene)
        plot_faint_path(ax, data.poses[:, :3], zorder=Z_PATH - 0.1)
        if len(data.subgoals):
            plot_subgoal_marks(ax, data.subgoals[:, :3], zorder=Z_PATH - 0.05)
        set_view(ax, view, extent)
        ax.set_title(plan_title(scene, plan, data.steps, width=60), fontsize="medium")
        handles = legend_handles(scene, force_label if metres_per_newton > 0 else None, modes=True)
        handles.append(Line2D([], [], color=PATH_COLOUR, linewidth=1.6, label="centre path so far"))
        legend_outside(figure, handles)
        caption = figure.text(
            0.99, 0.02, "", ha="right", va="bottom", family="monospace", fontsize="small"
        )

        failed = plan.get("status") != "solved"
        last = data.steps - 1
        names = [agent.name for agent in scene.agents]
        moving: list = []

        def show(j: int) -> None:
            for artist in moving:
                artist.remove()
            moving.clear()
            k = int(shown[j])
            moving.extend(draw_object(ax, view, scene, data.poses[k]))
            moving.extend(draw_robots(ax, view, scene, at.at(j)))
            moving.extend(
                draw_contacts(ax, points[j], forces[j], list(data.modes[k]), metres_per_newton)
            )
            (path,) = ax.plot(
                *data.poses[: k + 1, :3].T,
                color=FAILED_COLOUR if failed and k == last else PATH_COLOUR,
                linewidth=1.6,
                zorder=Z_PATH,
                gid="path-so-far",
            )
            moving.append(path)
            caption.set_text(
                step_heading(k, last, failed) + "\n" + mode_table(names, data.modes[k])
            )

        def frame(j: int) -> Image.Image:
            if j:
                show(j)
            figure.canvas.draw()
            return canvas_image(figure.canvas)

        show(0)
        freeze_layout(figure)
        return one_palette(frame(j) for j in range(len(shown))), shown


save_plan_animation = plan_animation_saver(render_plan_frames, DPI)
"""``save_plan_animation(path, scene, plan, fps=15, max_frames=120, dpi=80)``: the GIF
of :func:`render_plan_frames` (:func:`reconfig.figures.gif.plan_animation_saver`)."""
