"""Spatial signed distances: obstacles (boxes, spheres, gridded meshes), object shapes
(ellipsoid, sphere, capped cylinder), segments and capsules (MODEL.md §2.5).

Every function is written for ONE item (batch with ``jax.vmap``), uses fixed-length
computations and no Python control flow on traced values, keeps the dtype of its inputs
and never calls ``jax.jit``. Gradients are finite everywhere (every norm has a zero, not
NaN, gradient at the origin), so each value can be an annealing energy term.

Signed distance convention: positive is the separation (m), zero on the surface, negative
inside. Each docstring says whether the value is exact or an approximation and how far
off it can be.

Frames: obstacle functions take WORLD points; an obstacle's pose is its centre (or mesh
origin) ``t`` and rotation ``R`` with ``p_world = R p_local + t``. Object-shape functions
take points in the OBJECT frame (``p_object = R_wo^T (p_world - t_wo)``; see
:func:`kernels.lie.se3.transform_point`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

SEGMENT_SEEDS = 8  # evenly spaced points that seed a search along a link's axis
GOLDEN_STEPS = 12  # golden-section steps in the best seed's bracket (0.618^12 ~ 3e-3)
INV_PHI = 0.6180339887498949  # 1 / golden ratio: the golden-section step


def _norm(v: Array) -> Array:
    """Euclidean norm over the last axis, with a zero (not NaN) gradient at the origin."""
    sq = jnp.sum(v * v, axis=-1)
    positive = sq > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def golden_section_minimum(at: Callable[[Array], Array], lo: Array, hi: Array) -> Array:
    """The least of ``at`` (a function of the segment parameter) over :data:`GOLDEN_STEPS`
    golden-section steps in the bracket ``[lo, hi]``, each evaluating one new point (the
    other interior point is the previous step's). Elementwise: ``lo``, ``hi`` and
    ``at``'s values may be scalars (one segment) or arrays of any shape (many)."""
    x1, x2 = hi - INV_PHI * (hi - lo), lo + INV_PHI * (hi - lo)

    def step(_, state):
        lo, hi, x1, x2, f1, f2 = state
        left = f1 < f2  # the minimum lies in [lo, x2]: x1 becomes the upper point
        lo, hi = jnp.where(left, lo, x1), jnp.where(left, x2, hi)
        x = jnp.where(left, hi - INV_PHI * (hi - lo), lo + INV_PHI * (hi - lo))
        f = at(x)
        return (
            lo,
            hi,
            jnp.where(left, x, x2),
            jnp.where(left, x1, x),
            jnp.where(left, f, f2),
            jnp.where(left, f1, f),
        )

    *_, f1, f2 = jax.lax.fori_loop(0, GOLDEN_STEPS, step, (lo, hi, x1, x2, at(x1), at(x2)))
    return jnp.minimum(f1, f2)


# ------------------------------------------------------------------------ obstacles


def box_distance(center: Array, half_extents: Array, R: Array, p: Array) -> Array:
    """Exact signed distance (m) from world point ``p`` (3,) to the solid box with centre
    ``center`` (3,), half extents ``half_extents`` (3,) along its axes and rotation ``R``
    (3, 3) (box axes in world columns); negative inside, where its magnitude is the exact
    depth (distance to the nearest face)."""
    q = R.T @ (p - center)
    excess = jnp.abs(q) - half_extents
    outside = _norm(jnp.maximum(excess, 0.0))
    inside = jnp.minimum(jnp.max(excess), 0.0)
    return outside + inside


def sphere_distance(center: Array, radius: Array, p: Array) -> Array:
    """Exact signed distance (m) from world point ``p`` to the ball ``|x - center| <= radius``."""
    return _norm(p - center) - radius


class DistanceGrid(NamedTuple):
    """A mesh obstacle's signed distance sampled on a regular grid in the MESH frame.

    ``values[i, j, k]`` is the signed distance (m) at the mesh-frame node
    ``origin + spacing * (i, j, k)``; ``R`` (3, 3) and ``t`` (3,) place the mesh in the
    world: ``p_world = R p_mesh + t``. Built by :func:`reconfig.spatial.mesh.distance_grid`.
    """

    origin: Array  # (3,) m, mesh frame: the node (0, 0, 0)
    spacing: Array  # () m, the same along x, y and z
    values: Array  # (nx, ny, nz) m, each >= 2 nodes
    R: Array  # (3, 3) mesh rotation in the world
    t: Array  # (3,) m, mesh origin in the world


def _trilinear(grid: DistanceGrid, q: Array) -> Array:
    """Trilinear interpolation of ``grid.values`` at the mesh-frame point ``q`` (3,),
    which must lie in the grid's box (clip it first)."""
    shape = jnp.array(grid.values.shape)
    cell = (q - grid.origin) / grid.spacing
    # The cell's lower corner, clipped so the upper corner exists (q on the last plane
    # uses the last cell with fraction 1); integer gathers need no control flow.
    lower = jnp.clip(jnp.floor(cell).astype(jnp.int32), 0, shape - 2)
    fraction = cell - lower.astype(cell.dtype)
    value = jnp.zeros_like(fraction[0])
    for corner in range(8):
        offset = jnp.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
        index = lower + offset
        weight = jnp.prod(jnp.where(offset == 1, fraction, 1.0 - fraction))
        value = value + weight * grid.values[index[0], index[1], index[2]]
    return value


def grid_distance(grid: DistanceGrid, p_world: Array) -> Array:
    """Signed distance (m) of world point ``p_world`` (3,) to a gridded mesh obstacle.

    Inside the grid's box: trilinear interpolation of the node values. For exact node
    values of a signed distance ``f`` (1-Lipschitz) the error is at most
    ``sqrt(3) / 2 * spacing`` anywhere, and at most ``spacing^2 / 8 * sum_k |f_kk|`` where
    ``f`` is smooth (zero on planar faces: trilinear interpolation reproduces linear
    functions); :func:`reconfig.spatial.mesh.distance_grid` documents its grid's bound.

    Outside the box: with ``c`` the point clamped onto the box, ``e = |p - c|`` and ``s``
    the interpolated value at ``c``, the value is ``sqrt(e^2 + s^2)`` when ``s > 0`` and
    ``s + e`` otherwise. When the box surrounds the mesh with margin (``s > 0`` on its
    faces, as built), ``sqrt(e^2 + s^2)`` is a LOWER bound of the true distance (the mesh
    lies inside the convex box, so every surface point ``x`` has
    ``|p - x|^2 >= e^2 + |c - x|^2``), up to the interpolation error of ``s``: the extension
    is conservative, continuous across the box and grows like ``e`` far away.
    """
    q = grid.R.T @ (p_world - grid.t)
    upper = grid.origin + grid.spacing * (jnp.array(grid.values.shape) - 1).astype(q.dtype)
    clamped = jnp.clip(q, grid.origin, upper)
    s = _trilinear(grid, clamped)
    outside = q - clamped
    return _norm(jnp.concatenate([outside, jnp.maximum(s, 0.0)[None]])) + jnp.minimum(s, 0.0)


# ------------------------------------------------------------------------ object shapes


def ellipsoid_distance(semi_axes: Array, p_object: Array) -> Array:
    """Approximate signed distance (m) from ``p_object`` (3,, object frame) to the solid
    ellipsoid ``sum (x_i / a_i)^2 <= 1`` with ``semi_axes = (a, b, c)``.

    The gradient-normalised form ``d = (k0 - 1) k0 / k1`` with ``k0 = |p / a|`` and
    ``k1 = |p / a^2|`` (the level function ``k0 - 1`` over its gradient's norm). It is zero
    exactly on the surface, has the right sign everywhere and is exact for a sphere. With
    ``kappa = 2 a_min a_max / (a_min^2 + a_max^2)`` and ``D`` the true signed distance:

    - outside: ``kappa D <= d <= D`` (a lower bound: ``k0`` is convex);
    - inside: ``kappa |D| <= |d| <= (a_max / a_min) |D|``, first-order exact at the surface
      (deep inside an elongated ellipsoid the depth can be overstated).

    At the centre the value is ``-a_min`` (the exact depth there).
    """
    k0 = _norm(p_object / semi_axes)
    k1 = _norm(p_object / (semi_axes * semi_axes))
    positive = k1 > 0.0
    d = k0 * (k0 - 1.0) / jnp.where(positive, k1, 1.0)
    return jnp.where(positive, d, -jnp.min(semi_axes))


def object_sphere_distance(radius: Array, p_object: Array) -> Array:
    """Exact signed distance (m) from ``p_object`` to the ball of ``radius`` at the object
    origin (the ellipsoid with equal axes)."""
    return ellipsoid_distance(jnp.stack([radius] * 3), p_object)


def cylinder_distance(radius: Array, half_length: Array, p_object: Array) -> Array:
    """Exact signed distance (m) from ``p_object`` (3,, object frame) to the solid capped
    cylinder ``x^2 + y^2 <= radius^2, |z| <= half_length`` (axis = object z, centred at the
    origin); negative inside, where its magnitude is the exact depth."""
    radial = _norm(p_object[:2]) - radius
    axial = jnp.abs(p_object[2]) - half_length
    excess = jnp.stack([radial, axial])
    return _norm(jnp.maximum(excess, 0.0)) + jnp.minimum(jnp.max(excess), 0.0)


# ------------------------------------------------------------------------ segments, capsules


def _segment_parameter(p: Array, a: Array, b: Array) -> Array:
    """The parameter in [0, 1] of the point of segment ``a``-``b`` closest to ``p``
    (0 for a zero-length segment)."""
    ab = b - a
    length_sq = jnp.sum(ab * ab)
    nonzero = length_sq > 0.0
    lam = jnp.sum((p - a) * ab) / jnp.where(nonzero, length_sq, 1.0)
    return jnp.where(nonzero, jnp.clip(lam, 0.0, 1.0), 0.0)


def point_segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Exact distance (m) from point ``p`` (3,) to segment ``a``-``b``; ``a == b`` is a point."""
    return _norm(p - (a + _segment_parameter(p, a, b) * (b - a)))


def segment_segment_distance(a0: Array, a1: Array, b0: Array, b1: Array) -> Array:
    """Distance (m) between segments ``a0``-``a1`` and ``b0``-``b1`` in 3D, 0 when they
    intersect; either may have zero length.

    The least of the four endpoint-to-segment distances (exact whenever the closest pair
    involves an endpoint: always for parallel or degenerate segments) and the distance of
    one interior candidate pair: the lines' common perpendicular, clamped, then projected
    once more onto each segment (exact when the closest pair is interior to both). Every
    candidate is the distance of an actual pair of points, so the result never
    underestimates; it is exact up to rounding.
    """
    da = a1 - a0
    db = b1 - b0
    r = a0 - b0
    aa = jnp.sum(da * da)
    bb = jnp.sum(db * db)
    ab = jnp.sum(da * db)
    ar = jnp.sum(da * r)
    br = jnp.sum(db * r)
    det = aa * bb - ab * ab
    well_posed = det > 1e-12 * jnp.maximum(aa * bb, jnp.finfo(det.dtype).tiny)
    s = jnp.where(well_posed, (ab * br - bb * ar) / jnp.where(well_posed, det, 1.0), 0.0)
    s = jnp.clip(s, 0.0, 1.0)
    t = _segment_parameter(a0 + s * da, b0, b1)
    s = _segment_parameter(b0 + t * db, a0, a1)
    interior = _norm(a0 + s * da - (b0 + t * db))
    endpoints = jnp.stack(
        [
            point_segment_distance(a0, b0, b1),
            point_segment_distance(a1, b0, b1),
            point_segment_distance(b0, a0, a1),
            point_segment_distance(b1, a0, a1),
        ]
    )
    return jnp.minimum(jnp.min(endpoints), interior)


def capsule_capsule_distance(
    a0: Array, a1: Array, radius_a: Array, b0: Array, b1: Array, radius_b: Array
) -> Array:
    """Signed distance (m) between two capsules (segments swept by balls): the segment
    distance minus both radii; exact, negative when they overlap (then ``-depth``)."""
    return segment_segment_distance(a0, a1, b0, b1) - radius_a - radius_b


def capsule_field_distance(
    field: Callable[[Array], Array], a: Array, b: Array, radius: Array, samples: int
) -> Array:
    """Approximate signed distance (m) from the capsule of ``radius`` about segment
    ``a``-``b`` (world, m) to the set whose signed distance is ``field(p_world) -> ()``.

    The least of ``field`` at ``samples`` (a static int >= 2) evenly spaced segment points,
    minus ``radius``. For an exact signed distance ``field`` (1-Lipschitz) the result
    overstates the true value by at most ``|b - a| / (2 (samples - 1))``, the half gap
    between samples; for an approximate field (an ellipsoid, a grid) add its own error.
    """
    lam = jnp.linspace(0.0, 1.0, samples, dtype=a.dtype)
    points = a[None, :] + lam[:, None] * (b - a)[None, :]
    return jnp.min(jax.vmap(field)(points)) - radius
