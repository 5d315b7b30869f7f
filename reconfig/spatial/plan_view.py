"""A spatial plan (``dimension = 3``) for the viewer: the same geometry as ``reconfig
animate`` draws (:mod:`reconfig.spatial.animation`), as plotly traces.

- Still: the obstacles (an axis-aligned box much larger than the rest, a table, is cut
  to the box shown, as in the GIF; meshes from their STL faces), the goal as a ghost,
  the object centre's whole path, the subgoals, the robots' bases.
- Per frame: the object's surface (:func:`reconfig.spatial.scene_view.object_grids`,
  every other grid line) at the plan's pose, in two tones by octant of its own frame,
  and its body axes; every robot's collision bodies as capsules
  (:func:`reconfig.spatial.scene_view.robot_poses` at the plan's joint vectors: DH arms
  and URDF robots alike), joint dots and fingertip spheres; the contact points
  coloured by mode; the contact forces as arrows at one scale (``1 cm = X N``, from
  the plan's largest force, as the GIF's); optional friction cones (hidden until
  switched on in the legend); the path so far.

The figure's geometry helpers (``rotation_of_quaternion``, ``box_corners``,
``mesh_triangles``, ...) are used as they are, so the page and the GIF agree by
construction.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from reconfig.config import scene as sc
from reconfig.figures.drawing import (
    FORCE_COLOUR,
    OBJECT_EDGE,
    OBJECT_FACE,
    OBSTACLE_FACE,
    PATH_COLOUR,
    arm_colour,
    force_scale,
)
from reconfig.figures.plan_path import evenly_spaced, plan_title
from reconfig.spatial import scene as sp
from reconfig.spatial.model import bounding_radius
from reconfig.spatial.plan_path import spatial_plan_arrays
from reconfig.spatial.robot_model import scene_robots
from reconfig.spatial.scene_view import (
    AXIS_LENGTH,
    BODY_AXIS_COLOURS,
    FORCE_LENGTH,
    MODE_COLOURS,
    OBJECT_SHADE,
    axis_aligned,
    box_corners,
    box_faces,
    choose_view,
    ellipsoid_grid,
    link_robots,
    mesh_triangles,
    object_grids,
    robot_colours,
    robot_poses,
    robot_reach,
    rotation_of_quaternion,
    scene_extent,
    to_world,
)
from reconfig.viewer import meshes, traces
from reconfig.viewer.view_data import PlanView, page_data, timeline

__all__ = ["object_mesh_local", "plan_view"]

CONE_FRACTION = 0.6  # friction cone length, of the object's bounding radius
HEAD_FRACTION = 0.25  # arrow head length, of the object's bounding radius
OBSTACLE_OPACITY, GOAL_OPACITY, OBJECT_OPACITY, CONE_OPACITY = 0.35, 0.18, 1.0, 0.3
TIP_OPACITY = 0.6  # the contact point inside the fingertip shows through


def _coarse(grid: np.ndarray) -> np.ndarray:
    """Every other row and column of a (R, C, 3) grid where that keeps both ends."""
    rows = slice(None, None, 2) if grid.shape[0] > 3 and grid.shape[0] % 2 == 1 else slice(None)
    cols = slice(None, None, 2) if grid.shape[1] > 3 and grid.shape[1] % 2 == 1 else slice(None)
    return grid[rows, cols]


def object_mesh_local(shape: sp.SpatialShape) -> tuple[meshes.Mesh, np.ndarray]:
    """The object's surface mesh in its own frame (:func:`object_grids`, coarsened) and
    whether each face lies in an octant of positive sign product (its tone)."""
    vertices, faces, offset = [], [], 0
    for grid in object_grids(shape):
        piece = meshes.grid_mesh(_coarse(grid))
        vertices.append(piece.vertices)
        faces.append(piece.faces + offset)
        offset += len(piece.vertices)
    mesh = meshes.Mesh(np.concatenate(vertices), np.concatenate(faces))
    centres = mesh.vertices[mesh.faces].mean(axis=1)
    octant = np.prod(np.where(centres >= 0.0, 1.0, -1.0), axis=1) > 0
    return mesh, octant


def _quads_mesh(quads: np.ndarray) -> meshes.Mesh:
    quads = np.asarray(quads, float).reshape(-1, 4, 3)
    base = 4 * np.arange(len(quads))[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return meshes.Mesh(quads.reshape(-1, 3), faces)


def _obstacle_traces(scene: sc.Scene, low: np.ndarray, high: np.ndarray) -> list[dict]:
    out = []
    for k, obstacle in enumerate(scene.environment.obstacles):
        name = f"obstacle {k}"
        if isinstance(obstacle, sp.BoxObstacle):
            R = rotation_of_quaternion(obstacle.quat)
            if axis_aligned(R):
                half = np.abs(R) @ np.asarray(obstacle.half_extents, float)
                box_low = np.maximum(np.asarray(obstacle.center) - half, low)
                box_high = np.minimum(np.asarray(obstacle.center) + half, high)
                box_high = np.maximum(box_high, box_low + 1e-4)  # wholly outside: a sliver
                corners = box_corners(
                    0.5 * (box_low + box_high), 0.5 * (box_high - box_low), np.eye(3)
                )
            else:
                corners = box_corners(obstacle.center, obstacle.half_extents, R)
            shape = _quads_mesh(box_faces(corners))
            name = f"obstacle {k} (box)"
        elif isinstance(obstacle, sp.SphereObstacle):
            grid = ellipsoid_grid((obstacle.radius,) * 3, rows=9, cols=17)
            shape = meshes.grid_mesh(grid + np.asarray(obstacle.center))
            name = f"obstacle {k} (sphere)"
        else:
            shape = meshes.triangles_mesh(mesh_triangles(obstacle))
            name = f"obstacle {k} ({obstacle.resolved.name})"
        out.append(
            traces.mesh(shape, OBSTACLE_FACE, "obstacle", name, OBSTACLE_OPACITY, group="obstacles")
        )
    return out


def _arrows(points: np.ndarray, vectors: np.ndarray, head: float):
    """Force arrows from ``points`` (n, 3) along ``vectors`` (n, 3) m: the shafts as
    one polyline and the heads as cones of ``head`` m (shorter arrows, shorter heads)."""
    lengths = np.linalg.norm(vectors, axis=1)
    tips = points + vectors
    shafts = traces.segments([np.stack([p, t]) for p, t in zip(points, tips, strict=True)])
    back = np.where(
        lengths[:, None] > 1e-12, -vectors / np.maximum(lengths, 1e-12)[:, None], [0, 0, 1.0]
    )
    heads = meshes.join(meshes.cones(tips, back, np.minimum(head, 0.5 * lengths), np.radians(22.0)))
    return shafts, heads


def _friction_cones(scene: sc.Scene, points: np.ndarray, normals: np.ndarray, length: float):
    mu = np.array([agent.friction for agent in scene.agents])
    return meshes.join(meshes.cones(points, -normals, length, np.arctan(mu)))


def plan_view(scene: sc.Scene, plan: Mapping, max_frames: int = 120) -> PlanView:
    """The :class:`PlanView` of a spatial plan (see the module docstring)."""
    data = spatial_plan_arrays(scene, plan)
    shown = evenly_spaced(data.steps, max_frames)
    at = robot_poses(scene, data.joints[shown])
    size = bounding_radius(scene.object.shape)
    largest = float(np.max(np.linalg.norm(data.forces, axis=-1)))
    metres_per_newton, force_label = force_scale(largest, size, FORCE_LENGTH)
    points, forces, normals = data.points[shown], data.forces[shown], data.normals[shown]
    poses = data.poses[shown]
    goal = np.asarray(scene.object.goal, float)

    reach = [points, points + metres_per_newton * forces]
    for centre in (data.poses[:, :3], goal[None, :3]):
        reach += [centre - AXIS_LENGTH * size, centre + AXIS_LENGTH * size]
    reach += robot_reach(scene, at)
    extent = scene_extent(scene, reach)
    view = choose_view(scene, data.poses[0, :3])

    robots = scene_robots(scene)
    layout = robots.kernel.layout
    radii = np.asarray(robots.kernel.body_radius)
    link_robot = link_robots(robots)
    tips = set(layout.tip_bodies)
    bodies_of = [
        [b for b in range(len(radii)) if b not in tips and link_robot[layout.body_links[b]] == r]
        for r in range(len(robots.robots))
    ]
    colours = robot_colours(scene)
    names = [agent.name for agent in scene.agents]
    tip_radii = np.array([agent.tip_radius for agent in scene.agents])

    local, octant = object_mesh_local(scene.object.shape)
    tones = np.where(octant, OBJECT_FACE, OBJECT_SHADE)
    axis_length = AXIS_LENGTH * size
    axis_colours = [c for c in BODY_AXIS_COLOURS for _ in range(3)]

    def object_axes(pose) -> np.ndarray:
        R = rotation_of_quaternion(np.asarray(pose, float)[3:])
        ends = [np.stack([pose[:3], pose[:3] + axis_length * R[:, k]]) for k in range(3)]
        return traces.segments(ends)

    # The moving traces, each a function of the frame j.
    moving = []  # (trace at frame 0, function j -> the changed data)

    def add(trace: dict, change) -> None:
        moving.append((trace, change))

    def object_vertices(j):
        return to_world(poses[j], local.vertices)

    add(
        traces.mesh(
            meshes.Mesh(object_vertices(0), local.faces), OBJECT_FACE, "object", "object",
            OBJECT_OPACITY, facecolor=tones,
        ),
        lambda j: traces.mesh_vertices(object_vertices(j)),
    )  # fmt: skip
    add(
        traces.lines(
            object_axes(poses[0]), axis_colours, 6, "object-axes", "object axes (x, y, z)"
        ),
        lambda j: traces.mesh_vertices(object_axes(poses[j])),
    )
    for r, entry in enumerate(robots.robots):
        ends = at.bodies[:, bodies_of[r]]  # (F, B_r, 2, 3)
        capsules = meshes.join(meshes.capsules(ends, radii[bodies_of[r]]))
        add(
            traces.mesh(
                meshes.Mesh(capsules.vertices[0], capsules.faces), colours[r], "robot", entry.name
            ),
            lambda j, v=capsules.vertices: traces.mesh_vertices(v[j]),
        )
    add(
        traces.markers(at.joints[0], "white", 3, "joints", "joints", legend=False),
        lambda j: traces.mesh_vertices(at.joints[j]),
    )
    for i, agent in enumerate(scene.agents):
        tip = meshes.spheres(at.tips[:, i], agent.tip_radius)
        add(
            traces.mesh(
                meshes.Mesh(tip.vertices[0], tip.faces), arm_colour(i), "fingertip",
                f"fingertip {agent.name}", TIP_OPACITY,
            ),
            lambda j, v=tip.vertices: traces.mesh_vertices(v[j]),
        )  # fmt: skip

    def contact_data(j):
        colours_j = [MODE_COLOURS[m] for m in data.modes[shown[j]]]
        text = [f"{n}: {m}" for n, m in zip(names, data.modes[shown[j]], strict=True)]
        return {**traces.mesh_vertices(points[j]), "marker.color": colours_j, "text": text}

    contacts = traces.markers(points[0], "white", 6, "contacts", "contact points")
    contacts.update(contact_data(0))
    contacts["marker"]["color"] = contacts.pop("marker.color")
    add(contacts, lambda j: _frame_markers(contact_data(j)))

    head = HEAD_FRACTION * size
    shafts, heads = zip(
        *(_arrows(points[j], metres_per_newton * forces[j], head) for j in range(len(shown))),
        strict=True,
    )
    add(
        traces.lines(shafts[0], FORCE_COLOUR, 5, "forces", force_label, legendgroup="forces"),
        lambda j: traces.mesh_vertices(shafts[j]),
    )
    add(
        traces.mesh(
            heads[0], FORCE_COLOUR, "force-heads", "force heads", legend=False, group="forces"
        ),
        lambda j: traces.mesh_vertices(heads[j].vertices),
    )
    cone_length = CONE_FRACTION * size
    cones = [_friction_cones(scene, points[j], normals[j], cone_length) for j in range(len(shown))]
    add(
        traces.mesh(
            cones[0], "#43a047", "friction-cones", "friction cones (force on object)",
            CONE_OPACITY, visible="legendonly",
        ),
        lambda j: traces.mesh_vertices(cones[j].vertices),
    )  # fmt: skip
    add(
        traces.lines(poses[:1, :3], PATH_COLOUR, 4, "path-so-far", "centre path so far"),
        lambda j: traces.mesh_vertices(data.poses[: shown[j] + 1, :3]),
    )

    goal_mesh = meshes.Mesh(to_world(goal, local.vertices), local.faces)
    still = [
        *_obstacle_traces(scene, extent.low, extent.high),
        traces.mesh(goal_mesh, OBJECT_EDGE, "goal", "goal", GOAL_OPACITY),
        traces.lines(data.poses[:, :3], PATH_COLOUR, 2, "path", "centre path", opacity=0.35),
        traces.markers(at.bases[0], colours, 5, "base", "robot bases", symbol="square"),
    ]
    if len(data.subgoals):
        still.append(
            traces.markers(
                data.subgoals[:, :3], "white", 3, "subgoal", "subgoals", symbol="diamond"
            )
        )
    still += [traces.legend_marker(c, f"contact: {m}") for m, c in MODE_COLOURS.items()]

    failed = plan.get("status") != "solved"
    line = timeline(still, moving, shown, names, data.modes, failed)
    all_traces, frames, captions, kinds = line.traces, line.frames, line.captions, line.kinds

    focus_points = np.concatenate([data.poses[:, :3], points.reshape(-1, 3), goal[None, :3]])
    focus = 0.5 * (focus_points.min(axis=0) + focus_points.max(axis=0))
    radius = float(np.max(np.linalg.norm(focus_points - focus, axis=1))) + 3.0 * size
    page = page_data(
        scene, plan, data, shown, kinds, points, at.tips, forces, metres_per_newton, tip_radii
    )
    return PlanView(
        title=plan_title(scene, plan, data.steps, width=90).replace("\n", "<br>"),
        traces=all_traces,
        frames=frames,
        captions=captions,
        steps=shown,
        low=extent.low,
        high=extent.high,
        focus=focus,
        focus_radius=radius,
        eye_direction=view.camera,
        data=page,
    )


def _frame_markers(change: dict) -> dict:
    """A markers trace's frame data: nested ``marker`` (plotly frames merge a nested
    dictionary into the trace)."""
    out = dict(change)
    out["marker"] = {"color": out.pop("marker.color")}
    return out
