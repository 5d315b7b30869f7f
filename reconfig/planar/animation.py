"""The plan as an animated GIF: per frame, the object at that step, the arms at the
plan's joint angles, the contact forces as arrows, the path so far, and a step label
with each contact's mode.

Drawn once with matplotlib's Agg canvas on a free-standing ``Figure``; each frame only
moves the artists (object outline, capsules, fingertips, force arrows, path, label),
then the canvas is read into a PIL image. Frames share the first frame's palette, so
colours do not flicker. When the plan has more than ``max_frames`` steps, evenly spaced
steps are shown (the first and the last included).

Force scale: one scale for the whole animation, chosen from the largest contact force
of the plan so that its arrow is :data:`reconfig.planar.scene_view.FORCE_LENGTH` (0.7)
times the object's size (the largest distance of its boundary from its centre of
mass), rounded to 1, 2 or 5 times a power of ten newtons per centimetre; the legend
says it ("1 cm = 2 N"). Arrows start at the contact point and show the force the agent
applies *on the object*.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from PIL import Image

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.drawing import (
    FAILED_COLOUR,
    PATH_COLOUR,
    arm_colour,
    figure_size,
    force_arrow,
    force_scale,
    free_figure,
    legend_beside,
    mode_table,
    plot_faint_path,
    plot_markers,
    plot_subgoal_marks,
    set_limits,
    step_heading,
)
from reconfig.figures.gif import (
    canvas_image,
    freeze_layout,
    one_palette,
    plan_animation_saver,
)
from reconfig.figures.plan_path import evenly_spaced, plan_arrays, plan_title
from reconfig.planar import model as geometry
from reconfig.planar import scene as planar_scene
from reconfig.planar.plan_path import arm_joints, object_outlines, object_size, placement_at
from reconfig.planar.scene_view import (
    FORCE_LENGTH,
    capsule_outline,
    draw_arm,
    draw_obstacles,
    goal_outline_patch,
    start_outline_patch,
)

__all__ = ["render_plan_frames", "save_plan_animation"]

LABEL_WIDTH = 2.4  # in, the legend and the step label on the right
DPI = 80


class _Arm:
    """One arm's moving artists (drawn by the scene figure's ``draw_arm``)."""

    def __init__(self, ax, agent: planar_scene.PlanarArmSpec, joints, point, normal, colour):
        patches, lines = len(ax.patches), len(ax.lines)
        self.handle = draw_arm(ax, agent, placement_at(agent, joints, point, normal), colour)
        self.handle.set_label(agent.name)
        new_patches, new_lines = ax.patches[patches:], ax.lines[lines:]
        self.capsules = [p for p in new_patches if p.get_gid() == "capsule"]
        (self.tip,) = [p for p in new_patches if p.get_gid() == "fingertip"]
        (self.joints,) = [line for line in new_lines if line.get_gid() == "joint"]
        self.artists = [*new_patches, *new_lines]  # the base too: links are drawn over it
        self.link_radius = agent.link_radius

    def update(self, joints: np.ndarray) -> None:
        for i, capsule in enumerate(self.capsules):
            capsule.set_xy(capsule_outline(joints[i], joints[i + 1], self.link_radius))
        self.tip.set_center(tuple(joints[-1]))
        self.joints.set_data(joints[1:-1, 0], joints[1:-1, 1])


def render_plan_frames(
    scene: sc.Scene, plan: Mapping, max_frames: int = 120, dpi: int = DPI
) -> tuple[list[Image.Image], np.ndarray]:
    """The animation's frames as palette images, and the plan step each shows."""
    data = plan_arrays(scene, plan)
    if max_frames < 1:
        raise ReconfigError(f"max_frames: {max_frames}; allowed: an integer >= 1")
    shown = evenly_spaced(data.steps, max_frames)
    poses = data.poses[shown]
    outlines = object_outlines(scene, poses)
    goal = object_outlines(scene, np.asarray(scene.object.goal, float)[None])[0]
    joints = [arm_joints(agent, data.q[i][shown]) for i, agent in enumerate(scene.agents)]
    points = data.points[shown]
    forces = data.forces[shown]
    com_object = geometry.mass_properties(scene.object).com_object
    size = object_size(outlines[0], geometry.com_world(poses[0], com_object))
    largest = float(np.max(np.linalg.norm(data.forces, axis=-1)))
    metres_per_newton, force_label = force_scale(largest, size, FORCE_LENGTH)
    heads = points + metres_per_newton * forces

    with free_figure(layout="constrained", dpi=dpi) as figure:
        canvas = figure.canvas
        ax = figure.add_subplot()
        extent = [goal, outlines.reshape(-1, 2), heads.reshape(-1, 2)]
        for agent, chain in zip(scene.agents, joints, strict=True):
            extent += [
                chain.reshape(-1, 2) - agent.link_radius,
                chain.reshape(-1, 2) + agent.link_radius,
            ]
            extent.append(chain[:, -1] + agent.tip_radius)
            extent.append(chain[:, -1] - agent.tip_radius)
        handles: list = []

        # Still: obstacles, the goal, the whole path (faint), the subgoals.
        polygons, obstacle_handle = draw_obstacles(ax, scene)
        extent += polygons
        if obstacle_handle is not None:
            handles.append(obstacle_handle)
        goal_patch = goal_outline_patch(ax, goal, alpha=0.6, label="goal")
        plot_faint_path(ax, data.poses[:, :2], zorder=2.4)
        if len(data.subgoals):
            plot_subgoal_marks(ax, data.subgoals[:, :2], zorder=2.45)

        # Moving: the object, the path so far, the arms, the contacts and their forces.
        failed = plan.get("status") != "solved"
        body = start_outline_patch(ax, outlines[0], zorder=3.0, gid="object", label="object")
        handles.append(goal_patch)
        handles.append(body)
        (path_line,) = ax.plot(
            poses[:1, 0],
            poses[:1, 1],
            color=PATH_COLOUR,
            linewidth=1.6,
            zorder=6.0,
            gid="path-so-far",
            label="centre path so far",
        )
        handles.append(path_line)
        arms = [
            _Arm(ax, agent, joints[i][0], points[0, i], data.normals[shown[0], i], arm_colour(i))
            for i, agent in enumerate(scene.agents)
        ]
        handles += [arm.handle for arm in arms]
        (contact_dots,) = plot_markers(
            ax, points[0], "o", 3.5, "white", "black", 0.8, 7.0, gid="contact-point"
        )
        arrows = [force_arrow(points[0, i], heads[0, i], force_label) for i in range(len(arms))]
        for force in arrows:
            ax.add_patch(force)
        handles.append(arrows[0])

        set_limits(ax, extent)
        ax.set_title(plan_title(scene, plan, data.steps, width=60), fontsize="medium")
        legend_beside(ax, handles)
        label = ax.text(
            1.04,
            0.0,
            "",
            transform=ax.transAxes,
            ha="left",
            va="bottom",
            family="monospace",
            fontsize="small",
            gid="step-label",
        )
        figure.set_size_inches(*figure_size(ax, legend_width=LABEL_WIDTH))
        names = [agent.name for agent in scene.agents]
        last = data.steps - 1

        def show(j: int) -> None:
            k = int(shown[j])
            body.set_xy(outlines[j])
            if failed and k == last:  # where the failed plan stopped
                body.set_edgecolor(FAILED_COLOUR)
                body.set_linewidth(2.4)
            path_line.set_data(data.poses[: k + 1, 0], data.poses[: k + 1, 1])
            for i, arm in enumerate(arms):
                arm.update(joints[i][j])
                tail, head = points[j, i], heads[j, i]
                arrows[i].set_positions(tuple(tail), tuple(head))
                arrows[i].set_visible(bool(np.linalg.norm(head - tail) > 1e-9))
            contact_dots.set_data(points[j, :, 0], points[j, :, 1])
            progress = 100.0 * k / last if last else 100.0
            label.set_text(
                f"{step_heading(k, last, failed)}\n{progress:5.1f} % of the plan\n\n"
                + mode_table(names, data.modes[k])
            )

        # Blitting: the still artists (axes, ticks, legend, obstacles, goal) are drawn
        # once into a background; a frame restores it and draws the moving artists on top.
        moving = [body, path_line, contact_dots, label, *arrows]
        for arm in arms:
            moving += arm.artists
        moving.sort(key=lambda artist: artist.get_zorder())
        show(0)
        freeze_layout(figure)
        for artist in moving:
            artist.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(figure.bbox)

        def frame(j: int) -> Image.Image:
            show(j)
            canvas.restore_region(background)
            for artist in moving:
                figure.draw_artist(artist)
            return canvas_image(canvas)

        return one_palette(frame(j) for j in range(len(shown))), shown


save_plan_animation = plan_animation_saver(render_plan_frames, DPI)
"""``save_plan_animation(path, scene, plan, fps=15, max_frames=120, dpi=80)``: the GIF
of :func:`render_plan_frames` (:func:`reconfig.figures.gif.plan_animation_saver`)."""
