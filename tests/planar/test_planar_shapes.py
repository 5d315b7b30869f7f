"""Planar shapes against independent computations: finite differences, closed forms,
dense sampling and grid integration in plain NumPy."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from kernels.planar import shapes  # noqa: E402
from tests.shape_builders import (  # noqa: E402
    ellipse_shape,
    max_corner_radius,
    planar_shapes,
    regular_polygon,
    rounded_square,
)

boundary = jax.jit(shapes.boundary)
signed_distance = jax.jit(shapes.signed_distance)
arc_length = jax.jit(shapes.arc_length)
parameter_at_arc_length = jax.jit(shapes.parameter_at_arc_length)
support = jax.jit(shapes.support)
turning_angle = jax.jit(shapes.turning_angle)
boundaries = jax.jit(jax.vmap(shapes.boundary, in_axes=(None, 0)))

SETTINGS = settings(max_examples=25, deadline=None)


def interior_parameter(shape, fraction, segment_pick):
    """A parameter away from the rounded polygon's segment junctions (smooth there)."""
    if not isinstance(shape, shapes.RoundedPolygon):
        return 2 * np.pi * fraction
    starts = np.asarray(shape.segment_start)
    lengths = np.diff(np.append(starts, float(shape.perimeter)))
    i = int(segment_pick * len(starts)) % len(starts)
    return starts[i] + (0.1 + 0.8 * fraction) * lengths[i]


@SETTINGS
@given(planar_shapes(), st.floats(0, 1), st.floats(0, 1))
def test_tangent_normal_curvature_match_finite_differences(shape, fraction, pick):
    u = interior_parameter(shape, fraction, pick)
    h = 1e-4 if not isinstance(shape, shapes.RoundedPolygon) else 1e-5
    p_minus, p0, p_plus = (np.asarray(boundary(shape, u + d).point) for d in (-h, 0.0, h))
    first = (p_plus - p_minus) / (2 * h)
    second = (p_plus - 2 * p0 + p_minus) / h**2
    local = boundary(shape, u)
    np.testing.assert_allclose(local.tangent, first / np.linalg.norm(first), atol=1e-7)
    np.testing.assert_allclose(
        local.normal, [first[1], -first[0]] / np.linalg.norm(first), atol=1e-7
    )
    kappa_fd = (first[0] * second[1] - first[1] * second[0]) / np.linalg.norm(first) ** 3
    assert abs(float(local.curvature) - kappa_fd) <= 1e-4 * max(1.0, abs(kappa_fd))
    # Outward: a small step along the normal leaves the shape by that much.
    step = 1e-5
    outside = signed_distance(shape, local.point + step * local.normal)
    assert abs(float(outside) - step) < 1e-8


@SETTINGS
@given(planar_shapes(), st.floats(0, 1), st.floats(0, 1))
def test_arc_length_matches_dense_chord_sum(shape, f1, f2):
    period = float(shapes.parameter_period(shape))
    u1, u2 = sorted((f1 * 1.5 * period, f2 * 1.5 * period))
    u = np.linspace(u1, u2, 20001)
    points = np.asarray(boundaries(shape, jnp.asarray(u)).point)
    chords = np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1))
    measured = float(arc_length(shape, u2) - arc_length(shape, u1))
    assert abs(measured - chords) <= 1e-6 * max(chords, 1e-3)


@SETTINGS
@given(planar_shapes(), st.floats(-2.0, 3.0))
def test_parameter_at_arc_length_inverts_arc_length(shape, turns):
    s = turns * float(shapes.perimeter(shape))
    u = parameter_at_arc_length(shape, s)
    assert abs(float(arc_length(shape, u)) - s) < 1e-10


def test_perimeter_closed_forms():
    assert float(shapes.perimeter(shapes.Disc(jnp.asarray(0.05)))) == pytest.approx(
        2 * np.pi * 0.05, rel=1e-14
    )
    # Ramanujan's second approximation is accurate to ~1e-10 relative at this eccentricity.
    a, b = 0.06, 0.04
    h = ((a - b) / (a + b)) ** 2
    ramanujan = np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))
    assert float(shapes.perimeter(ellipse_shape(a, b))) == pytest.approx(ramanujan, rel=1e-9)
    square = rounded_square(0.1, 0.01)
    assert float(shapes.perimeter(square)) == pytest.approx(4 * 0.08 + 2 * np.pi * 0.01)


def test_rounded_polygon_boundary_is_continuous_and_closed():
    vertices = regular_polygon(5, 0.06, phase=0.3)
    shape = shapes.rounded_polygon(vertices, 0.5 * max_corner_radius(vertices))
    perimeter = float(shape.perimeter)
    s = np.linspace(0, perimeter, 50001)
    points = np.asarray(boundaries(shape, jnp.asarray(s)).point)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    # Arc-length parameterised: every small step moves the point by the step length.
    np.testing.assert_allclose(steps, perimeter / 50000, rtol=1e-6)
    np.testing.assert_allclose(points[0], points[-1], atol=1e-12)
    # Parameter 0 is where vertex 0's fillet meets the edge arriving at vertex 0.
    incoming = vertices[0] - vertices[-1]
    incoming /= np.linalg.norm(incoming)
    rel = points[0] - vertices[-1]
    distance_to_incoming_edge = abs(incoming[0] * rel[1] - incoming[1] * rel[0])
    assert distance_to_incoming_edge < 1e-12
    # ... and the boundary lies inside the (unrounded) polygon.
    assert np.all(distance_to_polygon_numpy(vertices, points) <= 1e-12)


def distance_to_polygon_numpy(vertices, points):
    """Plain NumPy signed distance of points to a convex CCW polygon."""
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    ab = b - a
    rel = points[:, None, :] - a[None]
    lam = np.clip(np.sum(rel * ab, axis=2) / np.sum(ab * ab, axis=1), 0, 1)
    d = np.min(np.linalg.norm(rel - lam[..., None] * ab, axis=2), axis=1)
    inside = np.all(ab[None, :, 0] * rel[..., 1] - ab[None, :, 1] * rel[..., 0] >= 0, axis=1)
    return np.where(inside, -d, d)


def dense_boundary_numpy(shape, n=20000):
    """Boundary samples computed independently of the kernel's parameterisation."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    if isinstance(shape, shapes.Disc):
        r = float(shape.radius)
        return np.stack([r * np.cos(t), r * np.sin(t)], 1)
    if isinstance(shape, shapes.Ellipse):
        return np.stack([float(shape.a) * np.cos(t), float(shape.b) * np.sin(t)], 1)
    # Rounded polygon = fillet centres' polygon dilated by r: its boundary is the set of
    # points at distance r outside the centre polygon. Sample arcs around each centre and
    # keep those that are exactly r from the centre polygon.
    centres, r = np.asarray(shape.centres), float(shape.radius)
    candidates = (centres[:, None, :] + r * np.stack([np.cos(t), np.sin(t)], 1)[None]).reshape(
        -1, 2
    )
    a, b = centres, np.roll(centres, -1, axis=0)
    lam = np.linspace(0, 1, 2000)[:, None, None]
    normals = np.stack([(b - a)[:, 1], -(b - a)[:, 0]], 1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    edges = (a[None] + lam * (b - a)[None] + r * normals[None]).reshape(-1, 2)
    all_points = np.concatenate([candidates, edges])
    keep = np.abs(distance_to_polygon_numpy(centres, all_points) - r) < 1e-12
    return all_points[keep]


def inside_numpy(shape, points):
    if isinstance(shape, shapes.Disc):
        return np.linalg.norm(points, axis=1) < float(shape.radius)
    if isinstance(shape, shapes.Ellipse):
        return (points[:, 0] / float(shape.a)) ** 2 + (points[:, 1] / float(shape.b)) ** 2 < 1
    return distance_to_polygon_numpy(np.asarray(shape.centres), points) < float(shape.radius)


@SETTINGS
@given(planar_shapes(), st.floats(0, 2 * np.pi), st.floats(0.0, 2.5))
def test_signed_distance_matches_brute_force(shape, angle, scale):
    samples = dense_boundary_numpy(shape)
    extent = np.max(np.linalg.norm(samples, axis=1))
    p = scale * extent * np.array([np.cos(angle), np.sin(angle)])
    brute = np.min(np.linalg.norm(samples - p, axis=1))
    # The nearest sample is at most half the largest gap h between neighbouring samples
    # (in boundary order: by angle about the origin, inside the convex shape) from the
    # nearest boundary point, so the true distance d has sqrt(brute^2 - (h/2)^2) <= d <=
    # brute: tight away from the boundary (h^2 / 8d), h/2 on it.
    ordered = samples[np.argsort(np.arctan2(samples[:, 1], samples[:, 0]))]
    h = np.max(np.linalg.norm(ordered - np.roll(ordered, 1, axis=0), axis=1))
    lower = np.sqrt(max(brute**2 - (h / 2) ** 2, 0.0))
    got = float(signed_distance(shape, jnp.asarray(p)))
    assert lower - 2e-6 < abs(got) < brute + 2e-6
    if brute > h:  # clear of the boundary: inside (negative) or outside, as NumPy says
        assert (got < 0) == bool(inside_numpy(shape, p[None])[0])


@SETTINGS
@given(planar_shapes(), st.floats(0, 2 * np.pi))
def test_support_is_max_over_boundary(shape, angle):
    n = np.array([np.cos(angle), np.sin(angle)])
    samples = dense_boundary_numpy(shape)
    assert float(support(shape, jnp.asarray(n))) == pytest.approx(np.max(samples @ n), abs=1e-6)


def grid_moments(shape, resolution=1500):
    """Area, centroid and mean distance from the centroid by midpoint-grid integration."""
    samples = dense_boundary_numpy(shape, 4000)
    lo, hi = samples.min(axis=0), samples.max(axis=0)
    xs = np.linspace(lo[0], hi[0], resolution + 1)
    ys = np.linspace(lo[1], hi[1], resolution + 1)
    cx, cy = 0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1])
    X, Y = np.meshgrid(cx, cy)
    points = np.stack([X.ravel(), Y.ravel()], 1)
    cell = (xs[1] - xs[0]) * (ys[1] - ys[0])
    inside = inside_numpy(shape, points)
    area = inside.sum() * cell
    g = points[inside].mean(axis=0)
    mean_distance = np.linalg.norm(points[inside] - g, axis=1).mean()
    return area, g, mean_distance


def test_mass_properties_closed_forms():
    disc = shapes.Disc(jnp.asarray(0.05))
    assert float(shapes.area(disc)) == pytest.approx(np.pi * 0.05**2, rel=1e-12)
    assert float(shapes.mean_distance_from_centroid(disc)) == pytest.approx(2 * 0.05 / 3, rel=1e-12)
    ellipse = ellipse_shape(0.06, 0.04)
    assert float(shapes.area(ellipse)) == pytest.approx(np.pi * 0.06 * 0.04, rel=1e-12)
    np.testing.assert_allclose(shapes.centroid(ellipse), [0, 0], atol=1e-15)
    # Steiner: area of a polygon dilated by r = A + perimeter * r + pi r^2.
    vertices = regular_polygon(6, 0.05, phase=0.2) + np.array([0.01, -0.02])
    r = 0.3 * max_corner_radius(vertices)
    shape = shapes.rounded_polygon(vertices, r)
    c = np.asarray(shape.centres)
    inner_area = 0.5 * np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    inner_perimeter = np.sum(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1))
    steiner = inner_area + inner_perimeter * r + np.pi * r**2
    assert float(shapes.area(shape)) == pytest.approx(steiner, rel=1e-12)


@pytest.mark.parametrize(
    "shape",
    [
        ellipse_shape(0.06, 0.04),
        ellipse_shape(0.03, 0.09),
        rounded_square(0.1, 0.02),
        shapes.rounded_polygon(np.array([[0.0, 0.0], [0.12, 0.01], [0.03, 0.08]]), 0.008),
    ],
    ids=["ellipse", "tall-ellipse", "rounded-square", "rounded-triangle"],
)
def test_mass_properties_match_grid_integration(shape):
    area, g, mean_distance = grid_moments(shape)
    assert float(shapes.area(shape)) == pytest.approx(area, rel=2e-3)
    np.testing.assert_allclose(shapes.centroid(shape), g, atol=2e-4)
    assert float(shapes.mean_distance_from_centroid(shape)) == pytest.approx(
        mean_distance, rel=2e-3
    )


def test_float32_inputs_stay_float32():
    shape = shapes.Ellipse(jnp.float32(0.06), jnp.float32(0.04))
    local = boundary(shape, jnp.float32(0.3))
    assert local.point.dtype == jnp.float32
    assert signed_distance(shape, jnp.zeros(2, jnp.float32)).dtype == jnp.float32


@SETTINGS
@given(planar_shapes(), st.floats(0, 1), st.floats(0, 1))
def test_turning_angle_is_the_unwrapped_normal_angle(shape, fraction, pick):
    u = interior_parameter(shape, fraction, pick)
    local = boundary(shape, u)
    psi = float(turning_angle(shape, u))
    normal_angle = np.arctan2(float(local.normal[1]), float(local.normal[0]))
    assert abs(np.angle(np.exp(1j * (psi - normal_angle)))) < 1e-9
    # d psi / du = curvature * ds/du, by central differences.
    h = 1e-6
    derivative = (float(turning_angle(shape, u + h)) - float(turning_angle(shape, u - h))) / (2 * h)
    expected = float(local.curvature * shapes.parameter_speed(shape, u))
    assert derivative == pytest.approx(expected, rel=1e-5, abs=1e-6)
    # One full turn of the boundary parameter turns the normal by exactly 2 pi.
    period = float(shapes.parameter_period(shape))
    assert float(turning_angle(shape, u + period)) - psi == pytest.approx(2 * np.pi, abs=1e-9)


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_circular_ellipse_centre_is_a_radius_deep(dtype):
    """At a circle's centre every boundary point is closest; compiled code must not
    collapse the closest point onto the centre (a*a - b*b rounds to ~1e-19 under jit)."""
    circle = shapes.Ellipse(jnp.asarray(0.0275, dtype), jnp.asarray(0.0275, dtype))
    depth = float(signed_distance(circle, jnp.zeros(2, dtype)))
    assert depth == pytest.approx(-0.0275, rel=1e-6)
