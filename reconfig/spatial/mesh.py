"""Mesh obstacles and object surface samples for spatial scenes (host side, NumPy).

- :func:`load_mesh` reads a scene's mesh obstacle (binary or ASCII STL, or OBJ; a closed
  triangle mesh, m) and raises :class:`reconfig.errors.SceneError` for anything else.
- :func:`distance_grid` samples the mesh's exact signed distance (m, negative inside) on a
  regular grid in the MESH frame, for :func:`kernels.spatial.distance.grid_distance`.
  Distances are exact point-triangle distances, pruned by branch and bound over boxes of
  nodes (no spatial index
  dependency); the sign is the parity of a ray along +z through each grid column, with a
  generalised winding number for any column whose ray grazes an edge.
- :func:`surface_samples` spreads points over an object's surface in the OBJECT frame,
  for object-versus-obstacle checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import trimesh

from kernels.spatial.distance import DistanceGrid
from reconfig.errors import SceneError

MESH_SUFFIXES = (".stl", ".obj")
ALLOWED = "an STL or OBJ file holding a closed (watertight) triangle mesh, lengths in m"
CELLS_ALONG_LONGEST_SIDE = 48
MAX_GRID_NODES = 300_000
DEFAULT_PADDING = 0.05  # m beyond the mesh's bounding box on every side
_DIRECT_PAIRS = 20_000  # a node box evaluates its candidates directly below this
_PAIR_CHUNK = 2_000_000  # point-triangle pairs evaluated at once


def load_mesh(path: str | Path, base_dir: str | Path) -> trimesh.Trimesh:
    """Read the mesh at ``path`` (relative to ``base_dir``, the scene file's folder, unless
    absolute). Raises :class:`SceneError` naming the file when it is missing, not an STL or
    OBJ, unreadable, empty or not watertight (a signed distance needs a closed surface)."""
    resolved = Path(base_dir) / Path(path)
    name = str(resolved)
    if not resolved.is_file():
        raise SceneError(f"mesh file {name} not found: expected {ALLOWED}", source=name)
    if resolved.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(
            f"mesh file {name} has suffix {resolved.suffix!r}: expected {ALLOWED}", source=name
        )
    try:
        mesh = trimesh.load(resolved, force="mesh", process=True)
    except Exception as error:  # trimesh raises many types for bad bytes
        raise SceneError(
            f"mesh file {name} could not be read ({type(error).__name__}: {error}): "
            f"expected {ALLOWED}",
            source=name,
        ) from error
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise SceneError(f"mesh file {name} holds no triangles: expected {ALLOWED}", source=name)
    if not mesh.is_watertight:
        raise SceneError(
            f"mesh file {name} is not watertight (it has open edges or holes), so it has no "
            f"inside for a signed distance: expected {ALLOWED}",
            source=name,
        )
    return mesh


# ------------------------------------------------------------------------ exact distances


def _point_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (N, F) from points (N, 1, 3) to segments a-b (1, F, 3)."""
    ab = b - a
    length_sq = np.einsum("...i,...i->...", ab, ab)
    lam = np.einsum("...i,...i->...", points - a, ab) / np.where(length_sq > 0, length_sq, 1.0)
    lam = np.clip(lam, 0.0, 1.0)[..., None]
    return np.linalg.norm(points - (a + lam * ab), axis=-1)


def point_triangle_distances(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Exact unsigned distances (N, F), m, from ``points`` (N, 3) to ``triangles`` (F, 3, 3)."""
    p = points[:, None, :]
    a, b, c = (triangles[None, :, k, :] for k in range(3))
    ab, ac, ap = b - a, c - a, p - a
    d00 = np.einsum("...i,...i->...", ab, ab)
    d01 = np.einsum("...i,...i->...", ab, ac)
    d11 = np.einsum("...i,...i->...", ac, ac)
    d20 = np.einsum("...i,...i->...", ap, ab)
    d21 = np.einsum("...i,...i->...", ap, ac)
    denom = d00 * d11 - d01 * d01
    safe = np.where(denom > 0, denom, 1.0)
    v = (d11 * d20 - d01 * d21) / safe
    w = (d00 * d21 - d01 * d20) / safe
    inside = (denom > 0) & (v >= 0) & (w >= 0) & (v + w <= 1)
    normal = np.cross(ab, ac)
    normal_len = np.linalg.norm(normal, axis=-1)
    plane = np.abs(np.einsum("...i,...i->...", ap, normal)) / np.where(
        normal_len > 0, normal_len, 1.0
    )
    edges = np.minimum(
        np.minimum(_point_segment(p, a, b), _point_segment(p, b, c)), _point_segment(p, c, a)
    )
    return np.where(inside, plane, edges)


def _unsigned_distances(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Exact unsigned distances (N,), m, from ``points`` to ``triangles`` (F, 3, 3), in
    chunks of at most :data:`_PAIR_CHUNK` point-triangle pairs."""
    out = np.empty(len(points))
    step = max(1, _PAIR_CHUNK // len(triangles))
    for start in range(0, len(points), step):
        chunk = points[start : start + step]
        out[start : start + step] = point_triangle_distances(chunk, triangles).min(axis=1)
    return out


def _candidates(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The triangles that can be nearest to some of ``points``: with ``c`` the points'
    centre and ``r`` their largest distance from it, those within ``d_min(c) + 2 r`` of ``c``
    (every point is within ``d_min(c) + r`` of the mesh, and within ``r`` of ``c``)."""
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = np.linalg.norm(points - centre, axis=1).max()
    from_centre = point_triangle_distances(centre[None], triangles)[0]
    return triangles[from_centre <= from_centre.min() + 2.0 * radius * (1 + 1e-9) + 1e-12]


def _fill_unsigned(values, axes, ranges, triangles) -> None:
    """Write exact unsigned distances into ``values[ranges]`` (a box of grid nodes), by
    branch and bound: prune the candidate triangles for the box, then either evaluate
    them or split the box into octants, each pruning its parent's candidates further."""
    (i0, i1), (j0, j1), (k0, k1) = ranges
    sub = [axes[0][i0:i1], axes[1][j0:j1], axes[2][k0:k1]]
    points = np.stack(np.meshgrid(*sub, indexing="ij"), axis=-1).reshape(-1, 3)
    triangles = _candidates(points, triangles)
    if len(points) * len(triangles) <= _DIRECT_PAIRS or len(points) <= 8:
        shape = (i1 - i0, j1 - j0, k1 - k0)
        values[i0:i1, j0:j1, k0:k1] = _unsigned_distances(points, triangles).reshape(shape)
        return
    halves = []
    for lo, hi in ranges:
        mid = (lo + hi + 1) // 2
        halves.append([(lo, mid), (mid, hi)] if hi - lo > 1 else [(lo, hi)])
    for rx in halves[0]:
        for ry in halves[1]:
            for rz in halves[2]:
                _fill_unsigned(values, axes, (rx, ry, rz), triangles)


def _winding_numbers(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Generalised winding numbers (N,) of a closed mesh (van Oosterom-Strackee solid
    angles): about +-1 inside, 0 outside."""
    total = np.zeros(len(points))
    step = max(1, _PAIR_CHUNK // len(triangles))
    for start in range(0, len(points), step):
        p = points[start : start + step, None, :]
        a, b, c = (triangles[None, :, k, :] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        numerator = np.einsum("...i,...i->...", a, np.cross(b, c))
        denominator = (
            la * lb * lc
            + np.einsum("...i,...i->...", a, b) * lc
            + np.einsum("...i,...i->...", a, c) * lb
            + np.einsum("...i,...i->...", b, c) * la
        )
        total[start : start + step] = 2.0 * np.arctan2(numerator, denominator).sum(axis=1)
    return total / (4.0 * np.pi)


def _inside_by_columns(mesh: trimesh.Trimesh, xs, ys, zs) -> np.ndarray:
    """Inside flags (nx, ny, nz) of the grid nodes: the parity of the mesh crossings below
    each node along its column (a +z ray). The columns are shifted by a tiny irrational
    fraction of the spacing so rays miss the mesh's edges and vertices; a column with an
    odd number of crossings (a grazing ray) falls back to winding numbers."""
    triangles = mesh.triangles
    jitter = 1e-7 * (xs[1] - xs[0]) * np.array([np.sqrt(2.0), np.sqrt(3.0)])
    gx, gy = np.meshgrid(xs + jitter[0], ys + jitter[1], indexing="ij")
    columns = np.stack([gx.ravel(), gy.ravel()], axis=1)
    lo, hi = triangles[:, :, :2].min(axis=1), triangles[:, :, :2].max(axis=1)
    inside = np.zeros((len(xs), len(ys), len(zs)), dtype=bool)
    flat = inside.reshape(-1, len(zs))
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    for index, (x, y) in enumerate(columns):
        near = np.flatnonzero((lo[:, 0] <= x) & (x <= hi[:, 0]) & (lo[:, 1] <= y) & (y <= hi[:, 1]))
        if len(near) == 0:
            continue
        ta, tb, tc = a[near], b[near], c[near]
        # 2D barycentrics of (x, y) in each triangle's xy projection.
        det = (tb[:, 0] - ta[:, 0]) * (tc[:, 1] - ta[:, 1]) - (tc[:, 0] - ta[:, 0]) * (
            tb[:, 1] - ta[:, 1]
        )
        ok = det != 0
        safe = np.where(ok, det, 1.0)
        u = ((tb[:, 0] - x) * (tc[:, 1] - y) - (tc[:, 0] - x) * (tb[:, 1] - y)) / safe
        v = ((tc[:, 0] - x) * (ta[:, 1] - y) - (ta[:, 0] - x) * (tc[:, 1] - y)) / safe
        w = 1.0 - u - v
        hit = ok & (u > 0) & (v > 0) & (w > 0)
        z_hits = np.sort((u * ta[:, 2] + v * tb[:, 2] + w * tc[:, 2])[hit])
        if len(z_hits) % 2 == 1:
            nodes = np.stack([np.full(len(zs), x), np.full(len(zs), y), zs], axis=1)
            flat[index] = np.abs(_winding_numbers(nodes, triangles)) > 0.5
            continue
        flat[index] = np.searchsorted(z_hits, zs) % 2 == 1
    return inside


def signed_distance_nodes(mesh: trimesh.Trimesh, xs, ys, zs) -> np.ndarray:
    """Exact signed distances (nx, ny, nz), m, of the mesh at the grid nodes
    ``(xs[i], ys[j], zs[k])`` (mesh frame), negative inside."""
    triangles = np.asarray(mesh.triangles, dtype=np.float64)
    axes = [np.asarray(xs), np.asarray(ys), np.asarray(zs)]
    values = np.empty((len(xs), len(ys), len(zs)))
    _fill_unsigned(values, axes, tuple((0, len(a)) for a in axes), triangles)
    inside = _inside_by_columns(mesh, xs, ys, zs)
    return np.where(inside, -values, values)


def distance_grid(
    mesh: trimesh.Trimesh,
    pose,
    spacing: float | None = None,
    padding: float = DEFAULT_PADDING,
) -> DistanceGrid:
    """The mesh's signed distance on a regular grid in the mesh frame, placed in the world
    at ``pose`` (7,) ``(x, y, z, qw, qx, qy, qz)``.

    The grid covers the mesh's bounding box grown by ``padding`` (m, > 0 so the box's faces
    lie outside the mesh, which makes the outside extension of
    :func:`kernels.spatial.distance.grid_distance` a lower bound). ``spacing`` (m) defaults
    to the longest padded side over :data:`CELLS_ALONG_LONGEST_SIDE`, coarsened until the
    grid has at most :data:`MAX_GRID_NODES` nodes. Node values are exact; between nodes the
    interpolation error is at most ``sqrt(3)/2 * spacing`` (any mesh), zero next to a
    single planar face, and at most ``spacing^2 / (4 d_min)`` outside a convex mesh, with
    ``d_min`` the least distance over the cell (the distance's Hessian has trace
    ``<= 2 / d`` there). Cost: brute-force point-triangle distances pruned by branch and
    bound; about 0.1 s for a 12-triangle box and 6 s for a 1280-triangle icosphere on
    49^3 nodes (one CPU core), so keep obstacle meshes to a few thousand triangles.
    Returns float64 arrays.
    """
    if padding <= 0:
        raise ValueError(f"padding must be > 0 m, got {padding}")
    low = mesh.bounds[0] - padding
    size = mesh.bounds[1] - mesh.bounds[0] + 2.0 * padding
    if spacing is None:
        spacing = float(size.max()) / CELLS_ALONG_LONGEST_SIDE
        while np.prod(np.ceil(size / spacing) + 1) > MAX_GRID_NODES:
            spacing *= 1.05
    if spacing <= 0:
        raise ValueError(f"spacing must be > 0 m, got {spacing}")
    counts = np.maximum(np.ceil(size / spacing).astype(int) + 1, 2)
    axes = [low[d] + spacing * np.arange(counts[d]) for d in range(3)]
    values = signed_distance_nodes(mesh, *axes)
    pose = np.asarray(pose, dtype=np.float64)
    quat = pose[3:] / np.linalg.norm(pose[3:])
    return DistanceGrid(
        origin=np.asarray(low, dtype=np.float64),
        spacing=np.asarray(spacing, dtype=np.float64),
        values=values,
        R=trimesh.transformations.quaternion_matrix(quat)[:3, :3],
        t=pose[:3].copy(),
    )


# ------------------------------------------------------------------------ object surfaces


def _fibonacci_directions(count: int) -> np.ndarray:
    """``count`` near-uniform unit vectors (count, 3) by the Fibonacci lattice."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = np.pi * (1.0 + np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def surface_samples(shape_name: str, dims: Mapping[str, object], count: int) -> np.ndarray:
    """``count`` points (count, 3), m, on an object's surface in the OBJECT frame.

    ``dims`` holds the scene file's keys: ``sphere`` ``radius``; ``ellipsoid``
    ``semi_axes`` (a, b, c) (the Fibonacci lattice's sphere points scaled, so denser near the
    long axes' ends); ``cylinder`` ``radius`` and ``length`` (axis z, centred; the lateral
    surface and both caps, each given points in proportion to its area).
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if shape_name in ("sphere", "ellipsoid"):
        if shape_name == "sphere":
            axes = np.full(3, float(dims["radius"]))
        else:
            axes = np.asarray(dims["semi_axes"], dtype=np.float64)
        return _fibonacci_directions(count) * axes
    if shape_name == "cylinder":
        r, length = float(dims["radius"]), float(dims["length"])
        lateral_area, cap_area = 2 * np.pi * r * length, np.pi * r * r
        n_cap = int(round(count * cap_area / (lateral_area + 2 * cap_area)))
        n_lateral = count - 2 * n_cap
        golden = np.pi * (3.0 - np.sqrt(5.0))
        k = np.arange(n_lateral)
        side = np.stack(
            [
                r * np.cos(golden * k),
                r * np.sin(golden * k),
                length * ((k + 0.5) / max(n_lateral, 1) - 0.5),
            ],
            axis=1,
        )
        j = np.arange(n_cap)
        rho = r * np.sqrt((j + 0.5) / max(n_cap, 1))  # equal-area rings on the disc
        disc = np.stack([rho * np.cos(golden * j), rho * np.sin(golden * j)], axis=1)
        caps = [np.column_stack([disc, np.full(n_cap, z)]) for z in (length / 2, -length / 2)]
        return np.concatenate([side, *caps], axis=0)
    raise ValueError(f"unknown object shape {shape_name!r}: expected sphere, ellipsoid, cylinder")
