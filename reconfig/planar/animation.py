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

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, Polygon
from PIL import Image

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.plan_path import (
    FAILED_COLOUR,
    PATH_COLOUR,
    arm_joints,
    check_output_path,
    draw_obstacles,
    evenly_spaced,
    figure_size,
    object_outlines,
    object_size,
    placement_at,
    plan_arrays,
    plan_title,
    set_limits,
)
from reconfig.io.atomic_files import atomic_path
from reconfig.planar import model as geometry
from reconfig.planar.scene_view import (
    _HALO,
    ARM_COLOURS,
    FORCE_COLOUR,
    FORCE_LENGTH,
    OBJECT_EDGE,
    OBJECT_FACE,
    _arrow,
    _ArrowLegendHandler,
    _draw_arm,
    _nice_ceiling,
    capsule_outline,
)

__all__ = ["force_scale", "render_plan_frames", "save_plan_animation"]

LABEL_WIDTH = 2.4  # in, the legend and the step label on the right
DPI = 80


def force_scale(largest: float, size: float) -> tuple[float, str]:
    """(m per N, legend label) for arrows of forces up to ``largest`` N on an object of
    ``size`` m: the largest arrow is about ``FORCE_LENGTH * size`` long."""
    if largest <= 0.0:
        return 0.0, "force on object (all zero)"
    newtons_per_cm = _nice_ceiling(largest / (100.0 * FORCE_LENGTH * size))
    return 0.01 / newtons_per_cm, f"force on object (1 cm = {newtons_per_cm:g} N)"


class _Arm:
    """One arm's moving artists (drawn by the scene figure's ``_draw_arm``)."""

    def __init__(self, ax, agent: sc.PlanarArmSpec, joints, point, normal, colour):
        patches, lines = len(ax.patches), len(ax.lines)
        self.handle = _draw_arm(ax, agent, placement_at(agent, joints, point, normal), colour)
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
    """The animation's frames as RGB images, and the plan step each shows."""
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
    metres_per_newton, force_label = force_scale(largest, size)
    heads = points + metres_per_newton * forces

    figure = Figure(layout="constrained", dpi=dpi)
    canvas = FigureCanvasAgg(figure)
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
    extent += draw_obstacles(ax, scene)
    if scene.environment.obstacles:
        handles.append(ax.patches[0])
    goal_patch = Polygon(
        goal,
        closed=True,
        fill=False,
        edgecolor=OBJECT_EDGE,
        linestyle=(0, (5, 3)),
        linewidth=1.4,
        alpha=0.6,
        zorder=2.5,
        gid="object-goal",
        label="goal",
    )
    ax.add_patch(goal_patch)
    ax.plot(
        data.poses[:, 0],
        data.poses[:, 1],
        color=PATH_COLOUR,
        linewidth=1.0,
        linestyle=":",
        alpha=0.6,
        zorder=2.4,
        gid="plan-path",
    )
    if len(data.subgoals):
        ax.plot(
            data.subgoals[:, 0],
            data.subgoals[:, 1],
            linestyle="none",
            marker="D",
            markersize=4.0,
            markerfacecolor="white",
            markeredgecolor=PATH_COLOUR,
            zorder=2.45,
            gid="subgoal",
        )

    # Moving: the object, the path so far, the arms, the contacts and their forces.
    failed = plan.get("status") != "solved"
    body = Polygon(
        outlines[0],
        closed=True,
        facecolor=OBJECT_FACE,
        edgecolor=OBJECT_EDGE,
        linewidth=1.4,
        zorder=3.0,
        gid="object",
        label="object",
    )
    ax.add_patch(body)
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
        _Arm(
            ax,
            agent,
            joints[i][0],
            points[0, i],
            data.normals[shown[0], i],
            ARM_COLOURS[i % len(ARM_COLOURS)],
        )
        for i, agent in enumerate(scene.agents)
    ]
    handles += [arm.handle for arm in arms]
    (contact_dots,) = ax.plot(
        points[0, :, 0],
        points[0, :, 1],
        linestyle="none",
        marker="o",
        markersize=3.5,
        markerfacecolor="white",
        markeredgecolor="black",
        markeredgewidth=0.8,
        zorder=7.0,
        gid="contact-point",
    )
    arrows = []
    for i in range(len(scene.agents)):
        arrow = _arrow(
            points[0, i],
            heads[0, i],
            FORCE_COLOUR,
            2.0,
            12.0,
            8.0,
            gid="force",
            label=force_label,
            path_effects=_HALO,
        )
        ax.add_patch(arrow)
        arrows.append(arrow)
    handles.append(arrows[0])

    set_limits(ax, extent)
    ax.set_title(plan_title(scene, plan, data.steps, width=60), fontsize="medium")
    ax.legend(
        handles=handles,
        labels=[h.get_label() for h in handles],
        handler_map={FancyArrowPatch: _ArrowLegendHandler()},
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0.0,
        fontsize="small",
        frameon=False,
    )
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
    width = max(len(name) for name in names)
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
        modes = [f"{name:<{width}}  {data.modes[k, i]}" for i, name in enumerate(names)]
        progress = 100.0 * k / last if last else 100.0
        status = "  (last reached)" if failed and k == last else ""
        label.set_text(
            f"step {k} / {last}{status}\n{progress:5.1f} % of the plan\n\n" + "\n".join(modes)
        )

    # Blitting: the still artists (axes, ticks, legend, obstacles, goal) are drawn once
    # into a background; a frame restores it and draws the moving artists on top.
    moving = [body, path_line, contact_dots, label, *arrows]
    for arm in arms:
        moving += arm.artists
    moving.sort(key=lambda artist: artist.get_zorder())
    show(0)
    canvas.draw()  # lays the figure out once, then the layout is frozen
    figure.set_layout_engine("none")
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(figure.bbox)
    size_px = canvas.get_width_height()
    frames: list[Image.Image] = []
    palette = None
    for j in range(len(shown)):
        show(j)
        canvas.restore_region(background)
        for artist in moving:
            figure.draw_artist(artist)
        rgb = Image.frombuffer("RGBA", size_px, canvas.buffer_rgba()).convert("RGB")
        if palette is None:  # one palette for every frame: no flicker
            palette = rgb.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    figure.clear()
    return frames, shown


def frame_duration_ms(fps: float) -> int:
    """A frame's duration for ``fps``, ms: a GIF stores centiseconds, and viewers slow
    frames under 20 ms down, so it is rounded to 10 ms and at least 20 ms (``fps`` over
    50 plays at 50)."""
    return max(20, 10 * round(100.0 / fps))


def save_plan_animation(
    path: str | os.PathLike[str],
    scene: sc.Scene,
    plan: Mapping,
    fps: float = 15,
    max_frames: int = 120,
    dpi: int = DPI,
) -> Path:
    """Write the plan's animation as a GIF at ``path``, atomically: one frame per step,
    or ``max_frames`` evenly spaced steps when the plan has more, ``fps`` frames a
    second (rounded: :func:`frame_duration_ms`), looping. :class:`ReconfigError` before
    drawing if ``path`` cannot be written or ``fps`` / ``max_frames`` are not positive.
    Returns ``path``."""
    return write_animation(
        path, fps, max_frames, lambda: render_plan_frames(scene, plan, max_frames, dpi=dpi)[0]
    )


def write_animation(path, fps: float, max_frames: int, render) -> Path:
    """Check ``path``, ``fps`` and ``max_frames`` (:class:`ReconfigError` before any
    drawing), then write the frames ``render()`` returns as a looping GIF at ``path``,
    atomically, ``fps`` frames a second (:func:`frame_duration_ms`). Returns ``path``.
    Shared by the planar and the spatial animations."""
    target = check_output_path(path, "animation")
    if not fps > 0:
        raise ReconfigError(f"fps: {fps}; allowed: a number > 0")
    if max_frames < 1:
        raise ReconfigError(f"max_frames: {max_frames}; allowed: an integer >= 1")
    frames = render()
    with atomic_path(target) as temporary:
        frames[0].save(
            temporary,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=frame_duration_ms(fps),
            loop=0,
        )
    return target
