"""The plan-path figure: the object's poses along a plan, its centre path, the subgoals,
and the arms at a few evenly spaced steps, one colour per step, to scale.

Everything is in the world frame, in metres, on one Axes. Outlines come from
:func:`kernels.planar.shapes.boundary` (through the scene figure's helpers) and the arms
from the plan's joint angles with :func:`kernels.planar.arm.forward_kinematics`, so a
drawn arm is what the plan's ``q`` says, not a re-solved IK. The "centre path" is the
path of the object frame's origin, ``object_pose[:2]`` (the centre of a disc or an
ellipse; a rounded polygon's vertex frame). Artists carry a ``gid`` (``"centre-path"``,
``"object-pose"``, ``"subgoal"``, ``"contact-point"``, ...) for tests and callers.

This module also holds the plan readers shared with :mod:`reconfig.figures.plan_forces`
and :mod:`reconfig.planar.animation`: :func:`plan_arrays` (the plan's steps as arrays, in the
scene's agent order), :func:`check_output_path` (fail before drawing when the file
cannot be written), outlines and arm chains for many steps at once.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from kernels.planar import arm as planar_arm
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.io.atomic_files import atomic_path
from reconfig.planar import model as geometry
from reconfig.planar.placement import AgentPlacement
from reconfig.planar.scene_view import (
    AXES_MAX,
    AXES_MIN,
    AXES_WIDTH,
    LEGEND_WIDTH,
    MARGIN,
    OBJECT_EDGE,
    OBJECT_FACE,
    OBSTACLE_EDGE,
    OBSTACLE_FACE,
    OUTLINE_SAMPLES,
    _draw_arm,
    _outline_world,
)

__all__ = [
    "PlanArrays",
    "check_output_path",
    "draw_plan_path",
    "plan_arrays",
    "save_plan_path_figure",
]

PATH_COLOUR = "#37474f"
FAILED_COLOUR = "#d32f2f"
INSTANT_COLOURMAP = "viridis"
INSTANT_RANGE = (0.0, 0.85)  # of the colour map: its yellow end is too pale on white
POSE_OUTLINES = 16  # faint intermediate outlines, at most
HEADING_LENGTH = 0.35  # subgoal heading tick, as a fraction of the object's size

# ------------------------------------------------------------------ plan as arrays


@dataclass(frozen=True)
class PlanArrays:
    """A planar plan's steps as arrays, agents in ``scene.agents`` order (N steps, n
    agents); every vector in the world frame."""

    poses: np.ndarray
    """(N, 3) object poses (x, y, theta), m and rad."""
    q: tuple[np.ndarray, ...]
    """Per agent, (N, L) joint angles, rad."""
    points: np.ndarray
    """(N, n, 2) contact points, m."""
    normals: np.ndarray
    """(N, n, 2) the object's outward unit normals at the contacts."""
    forces: np.ndarray
    """(N, n, 2) forces the agents apply on the object, N."""
    modes: np.ndarray
    """(N, n) mode names ("fixed", "roll", "slide") of the motion from each step to the
    next."""
    subgoals: np.ndarray
    """(S, 3) subgoal poses."""

    @property
    def steps(self) -> int:
        return len(self.poses)


def plan_arrays(scene: sc.Scene, plan: Mapping) -> PlanArrays:
    """The steps of ``plan`` (a FORMATS.md plan document, as :func:`reconfig.io.plan_file.
    read_plan` returns it) as arrays in ``scene``'s agent order (planar or spatial);
    :class:`ReconfigError` if the plan's dimension or contacts do not match the scene."""
    if plan.get("dimension") != scene.dimension:
        raise ReconfigError(
            f"got a dimension {plan.get('dimension')!r} plan for a dimension "
            f"{scene.dimension} scene; allowed: a plan of the scene's dimension"
        )
    d = scene.dimension
    steps = plan.get("steps") or []
    if not steps:
        raise ReconfigError("the plan has no steps; allowed: a non-empty steps list")
    agents = scene.agents
    names = [a.name for a in agents]
    n = len(agents)
    poses = np.empty((len(steps), 3 if d == 2 else 7))
    q = [np.empty((len(steps), len(a.links))) for a in agents]
    points, normals, forces = (np.empty((len(steps), n, d)) for _ in range(3))
    modes = np.empty((len(steps), n), dtype=object)
    for k, step in enumerate(steps):
        poses[k] = step["object_pose"]
        by_name = {c["agent"]: c for c in step["contacts"]}
        if sorted(by_name) != sorted(names) or len(step["contacts"]) != n:
            raise ReconfigError(
                f"steps[{k}].contacts: agents {[c['agent'] for c in step['contacts']]}; "
                f"allowed: one contact per scene agent {names}"
            )
        for i, agent in enumerate(agents):
            contact = by_name[agent.name]
            if len(contact["q"]) != len(agent.links):
                raise ReconfigError(
                    f"steps[{k}].contacts[{agent.name}].q: {len(contact['q'])} joint angles; "
                    f"allowed: {len(agent.links)}, one per link of agent {agent.name!r}"
                )
            q[i][k] = contact["q"]
            points[k, i] = contact["point"]
            normals[k, i] = contact["normal"]
            forces[k, i] = contact["force"]
            modes[k, i] = contact["mode"]
    width = poses.shape[1]
    subgoals = np.asarray(plan.get("subgoals") or np.empty((0, width)), float).reshape(-1, width)
    return PlanArrays(poses, tuple(q), points, normals, forces, modes, subgoals)


def check_output_path(path: str | os.PathLike[str], what: str = "figure") -> Path:
    """``path`` as a Path if a file can be written there (its folder exists and is a
    writable folder; the path is not a folder), else :class:`ReconfigError`. Called
    before drawing, so a bad path fails fast."""
    target = Path(path)
    folder = target.parent
    if not folder.is_dir():
        raise ReconfigError(
            f"cannot write the {what} {target}: the folder {folder} does not exist; "
            "allowed: a file in an existing folder"
        )
    if target.is_dir():
        raise ReconfigError(f"cannot write the {what} {target}: it is a folder; allowed: a file")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ReconfigError(f"cannot write the {what} {target}: the folder is not writable")
    return target


# --------------------------------------------------------- geometry for many steps

_outlines = jax.vmap(_outline_world, in_axes=(None, 0, None))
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


def arm_joints(agent: sc.PlanarArmSpec, q: np.ndarray) -> np.ndarray:
    """(N, L+1, 2) base, joints and fingertip centre of ``agent`` at joint angles ``q``
    (N, L), by the kernel's forward kinematics."""
    joints, _ = geometry.evaluate(
        _chains, geometry.arm_model(agent), jnp.asarray(np.asarray(q, float))
    )
    return joints


def object_size(outline: np.ndarray, centre: np.ndarray) -> float:
    """The largest distance of the outline from ``centre``, m."""
    return float(np.max(np.linalg.norm(outline - centre, axis=1)))


def evenly_spaced(steps: int, count: int) -> np.ndarray:
    """At most ``count`` distinct step indices spread evenly over ``range(steps)``, the
    first and the last included."""
    count = max(1, min(int(count), steps))
    if count == 1:
        return np.array([0] if steps == 1 else [steps - 1])
    return np.unique(np.round(np.linspace(0, steps - 1, count)).astype(int))


def placement_at(agent: sc.PlanarArmSpec, joints, point, normal) -> AgentPlacement:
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


def plan_title(scene: sc.Scene, plan: Mapping, steps: int, width: int = 80) -> str:
    """``"<scene>: <status>, N steps"``, and the message (wrapped) if the plan failed."""
    status = plan.get("status", "?")
    title = f"{scene.name}: {status}, {steps} step{'s' if steps != 1 else ''}"
    message = str(plan.get("message") or "").strip()
    if status != "solved" and message:
        title += "\n" + textwrap.fill(message, width=width)
    return title


def instant_colours(count: int) -> list:
    cmap = mpl.colormaps[INSTANT_COLOURMAP]
    low, high = INSTANT_RANGE
    return [cmap(x) for x in np.linspace(low, high, count)] if count > 1 else [cmap(low)]


def draw_obstacles(ax: Axes, scene: sc.Scene, label: str = "obstacle") -> list[np.ndarray]:
    """The scene's obstacles as filled polygons (the scene figure's style); returns
    their vertices."""
    polygons = geometry.obstacle_polygons(scene.environment)
    for k, vertices in enumerate(polygons):
        ax.add_patch(
            Polygon(
                vertices,
                closed=True,
                facecolor=OBSTACLE_FACE,
                edgecolor=OBSTACLE_EDGE,
                linewidth=1.0,
                zorder=1.0,
                gid="obstacle",
                label=label if k == 0 else "_nolegend_",
            )
        )
    return polygons


def set_limits(ax: Axes, points: Sequence[np.ndarray]) -> None:
    """Equal-aspect limits covering ``points`` with the scene figure's margin, metres."""
    points = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in points])
    low, high = points.min(axis=0), points.max(axis=0)
    margin = MARGIN * max(float(np.max(high - low)), 1e-3)
    ax.set_xlim(low[0] - margin, high[0] + margin)
    ax.set_ylim(low[1] - margin, high[1] + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, color="#e6e6e6", linewidth=0.6, zorder=0.0)
    ax.set_axisbelow(True)


def figure_size(ax: Axes, legend_width: float = LEGEND_WIDTH) -> tuple[float, float]:
    """Figure size (in) for ``ax``'s equal-aspect limits, the legend on the right (the
    scene figure's layout)."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    aspect = (y1 - y0) / (x1 - x0)
    height = min(max(AXES_WIDTH * aspect, AXES_MIN), AXES_MAX)
    width = min(max(height / aspect, AXES_MIN), AXES_MAX)
    return width + legend_width + 0.8, height + 0.9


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

    extent += draw_obstacles(ax, scene)
    if scene.environment.obstacles:
        handles.append(ax.patches[-len(scene.environment.obstacles)])

    # The object: start, goal, the poses in between, the last pose of a failed plan.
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
    goal_patch = Polygon(
        goal,
        closed=True,
        fill=False,
        edgecolor=OBJECT_EDGE,
        linestyle=(0, (5, 3)),
        linewidth=1.6,
        zorder=3.3,
        gid="object-goal",
        label="object (goal)",
    )
    ax.add_patch(goal_patch)
    handles += [start_patch, goal_patch]
    pose_handle = None
    for k in faint:
        if k in (0, n_steps - 1):
            continue
        patch = Polygon(
            outlines[int(k)],
            closed=True,
            fill=False,
            edgecolor="0.45",
            linewidth=0.7,
            alpha=0.45,
            zorder=2.2,
            gid="object-pose",
            label="object (along the plan)",
        )
        ax.add_patch(patch)
        pose_handle = pose_handle or patch
    if pose_handle is not None:
        handles.append(pose_handle)
    if plan.get("status") != "solved":
        last = Polygon(
            outlines[n_steps - 1],
            closed=True,
            fill=False,
            edgecolor=FAILED_COLOUR,
            linewidth=1.6,
            zorder=3.2,
            gid="object-last",
            label=f"last reached (step {n_steps - 1})",
        )
        ax.add_patch(last)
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
        (subgoal_line,) = ax.plot(
            data.subgoals[:, 0],
            data.subgoals[:, 1],
            linestyle="none",
            marker="D",
            markersize=5.5,
            markerfacecolor="white",
            markeredgecolor=PATH_COLOUR,
            markeredgewidth=1.2,
            zorder=6.2,
            gid="subgoal",
            label=f"subgoals ({len(data.subgoals)}, with heading)",
        )
        handles.append(subgoal_line)

    # The arms at the drawn steps.
    colours = instant_colours(len(drawn))
    for colour, k in zip(colours, drawn, strict=True):
        k = int(k)
        ax.add_patch(
            Polygon(
                outlines[k],
                closed=True,
                fill=False,
                edgecolor=colour,
                linewidth=1.3,
                zorder=3.0,
                gid="object-instant",
            )
        )
        for i, agent in enumerate(scene.agents):
            joints = arm_joints(agent, data.q[i][k : k + 1])[0]
            placement = placement_at(agent, joints, data.points[k, i], data.normals[k, i])
            _draw_arm(ax, agent, placement, colour)
            extent += [joints - agent.link_radius, joints + agent.link_radius]
            extent.append(joints[-1] + agent.tip_radius * np.array([[1, 1], [-1, -1]]))
        ax.plot(
            data.points[k, :, 0],
            data.points[k, :, 1],
            linestyle="none",
            marker="o",
            markersize=3.5,
            markerfacecolor="black",
            markeredgecolor="white",
            markeredgewidth=0.6,
            zorder=7.0,
            gid="contact-point",
        )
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
    ax.legend(
        handles=handles,
        labels=[h.get_label() for h in handles],
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0.0,
        fontsize="small",
        frameon=False,
    )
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
    figure = Figure(layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    try:
        draw_plan_path(ax, scene, plan, instants=instants)
        figure.set_size_inches(*figure_size(ax))
        with atomic_path(target) as temporary:
            figure.savefig(temporary, format="png", dpi=dpi)
    finally:
        figure.clear()
    return target
