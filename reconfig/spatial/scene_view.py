"""The spatial (3D) scene figure: obstacles, the object at a pose and its goal, the arms at
joint angles, contact points and forces, to scale, on one matplotlib 3D Axes.

Units and frames: everything is drawn in the world frame, in metres; poses are
``(x, y, z, qw, qx, qy, qz)`` (unit quaternion, scalar first); forces are world vectors in
newtons, the force each agent applies *on the object*, drawn as arrows that start at the
contact point with one scale (``1 cm = X N``, in the legend).

- The object is a shaded surface mesh in two tones by octant of its own frame (so a
  sphere's turn shows), with its body axes as short red/green/blue lines (x, y, z); the
  goal is a faint wireframe.
- Arms are thick lines through their DH frame origins (``kernels.spatial.arm.frames``),
  one colour per agent, joint dots, a square at the base and the fingertip sphere.
- Obstacles are translucent shaded faces. An axis-aligned box much larger than the rest
  of the drawing (a table) is cut to the drawing's extent so it does not shrink the
  view; other obstacles are drawn whole.
- Artists are stacked in a fixed order (floor and obstacles, goal, object, arms, contacts,
  forces) rather than by matplotlib's per-artist depth sort, which flickers in 3D.

Artists carry a ``gid`` (``"arm-<name>"``, ``"object"``, ``"force"``, ...) so tests and the
animation can find them. No global backend is touched: :func:`save_scene_figure`
renders through ``FigureCanvasAgg`` on a free-standing ``Figure``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib import patheffects
from matplotlib.colors import to_rgba
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from kernels.spatial import robots as kr
from reconfig import plan_check_tools as tools
from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.figures.drawing import (
    FORCE_COLOUR,
    OBJECT_EDGE,
    OBJECT_FACE,
    OBSTACLE_EDGE,
    OBSTACLE_FACE,
    arm_colour,
    check_output_path,
    force_scale,
    free_figure,
    legend_outside,
    write_png,
)
from reconfig.spatial import scene as sp
from reconfig.spatial.mesh import load_mesh
from reconfig.spatial.model import bounding_radius
from reconfig.spatial.robot_model import scene_robots

__all__ = [
    "MODE_COLOURS",
    "Extent",
    "View",
    "choose_view",
    "robot_poses",
    "draw_robots",
    "draw_spatial_scene",
    "save_scene_figure",
]

ELEVATION, AZIMUTH = 25.0, -60.0  # degrees, the preferred camera
AZIMUTH_STEP = 15.0  # degrees between the azimuths :func:`choose_view` tries
FIGURE_SIZE = (9.0, 6.5)  # in
DPI = 150
MARGIN = 0.03  # of the largest span of the drawing, on every side
ZOOM = 1.2  # of the 3D box within its axes (matplotlib: 1 fits the box, labels included)
CUT_FACTOR = 1.5  # a box wider than this times the rest of the drawing is cut to it
AXIS_LENGTH = 1.5  # body axes, as a fraction of the object's bounding radius
FORCE_LENGTH = 1.5  # the largest force's arrow, as a fraction of the bounding radius
OBSTACLE_ALPHA = 0.3
FLOOR_ALPHA = 0.35
OBJECT_ALPHA = 0.85

OBJECT_SHADE = "#e0b44c"  # the second tone of the object's octants
BODY_AXIS_COLOURS = ("#d32f2f", "#2e7d32", "#1565c0")  # x, y, z
MODE_COLOURS = {"fixed": "#37474f", "roll": "#00c853", "slide": "#ff6d00"}
"""Contact point colour per contact mode."""

AMBIENT = 0.45  # brightness of a face lit edge-on
_OUTLINE = [patheffects.Stroke(linewidth=7.0, foreground="black"), patheffects.Normal()]

# Stacking (computed_zorder is off: see the module docstring): the floor first, then the
# bodies (obstacles, goal, object, arm links, joints, fingertips) by their depth along the
# camera (:func:`depth_order`), then contacts and forces on top.
Z_FLOOR, Z_BODIES, Z_PATH, Z_CONTACT, Z_FORCE = 0.5, 5.0, 9.0, 10.0, 11.0


@dataclass(frozen=True)
class View:
    """The camera, degrees (matplotlib's ``view_init``)."""

    elevation: float = ELEVATION
    azimuth: float = AZIMUTH

    @property
    def camera(self) -> np.ndarray:
        """World unit vector from the scene towards the camera."""
        e, a = np.radians(self.elevation), np.radians(self.azimuth)
        return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])

    @property
    def light(self) -> np.ndarray:
        """World unit vector towards the light: above the camera, a little to its left."""
        e, a = np.radians(self.elevation + 30.0), np.radians(self.azimuth - 20.0)
        return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])

    def depth_order(self, point) -> float:
        """zorder of a body centred at ``point`` (3,) m: nearer the camera, drawn later."""
        return Z_BODIES + float(np.dot(np.asarray(point, float), self.camera))


def choose_view(scene: sc.Scene, centre) -> View:
    """The camera at :data:`ELEVATION` whose azimuth looks at the arms most from the
    side: among azimuths :data:`AZIMUTH_STEP` apart it maximises the smallest
    ``|sin|`` of the angle between the camera and any robot root's horizontal direction
    from ``centre`` (an arm along the line of sight hides behind the object or covers
    it); ties go to the azimuth nearest :data:`AZIMUTH`."""
    robots = scene_robots(scene)
    roots = [robots.tip_reach(i)[0] for i in range(len(scene.agents))]
    directions = [np.asarray(root[:2], float) - np.asarray(centre, float)[:2] for root in roots]
    angles = [np.arctan2(d[1], d[0]) for d in directions if np.linalg.norm(d) > 1e-9]
    best, best_score = AZIMUTH, -1.0
    for k in range(int(round(180.0 / AZIMUTH_STEP))):
        for sign in (1.0, -1.0):
            azimuth = AZIMUTH + sign * k * AZIMUTH_STEP
            score = min((abs(np.sin(np.radians(azimuth) - t)) for t in angles), default=1.0)
            if score > best_score + 1e-9:
                best, best_score = azimuth, score
    return View(ELEVATION, best)


# --------------------------------------------------------------------------- geometry


def rotation_of_quaternion(quat) -> np.ndarray:
    """(3, 3) rotation of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(quat, float)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def to_world(pose, points_local: np.ndarray) -> np.ndarray:
    """Points (..., 3) of a frame at ``pose`` (7,), in the world."""
    pose = np.asarray(pose, float)
    return points_local @ rotation_of_quaternion(pose[3:]).T + pose[:3]


def ellipsoid_grid(semi_axes, rows: int = 17, cols: int = 33) -> np.ndarray:
    """(rows, cols, 3) local points of an ellipsoid: colatitude by longitude."""
    v = np.linspace(0.0, np.pi, rows)[:, None]
    u = np.linspace(0.0, 2.0 * np.pi, cols)[None, :]
    a, b, c = semi_axes
    return np.stack(
        np.broadcast_arrays(a * np.sin(v) * np.cos(u), b * np.sin(v) * np.sin(u), c * np.cos(v)),
        axis=-1,
    )


def _cylinder_grids(radius: float, length: float, cols: int = 33) -> list[np.ndarray]:
    """Local grids of a cylinder about z: the lateral surface and the two caps."""
    u = np.linspace(0.0, 2.0 * np.pi, cols)[None, :]
    ring = np.stack(np.broadcast_arrays(np.cos(u), np.sin(u), 0.0 * u), axis=-1)
    half = 0.5 * length
    lateral = np.concatenate([radius * ring + [0, 0, -half], radius * ring + [0, 0, half]])
    radii = np.array([0.0, 0.5, 1.0])[:, None, None] * radius
    caps = [radii * ring + [0, 0, z] for z in (-half, half)]
    return [lateral, *caps]


def _quads(grid: np.ndarray) -> np.ndarray:
    """((R-1)(C-1), 4, 3) quadrilaterals of a (R, C, 3) grid."""
    quads = np.stack([grid[:-1, :-1], grid[:-1, 1:], grid[1:, 1:], grid[1:, :-1]], axis=2)
    return quads.reshape(-1, 4, 3)


def object_grids(shape: sp.SpatialShape) -> list[np.ndarray]:
    """The object's surface as (R, C, 3) grids in its own frame, m."""
    if isinstance(shape, sp.Sphere):
        return [ellipsoid_grid((shape.radius,) * 3)]
    if isinstance(shape, sp.Ellipsoid):
        return [ellipsoid_grid(shape.semi_axes)]
    if isinstance(shape, sp.Cylinder):
        return _cylinder_grids(shape.radius, shape.length)
    raise ReconfigError(f"cannot draw object shape {type(shape).__name__}")


def box_corners(center, half_extents, R) -> np.ndarray:
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    return (signs * np.asarray(half_extents, float)) @ np.asarray(R).T + np.asarray(center)


def box_faces(corners: np.ndarray) -> np.ndarray:
    """(6, 4, 3) faces of the box with corners ordered as :func:`box_corners`."""
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return corners[np.array(faces)]


def axis_aligned(R: np.ndarray) -> bool:
    """Whether a rotation only permutes (and flips) the world axes."""
    return bool(np.allclose(np.abs(R), np.round(np.abs(R)), atol=1e-9))


def mesh_triangles(obstacle: sp.MeshObstacle) -> np.ndarray:
    mesh = load_mesh(obstacle.resolved.name, obstacle.resolved.parent)
    vertices = to_world(obstacle.pose, np.asarray(mesh.vertices, float))
    return vertices[np.asarray(mesh.faces)]


@dataclass(frozen=True)
class RobotPoses:
    """Where every robot's parts are at one or more joint vectors (world, m): leading
    axes ``...`` of the joint vectors ``q`` (..., J)."""

    bodies: np.ndarray
    """(..., B, 2, 3) each body's axis (``reconfig.spatial.robot_model``)."""
    joints: np.ndarray
    """(..., M, 3) a point on every movable joint's axis (its link's origin)."""
    bases: np.ndarray
    """(..., R, 3) each robot's root."""
    tips: np.ndarray
    """(..., n, 3) the fingertip centres."""

    def at(self, j: int) -> RobotPoses:
        """The poses at entry ``j`` of the leading axis."""
        return RobotPoses(self.bodies[j], self.joints[j], self.bases[j], self.tips[j])


@jax.jit
def _robot_points(robots, q):
    def one(qk):
        poses = kr.link_poses(robots, qk)
        return kr.bodies(robots, poses), poses[:, :3, 3]

    return jax.vmap(one)(q)


def robot_poses(scene: sc.Scene, q) -> RobotPoses:
    """:class:`RobotPoses` at joint vectors ``q`` (J,) or (S, J) rad (m on prismatic
    joints); :class:`ReconfigError` when ``q`` is not as long as the robots' joint
    vector."""
    robots = scene_robots(scene)
    q = np.asarray(q, float)
    if q.shape[-1] != robots.joints:
        raise ReconfigError(
            f"q: got {q.shape[-1]} joint values; allowed: {robots.joints}, the robots' "
            "joint vector (reconfig.spatial.robot_model)"
        )
    flat = q.reshape(-1, robots.joints)
    layout = robots.kernel.layout
    bodies, origins = (
        np.asarray(x) for x in _robot_points(robots.kernel, jnp.asarray(tools.pad_steps(flat)))
    )
    bodies, origins = bodies[: len(flat)], origins[: len(flat)]
    s = layout.structure
    movable = [i for i, k in enumerate(s.joint_index) if k >= 0]
    roots = [e.link_offset for e in robots.robots]
    lead = q.shape[:-1]
    return RobotPoses(
        bodies=bodies.reshape(*lead, *bodies.shape[1:]),
        joints=origins[:, movable].reshape(*lead, len(movable), 3),
        bases=origins[:, roots].reshape(*lead, len(roots), 3),
        tips=origins[:, list(layout.tip_links)].reshape(*lead, len(layout.tip_links), 3),
    )


def contact_points_from_tips(scene: sc.Scene, pose, tips: np.ndarray) -> np.ndarray:
    """(n, 3) contact points guessed from fingertip centres ``tips`` (n, 3): each
    fingertip sphere's point nearest the object's centre (exact for a sphere object)."""
    toward = np.asarray(pose, float)[:3] - tips
    lengths = np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-12)
    radii = np.array([[agent.tip_radius] for agent in scene.agents])
    return tips + radii * toward / lengths


# ------------------------------------------------------------------------ view extent


@dataclass(frozen=True)
class Extent:
    """The world box shown, m (equal scale on all three axes)."""

    low: np.ndarray
    high: np.ndarray

    @property
    def span(self) -> np.ndarray:
        return self.high - self.low


def scene_extent(scene: sc.Scene, points: Sequence[np.ndarray], margin: float = MARGIN) -> Extent:
    """The box around ``points`` (each (..., 3): the object, arms, forces), spheres,
    meshes and rotated boxes; an axis-aligned box is included along an axis only where it
    is not much wider (:data:`CUT_FACTOR`) than the rest, else it is cut there."""
    focus = [np.asarray(p, float).reshape(-1, 3) for p in points]
    boxes = []
    for obstacle in scene.environment.obstacles:
        if isinstance(obstacle, sp.SphereObstacle):
            c, r = np.asarray(obstacle.center, float), obstacle.radius
            focus.append(np.stack([c - r, c + r]))
        elif isinstance(obstacle, sp.MeshObstacle):
            focus.append(mesh_triangles(obstacle).reshape(-1, 3))
        elif axis_aligned(rotation_of_quaternion(obstacle.quat)):
            R = rotation_of_quaternion(obstacle.quat)
            half = np.abs(R) @ np.asarray(obstacle.half_extents, float)
            boxes.append((np.asarray(obstacle.center) - half, np.asarray(obstacle.center) + half))
        else:
            R = rotation_of_quaternion(obstacle.quat)
            focus.append(box_corners(obstacle.center, obstacle.half_extents, R))
    stacked = np.concatenate(focus)
    low, high = stacked.min(axis=0), stacked.max(axis=0)
    span = np.maximum(high - low, 1e-3)
    new_low, new_high = low.copy(), high.copy()
    for box_low, box_high in boxes:
        small = (box_high - box_low) <= CUT_FACTOR * span
        new_low = np.where(small, np.minimum(new_low, box_low), new_low)
        new_high = np.where(small, np.maximum(new_high, box_high), new_high)
    pad = margin * float(np.max(new_high - new_low))
    return Extent(new_low - pad, new_high + pad)


def set_view(ax: Axes3D, view: View, extent: Extent) -> None:
    """Limits, equal scale, camera and axis labels."""
    ax.set_xlim(extent.low[0], extent.high[0])
    ax.set_ylim(extent.low[1], extent.high[1])
    ax.set_zlim(extent.low[2], extent.high[2])
    ax.set_box_aspect(tuple(extent.span), zoom=ZOOM)
    ax.view_init(elev=view.elevation, azim=view.azimuth)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.computed_zorder = False
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.97, 0.97, 0.97, 1.0))
    ax.tick_params(labelsize="x-small")


# --------------------------------------------------------------------------- drawing


def _shaded(polygons: np.ndarray, rgba: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Face colours (N, 4) lit from ``light`` (two-sided Lambert, so a face's
    vertex order does not matter)."""
    if polygons.shape[1] >= 4:  # the diagonals: robust where a quad collapses at a pole
        normals = np.cross(polygons[:, 2] - polygons[:, 0], polygons[:, 3] - polygons[:, 1])
    else:
        normals = np.cross(polygons[:, 1] - polygons[:, 0], polygons[:, 2] - polygons[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    lit = np.abs(normals @ light)
    brightness = AMBIENT + (1.0 - AMBIENT) * lit
    out = rgba.copy()
    out[:, :3] *= brightness[:, None]
    return out


def _surface(ax, view, polygons, colours, zorder, gid, alpha=1.0, edge=None, linewidth=0.0):
    """Shaded polygons (N, K, 3) with one colour each (or one for all)."""
    polygons = np.asarray(polygons, float)
    rgba = np.array([to_rgba(c, alpha) for c in np.broadcast_to(colours, len(polygons))])
    collection = Poly3DCollection(
        polygons,
        facecolors=_shaded(polygons, rgba, view.light),
        edgecolors=edge if edge is not None else "none",
        linewidths=linewidth,
        zorder=zorder,
        gid=gid,
    )
    ax.add_collection3d(collection)
    return collection


def draw_obstacles(ax: Axes3D, view: View, scene: sc.Scene, extent: Extent) -> list:
    """The obstacles as translucent shaded faces; an axis-aligned box is cut to
    ``extent`` (a box lying at the bottom of the view, a floor, is more opaque)."""
    artists = []
    for obstacle in scene.environment.obstacles:
        if isinstance(obstacle, sp.BoxObstacle):
            R = rotation_of_quaternion(obstacle.quat)
            if axis_aligned(R):
                half = np.abs(R) @ np.asarray(obstacle.half_extents, float)
                low = np.maximum(np.asarray(obstacle.center) - half, extent.low)
                high = np.minimum(np.asarray(obstacle.center) + half, extent.high)
                if np.any(high <= low):
                    continue  # wholly outside the view
                corners = box_corners(0.5 * (low + high), 0.5 * (high - low), np.eye(3))
                floor = high[2] <= extent.low[2] + 0.25 * extent.span[2]
            else:
                corners = box_corners(obstacle.center, obstacle.half_extents, R)
                floor = False
            alpha = FLOOR_ALPHA if floor else OBSTACLE_ALPHA
            zorder = Z_FLOOR if floor else view.depth_order(corners.mean(axis=0))
            quads = box_faces(corners)
            artists.append(
                _surface(
                    ax, view, quads, OBSTACLE_FACE, zorder, "obstacle", alpha, OBSTACLE_EDGE, 0.6
                )
            )
        elif isinstance(obstacle, sp.SphereObstacle):
            grid = ellipsoid_grid((obstacle.radius,) * 3) + np.asarray(obstacle.center)
            artists.append(
                _surface(
                    ax,
                    view,
                    _quads(grid),
                    OBSTACLE_FACE,
                    view.depth_order(obstacle.center),
                    "obstacle",
                    OBSTACLE_ALPHA,
                )
            )
        else:
            triangles = mesh_triangles(obstacle)
            artists.append(
                _surface(
                    ax,
                    view,
                    triangles,
                    OBSTACLE_FACE,
                    view.depth_order(triangles.reshape(-1, 3).mean(axis=0)),
                    "obstacle",
                    OBSTACLE_ALPHA,
                    OBSTACLE_EDGE,
                    0.3,
                )
            )
    return artists


def draw_goal(ax: Axes3D, view: View, scene: sc.Scene) -> Line3DCollection:
    """The object at its goal as a faint wireframe."""
    segments = []
    for grid in object_grids(scene.object.shape):
        world = to_world(scene.object.goal, grid[:, ::2] if grid.shape[1] > 8 else grid)
        segments += list(world)  # rows
        segments += list(world.transpose(1, 0, 2))  # columns
    goal = Line3DCollection(
        segments,
        colors=OBJECT_EDGE,
        linewidths=0.6,
        alpha=0.45,
        zorder=view.depth_order(scene.object.goal[:3]),
        gid="goal",
    )
    ax.add_collection3d(goal)
    return goal


def draw_object(ax: Axes3D, view: View, scene: sc.Scene, pose) -> list:
    """The object's shaded surface at ``pose`` (a little translucent, so what is behind it
    shows) and its body axes."""
    pose = np.asarray(pose, float)
    zorder = view.depth_order(pose[:3])
    artists = []
    for grid in object_grids(scene.object.shape):
        local = _quads(grid)
        centres = local.mean(axis=1)
        octant = np.prod(np.where(centres >= 0.0, 1.0, -1.0), axis=1) > 0
        colours = np.where(octant, OBJECT_FACE, OBJECT_SHADE)
        world = to_world(pose, local)
        artists.append(_surface(ax, view, world, colours, zorder, "object", OBJECT_ALPHA))
    R = rotation_of_quaternion(pose[3:])
    length = AXIS_LENGTH * bounding_radius(scene.object.shape)
    for k, colour in enumerate(BODY_AXIS_COLOURS):
        (line,) = ax.plot(
            *np.stack([pose[:3], pose[:3] + length * R[:, k]]).T,
            color=colour,
            linewidth=2.0,
            zorder=zorder + 1e-3,
            gid="object-axis",
        )
        artists.append(line)
    return artists


def robot_colours(scene: sc.Scene) -> list:
    """Per robot (``reconfig.spatial.robot_model``), the colour of its first agent."""
    robots = scene_robots(scene)
    return [arm_colour(robots.agent_robot.index(r)) for r in range(len(robots.robots))]


def draw_robots(ax: Axes3D, view: View, scene: sc.Scene, at: RobotPoses) -> list:
    """Every robot at one joint vector (``at``, unbatched): a thick line per body in its
    robot's colour (each stacked by its own depth, gid ``arm-<robot>``; a sphere body is
    a dot), joint dots, the base squares and each agent's fingertip sphere in the
    agent's colour (gid ``fingertip-<agent>``)."""
    robots = scene_robots(scene)
    layout = robots.kernel.layout
    colours = robot_colours(scene)
    radii = np.asarray(robots.kernel.body_radius)
    link_robot = link_robots(robots)
    tips = set(layout.tip_bodies)
    artists = []
    for b, axis in enumerate(at.bodies):
        if b in tips:
            continue
        r = link_robot[layout.body_links[b]]
        (link,) = ax.plot(
            *axis.T,
            color=colours[r],
            linewidth=5.0 if radii[b] >= 0.008 else 3.5,
            solid_capstyle="round",
            path_effects=_OUTLINE,
            zorder=view.depth_order(axis.mean(axis=0)),
            gid=f"arm-{robots.robots[r].name}",
        )
        artists.append(link)
    for r, base in enumerate(at.bases):
        (marker,) = ax.plot(
            *base[:, None],
            linestyle="none",
            marker="s",
            markersize=9.0,
            markerfacecolor=colours[r],
            markeredgecolor="black",
            markeredgewidth=0.8,
            zorder=view.depth_order(base) + 1e-3,
            gid=f"base-{robots.robots[r].name}",
        )
        artists.append(marker)
    for origin in at.joints:
        (marker,) = ax.plot(
            *origin[:, None],
            linestyle="none",
            marker="o",
            markersize=4.5,
            markerfacecolor="white",
            markeredgecolor="black",
            markeredgewidth=0.8,
            zorder=view.depth_order(origin) + 1e-3,
            gid="joint",
        )
        artists.append(marker)
    for i, agent in enumerate(scene.agents):
        tip = ellipsoid_grid((agent.tip_radius,) * 3, rows=7, cols=13) + at.tips[i]
        zorder = view.depth_order(at.tips[i]) + 2e-3
        artists.append(
            _surface(ax, view, _quads(tip), arm_colour(i), zorder, f"fingertip-{agent.name}")
        )
    return artists


def link_robots(robots) -> list[int]:
    """The robot of each link of the joined tree (-1: the world root)."""
    owner = [-1] * len(robots.kernel.layout.structure.parents)
    for r, e in enumerate(robots.robots):
        for i in range(len(e.tree.links)):
            owner[e.link_offset + i] = r
    return owner


def robot_reach(scene: sc.Scene, at: RobotPoses) -> list[np.ndarray]:
    """Points that bound the drawn robots (their bodies padded by their radii)."""
    radii = np.asarray(scene_robots(scene).kernel.body_radius)
    ends = at.bodies.reshape(-1, len(radii), 2, 3)
    pad = radii[None, :, None, None]
    return [(ends - pad).reshape(-1, 3), (ends + pad).reshape(-1, 3)]


def draw_contacts(ax: Axes3D, points, forces=None, modes=None, metres_per_newton=0.0) -> list:
    """Contact points (n, 3), coloured by mode when ``modes`` are given, and the forces
    on the object (n, 3) N as arrows from them, ``metres_per_newton`` long per newton."""
    points = np.asarray(points, float).reshape(-1, 3)
    colours = [MODE_COLOURS.get(m, "white") for m in modes] if modes is not None else "white"
    artists = []
    if forces is not None and metres_per_newton > 0.0:
        vectors = metres_per_newton * np.asarray(forces, float).reshape(-1, 3)
        arrows = ax.quiver(
            *points.T,
            *vectors.T,
            color=FORCE_COLOUR,
            linewidth=2.2,
            arrow_length_ratio=0.25,
            zorder=Z_FORCE,
            gid="force",
        )
        artists.append(arrows)
    dots = ax.scatter(
        *points.T,
        s=30.0,
        c=colours,
        edgecolors="black",
        linewidths=0.8,
        depthshade=False,
        zorder=Z_CONTACT,
        gid="contact-point",
    )
    artists.append(dots)
    return artists


def legend_handles(scene: sc.Scene, force_label: str | None, modes: bool = False) -> list:
    """Proxy handles: robots (a DH arm by its agent's name), the fingertips on URDF
    robots, object, goal, obstacles, contact modes, force scale."""
    robots = scene_robots(scene)
    colours = robot_colours(scene)
    handles = [
        Line2D([], [], color=colours[r], linewidth=4.0, label=entry.name)
        for r, entry in enumerate(robots.robots)
    ]
    shared = [k for k, r in enumerate(robots.agent_robot) if robots.robots[r].from_urdf]
    handles += [
        Line2D([], [], linestyle="none", marker="o", markersize=8.0, color=arm_colour(k),
               markeredgecolor="black", label=f"fingertip {scene.agents[k].name}")
        for k in shared
    ]  # fmt: skip
    handles.append(Patch(facecolor=OBJECT_FACE, edgecolor=OBJECT_SHADE, label="object"))
    handles.append(Line2D([], [], color=OBJECT_EDGE, alpha=0.6, linewidth=0.8, label="goal"))
    if scene.environment.obstacles:
        handles.append(
            Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE, alpha=0.6, label="obstacle")
        )
    for axis, colour in zip("xyz", BODY_AXIS_COLOURS, strict=True):
        handles.append(Line2D([], [], color=colour, linewidth=2.0, label=f"object {axis} axis"))
    dot = dict(linestyle="none", marker="o", markersize=6.0, markeredgecolor="black")
    if modes:
        for mode, colour in MODE_COLOURS.items():
            handles.append(Line2D([], [], markerfacecolor=colour, label=f"contact: {mode}", **dot))
    else:
        handles.append(Line2D([], [], markerfacecolor="white", label="contact point", **dot))
    if force_label is not None:
        handles.append(
            Line2D([], [], color=FORCE_COLOUR, linewidth=2.2, marker=">", label=force_label)
        )
    return handles


def _check_state(scene: sc.Scene, pose, forces, points):
    n = len(scene.agents)
    pose = np.asarray(pose, float)
    if pose.shape != (7,):
        raise ReconfigError(f"pose: shape {pose.shape}; allowed: (7,) (x, y, z, qw, qx, qy, qz)")
    for name, value in (("forces", forces), ("points", points)):
        if value is not None and np.shape(value) != (n, 3):
            raise ReconfigError(
                f"{name}: shape {np.shape(value)}; allowed: ({n}, 3), one world vector per agent"
            )
    return pose


def draw_spatial_scene(
    ax: Axes3D,
    scene: sc.Scene,
    pose,
    q,
    forces=None,
    points=None,
    modes: Sequence[str] | None = None,
) -> Extent:
    """Draw ``scene`` with the object at ``pose`` (7,) and the robots at the joint vector
    ``q`` (J,) (``reconfig.spatial.robot_model``) on the 3D ``ax``: obstacles, goal
    wireframe, object, robots, contact points (``points`` (n, 3) m, or each fingertip's
    point nearest the object's centre) coloured by ``modes`` if given, ``forces`` (n, 3)
    N on the object as arrows, legend on the right, equal scale. Returns the extent
    shown."""
    pose = _check_state(scene, pose, forces, points)
    at = robot_poses(scene, q)
    if points is None:
        points = contact_points_from_tips(scene, pose, at.tips)
    points = np.asarray(points, float)
    size = bounding_radius(scene.object.shape)
    force_label = None
    metres_per_newton = 0.0
    reach = [points, *robot_reach(scene, at)]
    if forces is not None:
        forces = np.asarray(forces, float)
        metres_per_newton, force_label = force_scale(
            float(np.max(np.linalg.norm(forces, axis=1))), size, FORCE_LENGTH
        )
        reach.append(points + metres_per_newton * forces)
    for centre in (pose[:3], np.asarray(scene.object.goal, float)[:3]):
        reach += [centre - AXIS_LENGTH * size, centre + AXIS_LENGTH * size]
    extent = scene_extent(scene, reach)
    view = choose_view(scene, pose[:3])

    draw_obstacles(ax, view, scene, extent)
    draw_goal(ax, view, scene)
    draw_object(ax, view, scene, pose)
    draw_robots(ax, view, scene, at)
    draw_contacts(ax, points, forces, modes, metres_per_newton)
    set_view(ax, view, extent)
    ax.set_title(scene.name)
    legend_outside(ax.figure, legend_handles(scene, force_label, modes=modes is not None))
    return extent


def save_scene_figure(
    scene: sc.Scene,
    output_path: str | os.PathLike[str],
    q=None,
    forces=None,
    points=None,
    dpi: int = DPI,
) -> Path:
    """Draw the spatial scene at its start (the object at ``scene.object.start``, the robots
    at the joint vector ``q`` (J,), or at :func:`reconfig.spatial.placement.initial_state` when
    ``q`` is None) and write it as a PNG at ``output_path``, atomically.
    :class:`ReconfigError` before drawing if the path cannot be written. Returns it."""
    target = check_output_path(output_path, "figure")
    if q is None:
        from reconfig.spatial.placement import initial_state  # JAX compile: only if needed

        _, q = initial_state(scene)
    with free_figure(figsize=FIGURE_SIZE, layout="constrained") as figure:
        ax = figure.add_subplot(projection="3d")
        draw_spatial_scene(ax, scene, scene.object.start, np.asarray(q, float), forces, points)
        return write_png(figure, target, dpi)
