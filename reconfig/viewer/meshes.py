"""Low-poly triangle meshes for the viewer: vertex arrays (V, 3) m and triangle index
arrays (F, 3), in the world frame unless a name says otherwise.

The shapes the planner's figures draw as matplotlib surfaces (grids of quadrilaterals,
capsules, spheres, polygons) become plotly ``Mesh3d`` data here. Meshes are kept coarse
(a capsule is 6 sides, a fingertip sphere 6 by 8) because every moving vertex is stored
once per animation frame in the page. A batch of meshes with the same topology shares
one index array (:func:`join`), so a frame holds only vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Mesh",
    "capsules",
    "cones",
    "fan",
    "grid_mesh",
    "join",
    "spheres",
    "triangles_mesh",
]

CAPSULE_SIDES = 6
SPHERE_ROWS, SPHERE_COLS = 6, 8
CONE_SIDES = 8


@dataclass(frozen=True)
class Mesh:
    """Triangles: ``vertices`` (..., V, 3) m, ``faces`` (F, 3) indices into the last V.
    Leading axes of ``vertices`` batch meshes of one topology (frames, bodies)."""

    vertices: np.ndarray
    faces: np.ndarray


def grid_mesh(grid: np.ndarray, wrap: bool = False) -> Mesh:
    """Triangles of a (..., R, C, 3) grid of points: two per quadrilateral cell, the
    first column joined to the last when ``wrap``."""
    grid = np.asarray(grid, float)
    rows, cols = grid.shape[-3], grid.shape[-2]
    index = np.arange(rows * cols).reshape(rows, cols)
    if wrap:
        index = np.concatenate([index, index[:, :1]], axis=1)
    a, b = index[:-1, :-1], index[:-1, 1:]
    c, d = index[1:, 1:], index[1:, :-1]
    faces = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    return Mesh(grid.reshape(*grid.shape[:-3], rows * cols, 3), faces)


def triangles_mesh(triangles: np.ndarray) -> Mesh:
    """A mesh of separate triangles (F, 3, 3) (for example an obstacle's STL faces)."""
    triangles = np.asarray(triangles, float).reshape(-1, 3, 3)
    return Mesh(triangles.reshape(-1, 3), np.arange(3 * len(triangles)).reshape(-1, 3))


def fan(polygon: np.ndarray, z: float = 0.0) -> Mesh:
    """A convex polygon (..., K, 2) at height ``z`` as a fan of triangles about its
    vertex mean (the vertex mean of a convex polygon lies inside it)."""
    polygon = np.asarray(polygon, float)
    k = polygon.shape[-2]
    centre = polygon.mean(axis=-2, keepdims=True)
    flat = np.concatenate([centre, polygon], axis=-2)
    vertices = np.concatenate([flat, np.full((*flat.shape[:-1], 1), float(z))], axis=-1)
    ring = np.arange(1, k + 1)
    faces = np.stack([np.zeros(k, int), ring, np.roll(ring, -1)], axis=1)
    return Mesh(vertices, faces)


def _frames(axes: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations whose third column is each unit vector of ``axes`` (..., 3)."""
    z = axes
    helper = np.where(np.abs(z[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def capsules(ends: np.ndarray, radii: np.ndarray, sides: int = CAPSULE_SIDES) -> Mesh:
    """Capsules of axes ``ends`` (..., 2, 3) m and ``radii`` (...,) m: each a ring of
    ``sides`` at both ends of its axis, a ring at 45 degrees on each hemisphere and a
    pole. A capsule of zero length is a sphere."""
    ends = np.asarray(ends, float)
    radii = np.broadcast_to(np.asarray(radii, float), ends.shape[:-2])
    d = ends[..., 1, :] - ends[..., 0, :]
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    axis = np.where(length > 1e-12, d / np.maximum(length, 1e-12), [0.0, 0.0, 1.0])
    polar = np.radians([0.0, 45.0, 90.0, 90.0, 135.0, 180.0])  # from the second end
    u = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    unit = np.stack(
        np.broadcast_arrays(
            np.sin(polar)[:, None] * np.cos(u), np.sin(polar)[:, None] * np.sin(u), 0 * u
        ),
        axis=-1,
    )
    unit[..., 2] = np.cos(polar)[:, None]
    at_end = np.array([1, 1, 1, 0, 0, 0])[:, None]  # rows about the second end, then the first
    R = _frames(axis)  # (..., 3, 3)
    local = radii[..., None, None, None] * unit  # (..., rows, sides, 3)
    world = np.einsum("...ij,...rsj->...rsi", R, local)
    centres = np.where(
        at_end[..., None].astype(bool), ends[..., None, None, 1, :], ends[..., None, None, 0, :]
    )
    return grid_mesh(world + centres, wrap=True)


def spheres(centres: np.ndarray, radii, rows: int = SPHERE_ROWS, cols: int = SPHERE_COLS) -> Mesh:
    """Spheres at ``centres`` (..., 3) m of ``radii`` (...,) m: latitude-longitude grids."""
    centres = np.asarray(centres, float)
    radii = np.broadcast_to(np.asarray(radii, float), centres.shape[:-1])
    v = np.linspace(0.0, np.pi, rows)[:, None]
    u = np.linspace(0.0, 2.0 * np.pi, cols, endpoint=False)[None, :]
    unit = np.stack(
        np.broadcast_arrays(np.sin(v) * np.cos(u), np.sin(v) * np.sin(u), np.cos(v)), -1
    )
    grid = radii[..., None, None, None] * unit + centres[..., None, None, :]
    return grid_mesh(grid, wrap=True)


def cones(apexes: np.ndarray, axes: np.ndarray, lengths, half_angles, sides: int = CONE_SIDES):
    """Cones (..., ) with apex ``apexes`` (..., 3), opening along the unit ``axes``
    (..., 3), ``lengths`` m along the axis and ``half_angles`` rad: the apex, then a
    ring of ``sides`` at the base (no base cap)."""
    apexes = np.asarray(apexes, float)
    axes = np.asarray(axes, float)
    lengths = np.broadcast_to(np.asarray(lengths, float), apexes.shape[:-1])
    half_angles = np.broadcast_to(np.asarray(half_angles, float), apexes.shape[:-1])
    u = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.stack([np.cos(u), np.sin(u), np.zeros_like(u)], axis=-1)  # (sides, 3)
    R = _frames(axes)
    radius = (lengths * np.tan(half_angles))[..., None, None]
    local = radius * ring + (lengths[..., None, None] * np.array([0.0, 0.0, 1.0]))
    base = np.einsum("...ij,...sj->...si", R, local) + apexes[..., None, :]
    vertices = np.concatenate([apexes[..., None, :], base], axis=-2)
    ring_index = np.arange(1, sides + 1)
    faces = np.stack([np.zeros(sides, int), ring_index, np.roll(ring_index, -1)], axis=1)
    return Mesh(vertices, faces)


def join(mesh: Mesh) -> Mesh:
    """Meshes batched on the axis before the vertices ((..., M, V, 3)) joined into one
    (..., M V, 3) mesh, their faces offset."""
    m, v = mesh.vertices.shape[-3], mesh.vertices.shape[-2]
    faces = (mesh.faces[None] + v * np.arange(m)[:, None, None]).reshape(-1, 3)
    return Mesh(mesh.vertices.reshape(*mesh.vertices.shape[:-3], m * v, 3), faces)
