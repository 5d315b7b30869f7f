"""A planar plan (``dimension = 2``) for the viewer: the plane of motion is the floor,
``z = 0``, and everything lies on it, in the geometry ``reconfig animate`` draws
(:mod:`reconfig.planar.animation`).

- Still: the floor, the obstacles (filled polygons), the goal as a ghost with its
  outline, the object's whole path, the subgoals, the arms' bases.
- Per frame: the object (filled outline, :func:`reconfig.planar.plan_path.
  object_outlines` at the plan's pose) and its frame axes (x red, y blue); every arm
  at the plan's joint angles (:func:`reconfig.planar.plan_path.arm_joints`: links as
  capsules, joint dots, fingertip discs); the contact points coloured by mode; the
  forces as arrows at one scale (``1 cm = X N``, the GIF's); optional friction cones
  (hidden until switched on in the legend); the path so far.

Layers are stacked a fraction of a millimetre apart in ``z`` so they do not flicker.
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
from reconfig.figures.plan_path import evenly_spaced, plan_arrays, plan_title
from reconfig.planar import model as geometry
from reconfig.planar.plan_path import arm_joints, object_outlines, object_size
from reconfig.planar.scene_view import FORCE_LENGTH, FRAME_LENGTH, FRAME_X, FRAME_Y, capsule_outline
from reconfig.spatial.scene_view import MODE_COLOURS
from reconfig.viewer import meshes, traces
from reconfig.viewer.view_data import PlanView, page_data, timeline

__all__ = ["OUTLINE_POINTS", "plan_view"]

OUTLINE_POINTS = 120  # boundary samples of the object's outline
CAPSULE_ARC = 6  # points on each half circle of a link
DISC_POINTS = 20
CONE_FRACTION = 0.5  # friction cone length, of the object's size
HEAD_FRACTION = 0.15  # arrow head length, of the object's size
FLOOR_MARGIN = 0.05  # m around the drawing
Z_FLOOR, Z_OBSTACLE, Z_GOAL, Z_OBJECT, Z_ARM, Z_TIP, Z_TOP = (
    -1e-3, -5e-4, 0.0, 2e-4, 4e-4, 6e-4, 1e-3,
)  # fmt: skip
CONE_COLOUR = "#43a047"


def _flat(*args, **kw) -> dict:
    """A mesh on the floor: flat colour (no lighting on a horizontal face)."""
    return traces.mesh(*args, lit=False, **kw)


def _lift(points: np.ndarray, z: float) -> np.ndarray:
    points = np.asarray(points, float)
    return np.concatenate([points, np.full((*points.shape[:-1], 1), z)], axis=-1)


def _arrows(points: np.ndarray, vectors: np.ndarray, head: float):
    """Force arrows in the plane: shafts as one polyline, heads as flat triangles."""
    lengths = np.linalg.norm(vectors, axis=1)
    tips = points + vectors
    direction = np.where(
        lengths[:, None] > 1e-12, vectors / np.maximum(lengths, 1e-12)[:, None], [1.0, 0.0]
    )
    side = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    h = np.minimum(head, 0.5 * lengths)[:, None]
    triangles = np.stack(
        [tips, tips - h * direction + 0.5 * h * side, tips - h * direction - 0.5 * h * side], 1
    )
    shafts = traces.segments(
        [_lift(np.stack([p, t]), Z_TOP) for p, t in zip(points, tips, strict=True)]
    )
    faces = 3 * np.arange(len(points))[:, None] + np.arange(3)
    return shafts, meshes.Mesh(_lift(triangles.reshape(-1, 2), Z_TOP), faces.reshape(-1, 3))


def _cones(points, normals, friction, length):
    """Flat friction cones: wedges from each contact into the object, half angle atan(mu)."""
    wedges = []
    for p, n, mu in zip(points, normals, friction, strict=True):
        inward = np.arctan2(-n[1], -n[0])
        half = np.arctan(mu)
        angles = inward + np.linspace(-half, half, 7)
        arc = p + length * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        wedges.append(np.concatenate([p[None], arc]))
    wedges = np.stack(wedges)  # (n, 8, 2): a fan from the apex
    k = wedges.shape[1]
    faces = np.stack([np.zeros(k - 2, int), np.arange(1, k - 1), np.arange(2, k)], axis=1)
    mesh = meshes.join(meshes.Mesh(_lift(wedges, Z_TOP), faces))
    return mesh


def plan_view(scene: sc.Scene, plan: Mapping, max_frames: int = 120) -> PlanView:
    """The :class:`PlanView` of a planar plan (see the module docstring)."""
    data = plan_arrays(scene, plan)
    shown = evenly_spaced(data.steps, max_frames)
    poses = data.poses[shown]
    outlines = object_outlines(scene, poses, samples=OUTLINE_POINTS)
    goal_pose = np.asarray(scene.object.goal, float)
    goal = object_outlines(scene, goal_pose[None], samples=OUTLINE_POINTS)[0]
    joints = [arm_joints(agent, data.q[i][shown]) for i, agent in enumerate(scene.agents)]
    points, forces, normals = data.points[shown], data.forces[shown], data.normals[shown]
    com_object = geometry.mass_properties(scene.object).com_object
    size = object_size(outlines[0], geometry.com_world(poses[0], com_object))
    largest = float(np.max(np.linalg.norm(data.forces, axis=-1)))
    metres_per_newton, force_label = force_scale(largest, size, FORCE_LENGTH)
    names = [agent.name for agent in scene.agents]
    obstacles = geometry.obstacle_polygons(scene.environment)

    reach = [goal, outlines.reshape(-1, 2), (points + metres_per_newton * forces).reshape(-1, 2)]
    for agent, chain in zip(scene.agents, joints, strict=True):
        pad = max(agent.link_radius, agent.tip_radius)
        reach += [chain.reshape(-1, 2) - pad, chain.reshape(-1, 2) + pad]
    reach += obstacles
    flat = np.concatenate(reach)
    low2, high2 = flat.min(axis=0) - FLOOR_MARGIN, flat.max(axis=0) + FLOOR_MARGIN
    depth = 0.1 * float(np.max(high2 - low2))
    low, high = np.array([*low2, -0.5 * depth]), np.array([*high2, 0.5 * depth])

    moving = []

    def add(trace: dict, change) -> None:
        moving.append((trace, change))

    fill = meshes.fan(outlines, Z_OBJECT)
    add(
        _flat(meshes.Mesh(fill.vertices[0], fill.faces), OBJECT_FACE, "object", "object"),
        lambda j: traces.mesh_vertices(fill.vertices[j]),
    )
    rim = _lift(np.concatenate([outlines, outlines[:, :1]], axis=1), Z_TOP)
    add(
        traces.lines(rim[0], OBJECT_EDGE, 3, "object-outline", "object outline", legend=False),
        lambda j: traces.mesh_vertices(rim[j]),
    )
    frame_length = FRAME_LENGTH * size

    def frame_axes(pose) -> np.ndarray:
        c, s = np.cos(pose[2]), np.sin(pose[2])
        o = np.asarray(pose[:2], float)
        ends = [np.stack([o, o + frame_length * np.array(a)]) for a in ((c, s), (-s, c))]
        return traces.segments([_lift(e, Z_TOP) for e in ends])

    axis_colours = [FRAME_X] * 3 + [FRAME_Y] * 2
    add(
        traces.lines(frame_axes(poses[0]), axis_colours, 5, "object-axes", "object frame (x, y)"),
        lambda j: traces.mesh_vertices(frame_axes(poses[j])),
    )
    for i, agent in enumerate(scene.agents):
        chain = joints[i]  # (F, L+1, 2)
        links = np.stack(
            [
                np.stack(
                    [
                        capsule_outline(c[k], c[k + 1], agent.link_radius, CAPSULE_ARC)
                        for k in range(len(agent.links))
                    ]
                )
                for c in chain
            ]
        )  # (F, L, K, 2)
        body = meshes.join(meshes.fan(links, Z_ARM))
        add(
            _flat(meshes.Mesh(body.vertices[0], body.faces), arm_colour(i), "robot", agent.name),
            lambda j, v=body.vertices: traces.mesh_vertices(v[j]),
        )
        u = np.linspace(0.0, 2.0 * np.pi, DISC_POINTS, endpoint=False)
        circle = agent.tip_radius * np.stack([np.cos(u), np.sin(u)], axis=1)
        disc = meshes.fan(chain[:, -1, None, :] + circle, Z_TIP)
        add(
            _flat(
                meshes.Mesh(disc.vertices[0], disc.faces), arm_colour(i), "fingertip",
                f"fingertip {agent.name}", legend=False,
            ),
            lambda j, v=disc.vertices: traces.mesh_vertices(v[j]),
        )  # fmt: skip
    inner = _lift(np.concatenate([c[:, 1:-1] for c in joints], axis=1), Z_TOP)
    add(
        traces.markers(inner[0], "white", 3, "joints", "joints", legend=False),
        lambda j: traces.mesh_vertices(inner[j]),
    )

    def contact_data(j):
        modes = data.modes[shown[j]]
        return {
            **traces.mesh_vertices(_lift(points[j], Z_TOP)),
            "marker": {"color": traces.css([MODE_COLOURS[m] for m in modes])},
            "text": [f"{n}: {m}" for n, m in zip(names, modes, strict=True)],
        }

    contacts = traces.markers(_lift(points[0], Z_TOP), "white", 5, "contacts", "contact points")
    first_contacts = contact_data(0)
    contacts["marker"]["color"] = first_contacts["marker"]["color"]
    contacts["text"] = first_contacts["text"]
    add(contacts, contact_data)

    head = HEAD_FRACTION * size
    arrows = [_arrows(points[j], metres_per_newton * forces[j], head) for j in range(len(shown))]
    add(
        traces.lines(arrows[0][0], FORCE_COLOUR, 5, "forces", force_label, legendgroup="forces"),
        lambda j: traces.mesh_vertices(arrows[j][0]),
    )
    add(
        _flat(
            arrows[0][1], FORCE_COLOUR, "force-heads", "force heads", legend=False, group="forces"
        ),
        lambda j: traces.mesh_vertices(arrows[j][1].vertices),
    )
    friction = [agent.friction for agent in scene.agents]
    cones = [
        _cones(points[j], normals[j], friction, CONE_FRACTION * size) for j in range(len(shown))
    ]
    add(
        _flat(
            cones[0], CONE_COLOUR, "friction-cones", "friction cones (force on object)", 0.35,
            visible="legendonly",
        ),
        lambda j: traces.mesh_vertices(cones[j].vertices),
    )  # fmt: skip
    add(
        traces.lines(
            _lift(poses[:1, :2], Z_TOP), PATH_COLOUR, 4, "path-so-far", "centre path so far"
        ),
        lambda j: traces.mesh_vertices(_lift(data.poses[: shown[j] + 1, :2], Z_TOP)),
    )

    floor = np.array(
        [[low2[0], low2[1]], [high2[0], low2[1]], [high2[0], high2[1]], [low2[0], high2[1]]]
    )
    goal_rim = _lift(np.concatenate([goal, goal[:1]]), Z_GOAL)
    bases = _lift(np.stack([c[0, 0] for c in joints]), Z_TOP)
    base_colours = [arm_colour(i) for i in range(len(joints))]
    still = [
        _flat(meshes.fan(floor, Z_FLOOR), "#eeeeee", "floor", "plane of motion", legend=False),
        *[
            _flat(meshes.fan(p, Z_OBSTACLE), OBSTACLE_FACE, "obstacle", f"obstacle {k}")
            for k, p in enumerate(obstacles)
        ],
        _flat(meshes.fan(goal, Z_GOAL), OBJECT_EDGE, "goal", "goal", 0.25),
        traces.lines(goal_rim, OBJECT_EDGE, 2, "goal-outline", "goal outline", legend=False),
        traces.lines(
            _lift(data.poses[:, :2], Z_TOP), PATH_COLOUR, 2, "path", "centre path", opacity=0.35
        ),
        traces.markers(bases, base_colours, 5, "base", "arm bases", symbol="square"),
    ]
    if len(data.subgoals):
        still.append(
            traces.markers(
                _lift(data.subgoals[:, :2], Z_TOP),
                "white",
                3,
                "subgoal",
                "subgoals",
                symbol="diamond",
            )
        )
    still += [traces.legend_marker(c, f"contact: {m}") for m, c in MODE_COLOURS.items()]

    failed = plan.get("status") != "solved"
    line = timeline(still, moving, shown, names, data.modes, failed)
    all_traces, frames, captions, kinds = line.traces, line.frames, line.captions, line.kinds

    focus_points = np.concatenate([data.poses[:, :2], points.reshape(-1, 2), goal_pose[None, :2]])
    focus2 = 0.5 * (focus_points.min(axis=0) + focus_points.max(axis=0))
    radius = float(np.max(np.linalg.norm(focus_points - focus2, axis=1))) + 1.5 * size
    elevation, azimuth = np.radians(60.0), np.radians(-90.0)
    eye = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    fingertips = np.stack([chain[:, -1] for chain in joints], axis=1)  # (F, n, 2)
    radii = [agent.tip_radius for agent in scene.agents]
    page = page_data(
        scene, plan, data, shown, kinds, points, fingertips, forces, metres_per_newton, radii
    )
    return PlanView(
        title=plan_title(scene, plan, data.steps, width=90).replace("\n", "<br>"),
        traces=all_traces,
        frames=frames,
        captions=captions,
        steps=shown,
        low=low,
        high=high,
        focus=np.array([*focus2, 0.0]),
        focus_radius=radius,
        eye_direction=eye,
        data=page,
    )
