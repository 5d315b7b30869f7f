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

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from PIL import Image

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.plan_path import (
    FAILED_COLOUR,
    PATH_COLOUR,
    evenly_spaced,
    plan_title,
)
from reconfig.planar.animation import write_animation
from reconfig.planar.scene_view import ARM_COLOURS
from reconfig.spatial.model import bounding_radius
from reconfig.spatial.scene_view import (
    AXIS_LENGTH,
    FIGURE_SIZE,
    Z_PATH,
    arm_origins,
    choose_view,
    draw_arm,
    draw_contacts,
    draw_goal,
    draw_object,
    draw_obstacles,
    force_scale,
    legend_handles,
    scene_extent,
    set_view,
)

__all__ = ["SpatialPlanArrays", "render_spatial_plan_frames", "save_spatial_plan_animation"]

DPI = 80
MODES = ("fixed", "roll", "slide")


@dataclass(frozen=True)
class SpatialPlanArrays:
    """A spatial plan's steps as arrays, agents in scene order."""

    poses: np.ndarray  # (S, 7) object poses
    q: tuple[np.ndarray, ...]  # per agent (S, L_i) joint angles, rad
    points: np.ndarray  # (S, n, 3) contact points, m
    forces: np.ndarray  # (S, n, 3) forces on the object, N
    modes: np.ndarray  # (S, n) contact modes (str)
    subgoals: np.ndarray  # (M, 7) subgoal poses

    @property
    def steps(self) -> int:
        return len(self.poses)


def spatial_plan_arrays(scene: sc.Scene, plan: Mapping) -> SpatialPlanArrays:
    """The steps of a spatial plan document (FORMATS.md) as arrays; :class:`ReconfigError`
    if the plan or the scene is not spatial, or the contacts do not match the agents."""
    if scene.dimension != 3 or plan.get("dimension") != 3:
        raise ReconfigError(
            f"the spatial animation draws dimension 3 plans; got a dimension "
            f"{plan.get('dimension')!r} plan for a dimension {scene.dimension} scene"
        )
    steps = plan.get("steps") or []
    if not steps:
        raise ReconfigError("the plan has no steps; allowed: a non-empty steps list")
    agents = scene.agents
    names = [agent.name for agent in agents]
    n, count = len(agents), len(steps)
    poses = np.empty((count, 7))
    q = [np.empty((count, len(agent.dh))) for agent in agents]
    points, forces = np.empty((count, n, 3)), np.empty((count, n, 3))
    modes = np.empty((count, n), dtype=object)
    for k, step in enumerate(steps):
        poses[k] = step["object_pose"]
        by_name = {contact["agent"]: contact for contact in step["contacts"]}
        if sorted(by_name) != sorted(names) or len(step["contacts"]) != n:
            raise ReconfigError(
                f"steps[{k}].contacts: agents {[c['agent'] for c in step['contacts']]}; "
                f"allowed: one contact per scene agent {names}"
            )
        for i, agent in enumerate(agents):
            contact = by_name[agent.name]
            if len(contact["q"]) != len(agent.dh):
                raise ReconfigError(
                    f"steps[{k}].contacts[{agent.name}].q: {len(contact['q'])} joint angles; "
                    f"allowed: {len(agent.dh)}, one per DH row of agent {agent.name!r}"
                )
            if contact["mode"] not in MODES:
                raise ReconfigError(
                    f"steps[{k}].contacts[{agent.name}].mode: {contact['mode']!r}; "
                    f"allowed: one of {', '.join(MODES)}"
                )
            q[i][k] = contact["q"]
            points[k, i] = contact["point"]
            forces[k, i] = contact["force"]
            modes[k, i] = contact["mode"]
    subgoals = np.asarray(plan.get("subgoals") or np.empty((0, 7)), float).reshape(-1, 7)
    return SpatialPlanArrays(poses, tuple(q), points, forces, modes, subgoals)


def render_spatial_plan_frames(
    scene: sc.Scene, plan: Mapping, max_frames: int = 120, dpi: int = DPI
) -> tuple[list[Image.Image], np.ndarray]:
    """The animation's frames as palette images, and the plan step each shows."""
    if max_frames < 1:
        raise ReconfigError(f"max_frames: {max_frames}; allowed: an integer >= 1")
    data = spatial_plan_arrays(scene, plan)
    shown = evenly_spaced(data.steps, max_frames)
    chains = [arm_origins(agent, data.q[i][shown]) for i, agent in enumerate(scene.agents)]
    size = bounding_radius(scene.object.shape)
    largest = float(np.max(np.linalg.norm(data.forces, axis=-1)))
    metres_per_newton, force_label = force_scale(largest, size)
    points, forces = data.points[shown], data.forces[shown]

    reach = [points, points + metres_per_newton * forces]
    for centre in (data.poses[:, :3], np.asarray(scene.object.goal, float)[None, :3]):
        reach += [centre - AXIS_LENGTH * size, centre + AXIS_LENGTH * size]
    for agent, chain in zip(scene.agents, chains, strict=True):
        pad = max(agent.tip_radius, agent.link_radius)
        reach += [chain - pad, chain + pad]
    extent = scene_extent(scene, reach)
    view = choose_view(scene, data.poses[0, :3])

    figure = Figure(figsize=FIGURE_SIZE, dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(figure)
    ax = figure.add_subplot(projection="3d")
    draw_obstacles(ax, view, scene, extent)
    draw_goal(ax, view, scene)
    ax.plot(
        *data.poses[:, :3].T,
        color=PATH_COLOUR,
        linewidth=1.0,
        linestyle=":",
        alpha=0.6,
        zorder=Z_PATH - 0.1,
        gid="plan-path",
    )
    if len(data.subgoals):
        ax.plot(
            *data.subgoals[:, :3].T,
            linestyle="none",
            marker="D",
            markersize=4.0,
            markerfacecolor="white",
            markeredgecolor=PATH_COLOUR,
            zorder=Z_PATH - 0.05,
            gid="subgoal",
        )
    set_view(ax, view, extent)
    ax.set_title(plan_title(scene, plan, data.steps, width=60), fontsize="medium")
    handles = legend_handles(scene, force_label if metres_per_newton > 0 else None, modes=True)
    handles.append(Line2D([], [], color=PATH_COLOUR, linewidth=1.6, label="centre path so far"))
    figure.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)
    caption = figure.text(
        0.99, 0.02, "", ha="right", va="bottom", family="monospace", fontsize="small"
    )

    failed = plan.get("status") != "solved"
    last = data.steps - 1
    names = [agent.name for agent in scene.agents]
    width = max(len(name) for name in names)
    moving: list = []

    def show(j: int) -> None:
        for artist in moving:
            artist.remove()
        moving.clear()
        k = int(shown[j])
        moving.extend(draw_object(ax, view, scene, data.poses[k]))
        for i, agent in enumerate(scene.agents):
            colour = ARM_COLOURS[i % len(ARM_COLOURS)]
            moving.extend(draw_arm(ax, view, agent, chains[i][j], colour))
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
        modes = [f"{name:<{width}}  {data.modes[k, i]}" for i, name in enumerate(names)]
        status = "  (last reached)" if failed and k == last else ""
        caption.set_text(f"step {k} / {last}{status}\n" + "\n".join(modes))

    show(0)
    canvas.draw()  # lays the figure out once; then the layout is frozen
    figure.set_layout_engine("none")
    size_px = canvas.get_width_height()
    frames: list[Image.Image] = []
    palette = None
    for j in range(len(shown)):
        if j:
            show(j)
        canvas.draw()
        rgb = Image.frombuffer("RGBA", size_px, canvas.buffer_rgba()).convert("RGB")
        if palette is None:  # one palette for every frame: no flicker
            palette = rgb.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    figure.clear()
    return frames, shown


def save_spatial_plan_animation(
    path: str | os.PathLike[str],
    scene: sc.Scene,
    plan: Mapping,
    fps: float = 15,
    max_frames: int = 120,
    dpi: int = DPI,
) -> Path:
    """Write the spatial plan's animation as a looping GIF at ``path``, atomically: one
    frame per step, or ``max_frames`` evenly spaced steps when the plan has more, ``fps``
    frames a second (rounded: :func:`reconfig.planar.animation.frame_duration_ms`).
    :class:`ReconfigError` before drawing if ``path`` cannot be written or ``fps`` /
    ``max_frames`` are not positive. Returns ``path``."""
    return write_animation(
        path,
        fps,
        max_frames,
        lambda: render_spatial_plan_frames(scene, plan, max_frames=max_frames, dpi=dpi)[0],
    )
