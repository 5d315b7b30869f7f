"""The scene figure: obstacles, the object at start and goal, the arms at their initial
contacts, contact normals, friction cones and (optionally) contact forces, to scale.

Everything is drawn in the world frame, in metres, on one Axes. The object's boundary
is sampled with :func:`kernels.planar.shapes.boundary` and moved to the world with
:func:`kernels.lie.se2.transform_point`; no shape maths is repeated here. Artists carry a
``gid`` (``"object-start"``, ``"capsule"``, ``"fingertip"``, ...) so tests and callers can
find them. No global matplotlib backend is touched: :func:`save_scene_figure` renders
through ``FigureCanvasAgg`` on a free-standing ``Figure``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import to_rgb
from matplotlib.patches import Circle, Patch, Polygon, Wedge

from kernels.lie import se2
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.drawing import (
    HALO,
    OBJECT_EDGE,
    OBJECT_FACE,
    OBSTACLE_EDGE,
    OBSTACLE_FACE,
    add_polygon,
    arm_colour,
    arrow,
    figure_size,
    force_arrow,
    force_scale,
    free_figure,
    legend_beside,
    plot_markers,
    set_limits,
    write_png,
)
from reconfig.planar import model as geometry
from reconfig.planar import scene as planar_scene
from reconfig.planar.placement import AgentPlacement, place_agents

__all__ = [
    "FORCE_LENGTH",
    "OUTLINE_SAMPLES",
    "capsule_outline",
    "draw_arm",
    "draw_obstacles",
    "draw_scene",
    "goal_outline_patch",
    "object_outline",
    "outline_world",
    "save_scene_figure",
    "start_outline_patch",
]

OUTLINE_SAMPLES = 400
"""Boundary parameters sampled for an object outline."""

# Lengths of the glyphs drawn on the object, as fractions of its size (the largest
# distance of its boundary from its centre of mass).
NORMAL_LENGTH = 0.45
CONE_LENGTH = 0.5
FRAME_LENGTH = 0.3
FORCE_LENGTH = 0.7  # the largest force's arrow

FRAME_X, FRAME_Y = "#b71c1c", "#0d47a1"
NORMAL_COLOUR = "black"
CONE_COLOUR, CONE_EDGE = "#43a047", "#1b5e20"
UNREACHABLE_COLOUR = "red"
GOAL_DASHES = (0, (5, 3))


# ------------------------------------------------------------------ geometry helpers


def outline_world(shape: planar_shapes.Shape, T_world_object, u):
    """(N, 2) world points of the boundary at parameters ``u`` (a JAX function, for
    :func:`reconfig.planar.model.evaluate`)."""
    points = jax.vmap(lambda ui: planar_shapes.boundary(shape, ui).point)(u)
    return jax.vmap(lambda p: se2.transform_point(T_world_object, p))(points)


def object_outline(
    shape: planar_shapes.Shape, T_world_object, samples: int = OUTLINE_SAMPLES
) -> np.ndarray:
    """(samples, 2) world points on the object's boundary at pose ``T_world_object``,
    counter-clockwise, evenly spaced in the boundary parameter."""
    period = float(planar_shapes.parameter_period(shape))
    u = jnp.arange(samples, dtype=jnp.float64) * (period / samples)
    return geometry.evaluate(outline_world, shape, jnp.asarray(T_world_object, jnp.float64), u)


def capsule_outline(a: np.ndarray, b: np.ndarray, radius: float, arc: int = 16) -> np.ndarray:
    """Polygon ``(2 arc + 2, 2)`` of the capsule of axis ``a -> b`` and ``radius``: the
    segment swept by a disc, as two half circles joined by straight sides."""
    d = np.asarray(b, float) - np.asarray(a, float)
    phi = math.atan2(d[1], d[0]) if np.linalg.norm(d) > 0.0 else 0.0
    around_b = phi + np.linspace(-0.5 * math.pi, 0.5 * math.pi, arc + 1)
    around_a = phi + np.linspace(0.5 * math.pi, 1.5 * math.pi, arc + 1)

    def unit(angles):
        return np.stack([np.cos(angles), np.sin(angles)], axis=1)

    return np.concatenate([b + radius * unit(around_b), a + radius * unit(around_a)])


def _rotation(theta: float) -> np.ndarray:
    return np.asarray(geometry.evaluate(se2.rotation, jnp.asarray(theta, jnp.float64)))


# ------------------------------------------------------------------------ drawing


def start_outline_patch(
    ax: Axes, outline, zorder: float = 2.0, gid: str = "object-start", label="object (start)"
) -> Polygon:
    """The object's filled outline (N, 2) m (at the start, or where an animation
    frame has it)."""
    return add_polygon(
        ax,
        outline,
        facecolor=OBJECT_FACE,
        edgecolor=OBJECT_EDGE,
        linewidth=1.4,
        zorder=zorder,
        gid=gid,
        label=label,
    )


def goal_outline_patch(
    ax: Axes, outline, linewidth: float = 1.4, zorder: float = 2.5, label="object (goal)", **kw
) -> Polygon:
    """The object's outline (N, 2) m at the goal: dashed, not filled."""
    return add_polygon(
        ax,
        outline,
        fill=False,
        edgecolor=OBJECT_EDGE,
        linestyle=GOAL_DASHES,
        linewidth=linewidth,
        zorder=zorder,
        gid="object-goal",
        label=label,
        **kw,
    )


def draw_obstacles(ax: Axes, scene: sc.Scene) -> tuple[list[np.ndarray], Polygon | None]:
    """The scene's obstacles as filled polygons; returns their vertices (each (K, 2) m)
    and the first one's patch (the legend's handle; None without obstacles)."""
    polygons = geometry.obstacle_polygons(scene.environment)
    patches = [
        add_polygon(
            ax,
            vertices,
            facecolor=OBSTACLE_FACE,
            edgecolor=OBSTACLE_EDGE,
            linewidth=1.0,
            zorder=1.0,
            gid="obstacle",
            label="obstacle" if k == 0 else "_nolegend_",
        )
        for k, vertices in enumerate(polygons)
    ]
    return polygons, (patches[0] if patches else None)


def _draw_frame(ax: Axes, origin: np.ndarray, theta: float, length: float, zorder: float):
    R = _rotation(theta)
    for axis, colour in ((R[:, 0], FRAME_X), (R[:, 1], FRAME_Y)):
        ax.add_patch(
            arrow(origin, origin + length * axis, colour, 1.2, 8.0, zorder, gid="object-frame")
        )


def draw_arm(
    ax: Axes, agent: planar_scene.PlanarArmSpec, placement: AgentPlacement, colour: str
) -> Patch:
    """Links, joints, base and fingertip of one arm; returns its legend handle."""
    joints = np.asarray(placement.joints, float)
    reached = placement.reached
    edge = "black" if reached else UNREACHABLE_COLOUR
    style = "-" if reached else "--"
    width = 0.6 if reached else 1.4
    label = agent.name if reached else f"{agent.name} (unreachable)"
    first = None
    for i in range(len(agent.links)):
        capsule = add_polygon(
            ax,
            capsule_outline(joints[i], joints[i + 1], agent.link_radius),
            facecolor=colour,
            edgecolor=edge,
            linestyle=style,
            linewidth=width,
            alpha=0.9,
            zorder=4.0,
            gid="capsule",
            label=label if i == 0 else "_nolegend_",
        )
        if first is None:
            first = capsule
    plot_markers(ax, joints[1:-1], "o", 4.0, "white", "black", 0.8, 4.5, gid="joint")
    plot_markers(ax, joints[0], "s", 8.0, colour, edge, 1.0, 4.5, gid="base")
    ax.add_patch(
        Circle(
            tuple(joints[-1]),
            agent.tip_radius,
            facecolor=colour,
            edgecolor=edge,
            linestyle=style,
            linewidth=max(width, 0.8),
            zorder=5.0,
            gid="fingertip",
        )
    )
    return first


def draw_scene(
    ax: Axes,
    scene: sc.Scene,
    placements: Sequence[AgentPlacement],
    forces: Sequence[np.ndarray] | None = None,
    show_goal: bool = True,
) -> None:
    """Draw ``scene`` with its agents at ``placements`` on ``ax``, to scale, in metres.

    ``placements`` are in ``scene.agents`` order (as :func:`reconfig.planar.placement.place_agents`
    returns them). ``forces``, if given, holds one ``(2,)`` world force per agent, the
    force *on the object* at that agent's contact, N; they are drawn as arrows from the
    contact points, the scale noted in the legend. The legend goes outside the axes, on
    the right.
    """
    agents = scene.agents
    if len(placements) != len(agents):
        raise ReconfigError(
            f"got {len(placements)} placements for {len(agents)} agents; allowed: one per "
            "agent, in scene order"
        )
    if forces is not None:
        forces = [np.asarray(f, float).reshape(-1) for f in forces]
        if len(forces) != len(agents) or any(f.shape != (2,) for f in forces):
            raise ReconfigError(
                f"got forces of shapes {[f.shape for f in forces]} for {len(agents)} "
                "agents; allowed: one (2,) world force on the object per agent, N"
            )

    obj = scene.object
    shape = geometry.object_shape(obj.shape)
    com_object = geometry.mass_properties(obj).com_object
    T_start = np.asarray(obj.start, float)
    T_goal = np.asarray(obj.goal, float)
    start = object_outline(shape, T_start)
    goal = object_outline(shape, T_goal)
    com_start = geometry.com_world(T_start, com_object)
    com_goal = geometry.com_world(T_goal, com_object)
    size = float(np.max(np.linalg.norm(start - com_start, axis=1)))
    handles: list = []
    extent: list[np.ndarray] = [start]

    polygons, obstacle_handle = draw_obstacles(ax, scene)
    extent += polygons
    if obstacle_handle is not None:
        handles.append(obstacle_handle)

    # The object at start (filled) and goal (dashed).
    start_patch = start_outline_patch(ax, start)
    handles.append(start_patch)
    if show_goal:
        handles.append(goal_outline_patch(ax, goal))
        extent.append(goal)
    frame_length = FRAME_LENGTH * size
    _draw_frame(ax, com_start, float(T_start[2]), frame_length, zorder=6.0)
    (com_marker,) = plot_markers(
        ax, com_start, "o", 7.0, "white", "black", 1.2, 6.5, gid="com", label="centre of mass"
    )
    ax.plot(*com_start, marker="+", markersize=7.0, color="black", zorder=6.6, gid="com")
    if show_goal:
        _draw_frame(ax, com_goal, float(T_goal[2]), frame_length, zorder=3.0)
        ax.plot(*com_goal, marker="+", markersize=7.0, color=OBJECT_EDGE, zorder=3.1, gid="com")
    handles.append(com_marker)
    frame_handles = [
        arrow((0, 0), (1, 0), colour, 1.2, 8.0, 0.0, label=f"object frame {axis}")
        for axis, colour in (("x", FRAME_X), ("y", FRAME_Y))
    ]

    # Arms, one colour each.
    for k, (agent, placement) in enumerate(zip(agents, placements, strict=True)):
        handle = draw_arm(ax, agent, placement, arm_colour(k))
        handles.append(handle)
        joints = np.asarray(placement.joints, float)
        extent.append(joints - agent.link_radius)
        extent.append(joints + agent.link_radius)
        extent.append(joints[-1:] + agent.tip_radius * np.array([[1, 1], [-1, -1]]))

    # Contact normals and friction cones (the forces the object may receive).
    normal_length = NORMAL_LENGTH * size
    cone_length = CONE_LENGTH * size
    normal_handle = cone_handle = None
    for agent, placement in zip(agents, placements, strict=True):
        p = np.asarray(placement.contact_point, float)
        n = np.asarray(placement.normal, float)
        head = p + normal_length * n
        normal = arrow(p, head, NORMAL_COLOUR, 1.3, 10.0, 7.0, gid="normal", path_effects=HALO)
        normal.set_label("contact normal (outward)")
        ax.add_patch(normal)
        extent.append(head[None])
        inward = math.degrees(math.atan2(-n[1], -n[0]))
        half = math.degrees(math.atan(agent.friction))
        cone = Wedge(
            tuple(p),
            cone_length,
            inward - half,
            inward + half,
            facecolor=(*to_rgb(CONE_COLOUR), 0.4),
            edgecolor=CONE_EDGE,
            linewidth=0.8,
            zorder=3.5,
            gid="friction-cone",
            label="friction cone (force on object)",
        )
        ax.add_patch(cone)
        cone.set_clip_path(start_patch)  # keep it inside the object
        if half < 0.5:  # mu ~ 0: the cone is the ray along -normal
            ray = p - cone_length * n
            ax.plot(
                *np.stack([p, ray]).T,
                color=CONE_EDGE,
                linewidth=1.5,
                zorder=3.5,
                gid="friction-ray",
            )
        if normal_handle is None:
            normal_handle, cone_handle = normal, cone
    handles += [h for h in (normal_handle, cone_handle) if h is not None]

    # Contact forces on the object, scaled to a readable length.
    if forces is not None:
        largest = max(float(np.linalg.norm(f)) for f in forces)
        metres_per_newton, label = force_scale(largest, size, FORCE_LENGTH)
        force_handle = None
        for placement, f in zip(placements, forces, strict=True):
            p = np.asarray(placement.contact_point, float)
            head = p + metres_per_newton * f
            force = force_arrow(p, head, label)
            ax.add_patch(force)
            extent.append(head[None])
            if force_handle is None:
                force_handle = force
        handles.append(force_handle)
    handles += frame_handles

    # Limits, labels, legend.
    set_limits(ax, extent, min_span=0.0)
    ax.set_title(scene.name)
    legend_beside(ax, handles)


# ------------------------------------------------------------------------- saving


def save_scene_figure(
    scene: sc.Scene,
    path: str | os.PathLike[str],
    placements: Sequence[AgentPlacement] | None = None,
    forces: Sequence[np.ndarray] | None = None,
    dpi: int = 150,
) -> Path:
    """Draw the scene (placing the agents at their initial contacts if ``placements`` is
    None) and write it as a PNG at ``path``, atomically: the image is written to a
    temporary file in the same directory, then moved over ``path``. Returns ``path``."""
    if placements is None:
        placements = place_agents(scene)
    with free_figure(layout="constrained") as figure:
        ax = figure.add_subplot()
        draw_scene(ax, scene, placements, forces=forces)
        figure.set_size_inches(*figure_size(ax))
        return write_png(figure, path, dpi)
