"""The planar plan-path figure: the object's poses along a plan, its centre path, the
subgoals, and the arms at a few evenly spaced steps, one colour per step, to scale.

Everything is in the world frame, in metres, on one Axes. Outlines come from
:func:`kernels.planar.shapes.boundary` (through the scene figure's helpers) and the arms
from the plan's joint angles with :func:`kernels.planar.arm.forward_kinematics`, so a
drawn arm is what the plan's ``q`` says, not a re-solved IK. The "centre path" is the
path of the object frame's origin, ``object_pose[:2]`` (the centre of a disc or an
ellipse; a rounded polygon's vertex frame). Artists carry a ``gid`` (``"centre-path"``,
``"object-pose"``, ``"subgoal"``, ``"contact-point"``, ...) for tests and callers.

This module also holds the planar geometry of many plan steps at once, shared with
:mod:`reconfig.planar.animation`: object outlines and arm chains.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from kernels.planar import arm as planar_arm
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.drawing import (
    FAILED_COLOUR,
    PATH_COLOUR,
    add_polygon,
    check_output_path,
    figure_size,
    free_figure,
    legend_beside,
    plot_markers,
    set_limits,
    write_png,
)
from reconfig.figures.plan_path import evenly_spaced, plan_arrays, plan_title
from reconfig.planar import model as geometry
from reconfig.planar import scene as planar_scene
from reconfig.planar.placement import AgentPlacement
from reconfig.planar.scene_view import (
    OUTLINE_SAMPLES,
    draw_arm,
    draw_obstacles,
    goal_outline_patch,
    outline_world,
    start_outline_patch,
)

__all__ = [
    "arm_joints",
    "draw_plan_path",
    "object_outlines",
    "object_size",
    "placement_at",
    "save_plan_path_figure",
]

INSTANT_COLOURMAP = "viridis"
INSTANT_RANGE = (0.0, 0.85)  # of the colour map: its yellow end is too pale on white
POSE_OUTLINES = 16  # faint intermediate outlines, at most
HEADING_LENGTH = 0.35  # subgoal heading tick, as a fraction of the object's size

# --------------------------------------------------------- geometry for many steps

_outlines = jax.vmap(outline_world, in_axes=(None, 0, None))
_chains = jax.vmap(planar_arm.forward_kinematics, in_axes=(None, 0))


def object_outlines(
    scene: sc.Scene, poses: np.ndarray, samples: int = OUTLINE_SAMPLES
) -> np.ndarray:
    """(N, samples, 2) world outlines of the object at ``poses`` (N, 3)."""
    shape = geometry.object_shape(scene.object.shape)
    period = float(planar_shapes.parameter_period(shape))
    u = jnp.arange(samples, dtype=jnp.float64) * (period / samples)
    poses = jnp.asarray(np.asarray(poses, float).reshape(-1, 3))
    return geometry.evaluate(_outlines, shape, poses, u)


def arm_joints(agent: planar_scene.PlanarArmSpec, q: np.ndarray) -> np.ndarray:
    """(N, L+1, 2) base, joints and fingertip centre of ``agent`` at joint angles ``q``
    (N, L), by the kernel's forward kinematics."""
    joints, _ = geometry.evaluate(
        _chains, geometry.arm_model(agent), jnp.asarray(np.asarray(q, float))
    )
    return joints


def object_size(outline: np.ndarray, centre: np.ndarray) -> float:
    """The largest distance of the outline from ``centre``, m."""
    return float(np.max(np.linalg.norm(outline - centre, axis=1)))


def placement_at(agent: planar_scene.PlanarArmSpec, joints, point, normal) -> AgentPlacement:
    """An :class:`AgentPlacement` of a plan step (for the scene figure's arm drawing):
    the plan's joints, taken as reached."""
    joints = np.asarray(joints, float)
    normal = np.asarray(normal, float)
    return AgentPlacement(
        name=agent.name,
        q=np.zeros(len(agent.links)),
        joints=joints,
        contact_point=np.asarray(point, float),
        normal=normal,
        tangent=np.array([-normal[1], normal[0]]),
        tip_centre=joints[-1],
        reach_error=0.0,
        joint_limit_excess=0.0,
        joint_limit_margin=0.0,
        clearance=0.0,
    )


def instant_colours(count: int) -> list:
    cmap = mpl.colormaps[INSTANT_COLOURMAP]
    low, high = INSTANT_RANGE
    return [cmap(x) for x in np.linspace(low, high, count)] if count > 1 else [cmap(low)]


# ------------------------------------------------------------------------ drawing


def draw_plan_path(ax: Axes, scene: sc.Scene, plan: Mapping, instants: int = 5) -> np.ndarray:
    """Draw ``plan`` (a FORMATS.md plan document for ``scene``) on ``ax``: obstacles; the
    object at start (filled), at the scene's goal (dashed) and, faint, at every few
    steps; the centre path; the subgoals (diamonds with a heading tick); the last
    reached pose of a failed plan (red); and the arms (links, fingertips, contact
    points) with the object's outline at ``instants`` evenly spaced steps, one colour
    per step. Returns the drawn steps' indices."""
    data = plan_arrays(scene, plan)
    if instants < 1:
        raise ReconfigError(f"instants: {instants}; allowed: an integer >= 1")
    n_steps = data.steps
    com_object = geometry.mass_properties(scene.object).com_object
    drawn = evenly_spaced(n_steps, instants)
    faint = evenly_spaced(n_steps, POSE_OUTLINES)
    needed = np.unique(np.concatenate([faint, drawn, [0, n_steps - 1]]))
    outlines = dict(zip(needed.tolist(), object_outlines(scene, data.poses[needed]), strict=True))
    goal_pose = np.asarray(scene.object.goal, float)
    goal = object_outlines(scene, goal_pose[None])[0]
    start = outlines[0]
    size = object_size(start, geometry.com_world(data.poses[0], com_object))
    extent: list[np.ndarray] = [goal, *outlines.values()]
    handles: list = []

    polygons, obstacle_handle = draw_obstacles(ax, scene)
    extent += polygons
    if obstacle_handle is not None:
        handles.append(obstacle_handle)

    # The object: start, goal, the poses in between, the last pose of a failed plan.
    handles.append(start_outline_patch(ax, start))
    handles.append(goal_outline_patch(ax, goal, linewidth=1.6, zorder=3.3))
    pose_handle = None
    for k in faint:
        if k in (0, n_steps - 1):
            continue
        patch = add_polygon(
            ax,
            outlines[int(k)],
            fill=False,
            edgecolor="0.45",
            linewidth=0.7,
            alpha=0.45,
            zorder=2.2,
            gid="object-pose",
            label="object (along the plan)",
        )
        pose_handle = pose_handle or patch
    if pose_handle is not None:
        handles.append(pose_handle)
    if plan.get("status") != "solved":
        last = add_polygon(
            ax,
            outlines[n_steps - 1],
            fill=False,
            edgecolor=FAILED_COLOUR,
            linewidth=1.6,
            zorder=3.2,
            gid="object-last",
            label=f"last reached (step {n_steps - 1})",
        )
        handles.append(last)

    # Centre path and subgoals.
    (path_line,) = ax.plot(
        data.poses[:, 0],
        data.poses[:, 1],
        color=PATH_COLOUR,
        linewidth=1.4,
        zorder=6.0,
        gid="centre-path",
        label="centre path",
    )
    handles.append(path_line)
    if len(data.subgoals):
        heading = HEADING_LENGTH * size
        for goal_pose_k in data.subgoals:
            x, y, theta = goal_pose_k
            ax.plot(
                [x, x + heading * np.cos(theta)],
                [y, y + heading * np.sin(theta)],
                color=PATH_COLOUR,
                linewidth=1.0,
                zorder=6.1,
                gid="subgoal-heading",
            )
        (subgoal_line,) = plot_markers(
            ax,
            data.subgoals[:, :2],
            "D",
            5.5,
            "white",
            PATH_COLOUR,
            1.2,
            6.2,
            gid="subgoal",
            label=f"subgoals ({len(data.subgoals)}, with heading)",
        )
        handles.append(subgoal_line)

    # The arms at the drawn steps.
    colours = instant_colours(len(drawn))
    for colour, k in zip(colours, drawn, strict=True):
        k = int(k)
        add_polygon(
            ax,
            outlines[k],
            fill=False,
            edgecolor=colour,
            linewidth=1.3,
            zorder=3.0,
            gid="object-instant",
        )
        for i, agent in enumerate(scene.agents):
            joints = arm_joints(agent, data.q[i][k : k + 1])[0]
            placement = placement_at(agent, joints, data.points[k, i], data.normals[k, i])
            draw_arm(ax, agent, placement, colour)
            extent += [joints - agent.link_radius, joints + agent.link_radius]
            extent.append(joints[-1] + agent.tip_radius * np.array([[1, 1], [-1, -1]]))
        plot_markers(ax, data.points[k], "o", 3.5, "black", "white", 0.6, 7.0, gid="contact-point")
        handles.append(Patch(facecolor=colour, edgecolor="black", label=f"arms at step {k}"))
    handles.append(
        Line2D(
            [],
            [],
            linestyle="none",
            marker="o",
            markersize=3.5,
            markerfacecolor="black",
            markeredgecolor="white",
            label="contact point",
        )
    )
    centre = data.poses[0, :2]
    for agent in scene.agents:  # the bases do not move: name each arm once, outside
        away = np.asarray(agent.base[:2], float) - centre
        away = away / max(float(np.linalg.norm(away)), 1e-12)
        ax.annotate(
            agent.name,
            xy=agent.base[:2],
            xytext=tuple(12.0 * away),
            textcoords="offset points",
            ha="left" if away[0] > 0.5 else "right" if away[0] < -0.5 else "center",
            va="bottom" if away[1] > 0.5 else "top" if away[1] < -0.5 else "center",
            fontsize="small",
            zorder=8.0,
            gid="agent-name",
        )

    set_limits(ax, extent)
    ax.set_title(plan_title(scene, plan, n_steps), fontsize="medium")
    legend_beside(ax, handles)
    return drawn


def save_plan_path_figure(
    path: str | os.PathLike[str],
    scene: sc.Scene,
    plan: Mapping,
    instants: int = 5,
    dpi: int = 150,
) -> Path:
    """Draw :func:`draw_plan_path` and write it as a PNG at ``path``, atomically.
    :class:`ReconfigError` before drawing if ``path`` cannot be written. Returns ``path``."""
    target = check_output_path(path)
    with free_figure(layout="constrained") as figure:
        ax = figure.add_subplot()
        draw_plan_path(ax, scene, plan, instants=instants)
        figure.set_size_inches(*figure_size(ax))
        return write_png(figure, target, dpi)
