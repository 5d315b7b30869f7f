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
import secrets
from collections.abc import Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerPatch
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Polygon, Wedge

from kernels.lie import se2
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.planar import model as geometry
from reconfig.planar.placement import AgentPlacement, place_agents

__all__ = ["OUTLINE_SAMPLES", "draw_scene", "save_scene_figure"]

OUTLINE_SAMPLES = 400
"""Boundary parameters sampled for an object outline."""

# Lengths of the glyphs drawn on the object, as fractions of its size (the largest
# distance of its boundary from its centre of mass).
NORMAL_LENGTH = 0.45
CONE_LENGTH = 0.5
FRAME_LENGTH = 0.3
FORCE_LENGTH = 0.7  # the largest force's arrow
MARGIN = 0.06  # of the larger span of the drawing, on every side

ARM_COLOURS = (
    "tab:blue",
    "tab:orange",
    "tab:purple",
    "tab:brown",
    "tab:olive",
    "tab:cyan",
    "tab:pink",
    "tab:gray",
)
OBSTACLE_FACE, OBSTACLE_EDGE = "#a6a6a6", "#5f5f5f"
OBJECT_FACE, OBJECT_EDGE = "#fbe5a6", "#9a6f12"
FRAME_X, FRAME_Y = "#b71c1c", "#0d47a1"
NORMAL_COLOUR = "black"
CONE_COLOUR, CONE_EDGE = "#43a047", "#1b5e20"
FORCE_COLOUR = "#c2185b"
UNREACHABLE_COLOUR = "red"

_ARROW = dict(arrowstyle="-|>", shrinkA=0.0, shrinkB=0.0)
_HALO = [patheffects.withStroke(linewidth=3.5, foreground="white")]  # legible on any fill


# ------------------------------------------------------------------ geometry helpers


def _outline_world(shape: planar_shapes.Shape, T_world_object, u):
    """(N, 2) world points of the boundary at parameters ``u``."""
    points = jax.vmap(lambda ui: planar_shapes.boundary(shape, ui).point)(u)
    return jax.vmap(lambda p: se2.transform_point(T_world_object, p))(points)


def object_outline(
    shape: planar_shapes.Shape, T_world_object, samples: int = OUTLINE_SAMPLES
) -> np.ndarray:
    """(samples, 2) world points on the object's boundary at pose ``T_world_object``,
    counter-clockwise, evenly spaced in the boundary parameter."""
    period = float(planar_shapes.parameter_period(shape))
    u = jnp.arange(samples, dtype=jnp.float64) * (period / samples)
    return geometry.evaluate(_outline_world, shape, jnp.asarray(T_world_object, jnp.float64), u)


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


def _nice_ceiling(x: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is >= ``x > 0``."""
    exponent = math.floor(math.log10(x))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        value = mantissa * 10.0**exponent
        if value >= x * (1.0 - 1e-12):
            return value
    return 10.0 ** (exponent + 1)  # pragma: no cover


def _arrow(tail, head, colour, width: float, head_size: float, zorder: float, **kw):
    return FancyArrowPatch(
        tuple(tail),
        tuple(head),
        color=colour,
        linewidth=width,
        mutation_scale=head_size,
        zorder=zorder,
        **_ARROW,
        **kw,
    )


class _ArrowLegendHandler(HandlerPatch):
    """Draws a :class:`FancyArrowPatch` legend handle as a short horizontal arrow."""

    def create_artists(
        self, legend, orig_handle, xdescent, ydescent, width, height, fontsize, trans
    ):
        y = 0.5 * height - ydescent
        arrow = FancyArrowPatch(
            (-xdescent, y),
            (-xdescent + width, y),
            color=orig_handle.get_edgecolor(),
            linewidth=orig_handle.get_linewidth(),
            mutation_scale=0.8 * fontsize,
            transform=trans,
            **_ARROW,
        )
        return [arrow]


# ------------------------------------------------------------------------ drawing


def _draw_frame(ax: Axes, origin: np.ndarray, theta: float, length: float, zorder: float):
    R = _rotation(theta)
    for axis, colour in ((R[:, 0], FRAME_X), (R[:, 1], FRAME_Y)):
        ax.add_patch(
            _arrow(origin, origin + length * axis, colour, 1.2, 8.0, zorder, gid="object-frame")
        )


def _draw_arm(ax: Axes, agent: sc.PlanarArmSpec, placement: AgentPlacement, colour: str) -> Patch:
    """Links, joints, base and fingertip of one arm; returns its legend handle."""
    joints = np.asarray(placement.joints, float)
    reached = placement.reached
    edge = "black" if reached else UNREACHABLE_COLOUR
    style = "-" if reached else "--"
    width = 0.6 if reached else 1.4
    label = agent.name if reached else f"{agent.name} (unreachable)"
    first = None
    for i in range(len(agent.links)):
        capsule = Polygon(
            capsule_outline(joints[i], joints[i + 1], agent.link_radius),
            closed=True,
            facecolor=colour,
            edgecolor=edge,
            linestyle=style,
            linewidth=width,
            alpha=0.9,
            zorder=4.0,
            gid="capsule",
            label=label if i == 0 else "_nolegend_",
        )
        ax.add_patch(capsule)
        if first is None:
            first = capsule
    ax.plot(
        joints[1:-1, 0],
        joints[1:-1, 1],
        linestyle="none",
        marker="o",
        markersize=4.0,
        markerfacecolor="white",
        markeredgecolor="black",
        markeredgewidth=0.8,
        zorder=4.5,
        gid="joint",
    )
    ax.plot(
        joints[0, 0],
        joints[0, 1],
        linestyle="none",
        marker="s",
        markersize=8.0,
        markerfacecolor=colour,
        markeredgecolor=edge,
        markeredgewidth=1.0,
        zorder=4.5,
        gid="base",
    )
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

    # Obstacles.
    for k, vertices in enumerate(geometry.obstacle_polygons(scene.environment)):
        patch = Polygon(
            vertices,
            closed=True,
            facecolor=OBSTACLE_FACE,
            edgecolor=OBSTACLE_EDGE,
            linewidth=1.0,
            zorder=1.0,
            gid="obstacle",
            label="obstacle" if k == 0 else "_nolegend_",
        )
        ax.add_patch(patch)
        extent.append(vertices)
        if k == 0:
            handles.append(patch)

    # The object at start (filled) and goal (dashed).
    start_patch = Polygon(
        start,
        closed=True,
        facecolor=OBJECT_FACE,
        edgecolor=OBJECT_EDGE,
        linewidth=1.4,
        zorder=2.0,
        gid="object-start",
        label="object (start)",
    )
    ax.add_patch(start_patch)
    handles.append(start_patch)
    if show_goal:
        goal_patch = Polygon(
            goal,
            closed=True,
            fill=False,
            edgecolor=OBJECT_EDGE,
            linestyle=(0, (5, 3)),
            linewidth=1.4,
            zorder=2.5,
            gid="object-goal",
            label="object (goal)",
        )
        ax.add_patch(goal_patch)
        handles.append(goal_patch)
        extent.append(goal)
    frame_length = FRAME_LENGTH * size
    _draw_frame(ax, com_start, float(T_start[2]), frame_length, zorder=6.0)
    (com_marker,) = ax.plot(
        *com_start,
        linestyle="none",
        marker="o",
        markersize=7.0,
        markerfacecolor="white",
        markeredgecolor="black",
        markeredgewidth=1.2,
        zorder=6.5,
        gid="com",
        label="centre of mass",
    )
    ax.plot(*com_start, marker="+", markersize=7.0, color="black", zorder=6.6, gid="com")
    if show_goal:
        _draw_frame(ax, com_goal, float(T_goal[2]), frame_length, zorder=3.0)
        ax.plot(*com_goal, marker="+", markersize=7.0, color=OBJECT_EDGE, zorder=3.1, gid="com")
    handles.append(com_marker)
    frame_handles = [
        _arrow((0, 0), (1, 0), colour, 1.2, 8.0, 0.0, label=f"object frame {axis}")
        for axis, colour in (("x", FRAME_X), ("y", FRAME_Y))
    ]

    # Arms, one colour each.
    for k, (agent, placement) in enumerate(zip(agents, placements, strict=True)):
        handle = _draw_arm(ax, agent, placement, ARM_COLOURS[k % len(ARM_COLOURS)])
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
        normal = _arrow(p, head, NORMAL_COLOUR, 1.3, 10.0, 7.0, gid="normal", path_effects=_HALO)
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
        if largest > 0.0:
            newtons_per_cm = _nice_ceiling(largest / (100.0 * FORCE_LENGTH * size))
            metres_per_newton = 0.01 / newtons_per_cm
            label = f"force on object (1 cm = {newtons_per_cm:g} N)"
        else:
            metres_per_newton = 0.0
            label = "force on object (all zero)"
        force_handle = None
        for placement, f in zip(placements, forces, strict=True):
            p = np.asarray(placement.contact_point, float)
            head = p + metres_per_newton * f
            arrow = _arrow(
                p, head, FORCE_COLOUR, 2.0, 12.0, 8.0, gid="force", label=label, path_effects=_HALO
            )
            ax.add_patch(arrow)
            extent.append(head[None])
            if force_handle is None:
                force_handle = arrow
        handles.append(force_handle)
    handles += frame_handles

    # Limits, labels, legend.
    points = np.concatenate(extent)
    low, high = points.min(axis=0), points.max(axis=0)
    margin = MARGIN * float(np.max(high - low))
    ax.set_xlim(low[0] - margin, high[0] + margin)
    ax.set_ylim(low[1] - margin, high[1] + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(scene.name)
    ax.grid(True, color="#e6e6e6", linewidth=0.6, zorder=0.0)
    ax.set_axisbelow(True)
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


# ------------------------------------------------------------------------- saving

AXES_WIDTH = 6.0  # in, for a landscape drawing
AXES_MIN, AXES_MAX = 3.5, 7.5  # in, either side of the axes
LEGEND_WIDTH = 2.4  # in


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
    target = Path(path)
    figure = Figure(layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    draw_scene(ax, scene, placements, forces=forces)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    aspect = (y1 - y0) / (x1 - x0)
    width = AXES_WIDTH
    height = min(max(width * aspect, AXES_MIN), AXES_MAX)
    width = min(max(height / aspect, AXES_MIN), AXES_MAX)
    figure.set_size_inches(width + LEGEND_WIDTH + 0.8, height + 0.9)
    # Opened with "x" (not mkstemp) so that the file's mode follows the umask.
    temporary = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp")
    try:
        with open(temporary, "xb") as stream:
            figure.savefig(stream, format="png", dpi=dpi)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    finally:
        figure.clear()  # no pyplot state to close: the figure is free-standing
    return target
