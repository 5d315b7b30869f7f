"""Planar collision distances against independent NumPy computations: dense sampling of
boundaries and segments, closed forms, separating axes over many directions."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from kernels.planar import collision as pc  # noqa: E402
from kernels.planar import shapes  # noqa: E402
from tests.shape_builders import convex_polygons, max_corner_radius  # noqa: E402

point_segment = jax.jit(pc.point_segment_distance)
segment_segment = jax.jit(pc.segment_segment_distance)
capsule_capsule = jax.jit(pc.capsule_capsule_distance)
capsule_shape = jax.jit(pc.capsule_shape_distance)
capsule_polygon = jax.jit(pc.capsule_polygon_distance)
shape_polygon = jax.jit(pc.shape_polygon_distance)
polygon_polygon = jax.jit(pc.polygon_polygon_distance)

SETTINGS = settings(max_examples=30, deadline=None)
VERTICES = 5  # obstacle and rounded-polygon vertex count (fixed: one compile per kernel)
SAMPLES = 4000

unit = st.floats(0.0, 1.0)
angle = st.floats(0.0, 2 * np.pi)


# ------------------------------------------------------------------ NumPy references


def np_rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def to_world(T, points):
    return np.asarray(T[:2]) + np.asarray(points) @ np_rotation(T[2]).T


def np_point_segment(points, a, b):
    """(N,) exact distances from points (N, 2) to segment a-b."""
    points, a, b = (np.asarray(x, dtype=float) for x in (points, a, b))
    ab = b - a
    denom = ab @ ab
    lam = np.zeros(len(points)) if denom == 0 else np.clip((points - a) @ ab / denom, 0, 1)
    return np.linalg.norm(points - (a + lam[:, None] * ab), axis=1)


def np_polygon_signed_distance(vertices, points):
    """(N,) signed distance from points to a convex CCW polygon, negative inside."""
    vertices = np.asarray(vertices, dtype=float)
    points = np.atleast_2d(np.asarray(points, dtype=float))
    nxt = np.roll(vertices, -1, axis=0)
    d = np.min([np_point_segment(points, a, b) for a, b in zip(vertices, nxt, strict=True)], axis=0)
    e, r = nxt - vertices, points[:, None, :] - vertices[None]
    inside = np.all(e[None, :, 0] * r[..., 1] - e[None, :, 1] * r[..., 0] >= 0, axis=1)
    return np.where(inside, -d, d)


def segment_samples(a, b, n=SAMPLES):
    lam = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(a) + lam * (np.asarray(b) - np.asarray(a))


def polygon_samples(vertices, n=SAMPLES):
    """Vertices plus dense points on every edge."""
    vertices = np.asarray(vertices, dtype=float)
    per_edge = n // len(vertices)
    nxt = np.roll(vertices, -1, axis=0)
    return np.concatenate(
        [segment_samples(a, b, per_edge) for a, b in zip(vertices, nxt, strict=True)]
    )


def ellipse_samples(a, b, n=SAMPLES):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.stack([a * np.cos(t), b * np.sin(t)], axis=1)


def rounded_polygon_samples(centres, radius, n=SAMPLES):
    """Points of the centres' polygon dilated by ``radius``: full circles round every centre
    and every edge offset outward. Circle points that fall inside the dilation are harmless
    for a distance from outside (an interior point is never nearer than the boundary)."""
    centres = np.asarray(centres, dtype=float)
    circles = [c + ellipse_samples(radius, radius, n // 2) for c in centres]
    nxt = np.roll(centres, -1, axis=0)
    edges = []
    for a, b in zip(centres, nxt, strict=True):
        e = (b - a) / np.linalg.norm(b - a)
        edges.append(segment_samples(a, b, n // 2) + radius * np.array([e[1], -e[0]]))
    return np.concatenate(circles + edges)


def object_samples(shape, T):
    """Dense world points on (or, for rounded polygons, also inside) the object's boundary."""
    if isinstance(shape, shapes.Disc):
        local = ellipse_samples(float(shape.radius), float(shape.radius))
    elif isinstance(shape, shapes.Ellipse):
        local = ellipse_samples(float(shape.a), float(shape.b))
    else:
        local = rounded_polygon_samples(np.asarray(shape.centres), float(shape.radius))
    return to_world(T, local)


def np_inside_object(shape, T, point):
    """Whether a world point is inside the object (closed forms, no kernel)."""
    x, y = (np.asarray(point) - np.asarray(T[:2])) @ np_rotation(T[2])
    if isinstance(shape, shapes.Disc):
        return np.hypot(x, y) < float(shape.radius)
    if isinstance(shape, shapes.Ellipse):
        return (x / float(shape.a)) ** 2 + (y / float(shape.b)) ** 2 < 1.0
    centres = np.asarray(shape.centres)
    return np_polygon_signed_distance(centres, [[x, y]])[0] < float(shape.radius)


def np_support(shape, n_object):
    """(N,) support function at object-frame unit directions (N, 2), closed forms."""
    if isinstance(shape, shapes.Disc):
        return np.full(len(n_object), float(shape.radius))
    if isinstance(shape, shapes.Ellipse):
        return np.hypot(float(shape.a) * n_object[:, 0], float(shape.b) * n_object[:, 1])
    return np.max(n_object @ np.asarray(shape.centres).T, axis=1) + float(shape.radius)


def np_edge_normals(vertices):
    e = np.roll(vertices, -1, axis=0) - vertices
    return np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]


def dense_directions(n=20000):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.stack([np.cos(t), np.sin(t)], axis=1)


def np_sat_shape_polygon(shape, T, vertices):
    """Largest separating gap over 20000 directions plus every flat side's normal (where
    the gap has a kink): -MTD up to a quadratic direction-sampling error."""
    normals = [dense_directions(), -np_edge_normals(vertices)]
    if isinstance(shape, shapes.RoundedPolygon):
        normals.append(np_edge_normals(np.asarray(shape.centres)) @ np_rotation(T[2]).T)
    normals = np.concatenate(normals)
    h_obj = np_support(shape, normals @ np_rotation(T[2])) + normals @ np.asarray(T[:2])
    h_poly = np.max(-normals @ np.asarray(vertices).T, axis=1)
    return np.max(-(h_obj + h_poly))


def np_sat_polygons(va, vb):
    normals = np.concatenate([dense_directions(), np_edge_normals(va), -np_edge_normals(vb)])
    return np.max(np.min(normals @ vb.T, axis=1) - np.max(normals @ va.T, axis=1))


# ------------------------------------------------------------------ strategies


def shape_of(kind, p1, p2, vertices=None, fraction=0.5):
    if kind == "disc":
        return shapes.Disc(jnp.asarray(0.02 + 0.06 * p1))
    if kind == "ellipse":
        return shapes.Ellipse(jnp.asarray(0.02 + 0.08 * p1), jnp.asarray(0.02 + 0.08 * p2))
    radius = (0.05 + 0.75 * fraction) * max_corner_radius(vertices)
    return shapes.rounded_polygon(vertices, radius)


@st.composite
def object_shapes(draw, kind):
    vertices = draw(convex_polygons(VERTICES, VERTICES)) if kind == "rounded_polygon" else None
    return shape_of(kind, draw(unit), draw(unit), vertices, draw(unit))


@st.composite
def obstacles(draw):
    """A convex CCW polygon of VERTICES vertices, 3-24 cm across, near the origin."""
    vertices = draw(convex_polygons(VERTICES, VERTICES))
    return vertices * draw(st.floats(1.0, 1.5))


@st.composite
def poses(draw):
    return np.array([draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05)), draw(angle)])


def direction(theta):
    return np.array([np.cos(theta), np.sin(theta)])


def interior_world(shape, T):
    local = np.mean(np.asarray(shape.centres), axis=0) if hasattr(shape, "centres") else 0.0
    return to_world(T, np.zeros((1, 2)) + local)[0]


# ------------------------------------------------------------------ segments


@SETTINGS
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_point_segment_matches_dense_sampling(xs):
    p, a, b = np.array(xs).reshape(3, 2)
    brute = np.min(np.linalg.norm(segment_samples(a, b, 20001) - p, axis=1))
    d = float(point_segment(p, a, b))
    assert d <= brute + 1e-12
    assert brute - d <= 0.5 * np.linalg.norm(b - a) / 20000 + 1e-12


def test_point_segment_degenerate_segment_is_a_point():
    d = point_segment(np.array([0.3, 0.4]), np.zeros(2), np.zeros(2))
    assert abs(float(d) - 0.5) < 1e-15


@SETTINGS
@given(st.lists(st.floats(-1, 1), min_size=8, max_size=8))
def test_segment_segment_matches_dense_sampling(xs):
    a0, a1, b0, b1 = np.array(xs).reshape(4, 2)
    n = 4001
    sa, sb = segment_samples(a0, a1, n), segment_samples(b0, b1, n)
    brute = np.min(cKDTree(sb).query(sa)[0])  # nearest sampled pair
    d = float(segment_segment(a0, a1, b0, b1))
    # Exact minimum <= any sampled pair; a sampled pair is within half a spacing per side.
    assert d <= brute + 1e-12
    slack = 0.5 * (np.linalg.norm(a1 - a0) + np.linalg.norm(b1 - b0)) / (n - 1)
    assert brute - d <= slack + 1e-12


@SETTINGS
@given(
    st.lists(st.floats(-1, 1), min_size=2, max_size=2),
    angle,
    st.floats(0.05, np.pi - 0.05),
    st.lists(st.floats(0.02, 1.0), min_size=4, max_size=4),
)
def test_crossing_segments_have_zero_distance(x, theta, between, lengths):
    x = np.array(x)
    u, v = direction(theta), direction(theta + between)
    a0, a1 = x - lengths[0] * u, x + lengths[1] * u
    b0, b1 = x - lengths[2] * v, x + lengths[3] * v
    assert float(segment_segment(a0, a1, b0, b1)) == 0.0
    assert float(segment_segment(b1, b0, a0, a1)) == 0.0


def test_segment_segment_parallel_and_collinear():
    z = np.zeros(2)
    x1 = np.array([1.0, 0.0])
    d = segment_segment(z, x1, np.array([0.5, 0.3]), np.array([2.0, 0.3]))
    assert abs(float(d) - 0.3) < 1e-15
    d = segment_segment(z, x1, np.array([1.5, 0.0]), np.array([2.0, 0.0]))
    assert abs(float(d) - 0.5) < 1e-15
    assert float(segment_segment(z, x1, np.array([0.5, 0.0]), np.array([2.0, 0.0]))) == 0.0


@SETTINGS
@given(st.lists(st.floats(-1, 1), min_size=8, max_size=8), unit, unit)
def test_capsule_capsule_is_segment_distance_minus_radii(xs, ra, rb):
    a0, a1, b0, b1 = np.array(xs).reshape(4, 2)
    d = float(capsule_capsule(a0, a1, 0.1 * ra, b0, b1, 0.1 * rb))
    assert abs(d - (float(segment_segment(a0, a1, b0, b1)) - 0.1 * ra - 0.1 * rb)) < 1e-14


def test_two_discs_are_centre_distance_minus_radii():
    z, p = np.zeros(2), np.array([0.3, 0.4])
    assert abs(float(capsule_capsule(z, z, 0.2, p, p, 0.1)) - 0.2) < 1e-15
    d = capsule_capsule(z, z, 0.4, p, p, 0.3)
    assert abs(float(d) + 0.2) < 1e-15


# ------------------------------------------------------------------ line search


@jax.jit
def min_of_kinked(centre, scale, offset):
    """Least value of ``scale |lambda - centre| + offset`` along a segment of length 2."""
    a, b = jnp.array([0.0, 1.0]), jnp.array([2.0, -1.0])
    return pc.segment_min_along(lambda p: scale * jnp.abs(p[0] / 2.0 - centre) + offset, a, b)


@SETTINGS
@given(st.floats(-1, 2), st.floats(0.1, 5), st.floats(-1, 1))
def test_segment_min_along_finds_the_minimum_of_a_convex_function(centre, scale, offset):
    # Convex and kinked, its minimum inside the segment or at either end.
    expected = scale * max(0.0, -centre, centre - 1.0) + offset
    assert abs(float(min_of_kinked(centre, scale, offset)) - expected) < 1e-7


# ------------------------------------------------------------------ capsule vs convex


def capsule_distance(kind, body, T, a, b, radius):
    if kind == "polygon":
        return float(capsule_polygon(body, a, b, radius))
    return float(capsule_shape(body, T, a, b, radius))


def brute_capsule(kind, body, T, a, b, radius):
    """Least distance from the axis to dense boundary samples, minus the radius; -inf when
    the axis starts inside the body (the samples only see the boundary)."""
    if kind == "polygon":
        points, inside = polygon_samples(body), np_polygon_signed_distance(body, [a])[0] < 0
    else:
        points, inside = object_samples(body, T), np_inside_object(body, T, a)
    return -np.inf if inside else np.min(np_point_segment(points, a, b)) - radius


def body_of(kind, draw_shape, draw_polygon, T):
    if kind == "polygon":
        return to_world(T, draw_polygon)
    return draw_shape


KINDS = ["disc", "ellipse", "rounded_polygon", "polygon"]


@pytest.mark.parametrize("kind", KINDS)
@SETTINGS
@given(data=st.data())
def test_capsule_vs_convex_matches_dense_sampling_when_separated(kind, data):
    T = data.draw(poses())
    shape_kind = "disc" if kind == "polygon" else kind
    body = body_of(kind, data.draw(object_shapes(shape_kind)), data.draw(obstacles()), T)
    centre = T[:2] + data.draw(st.floats(0.08, 0.3)) * direction(data.draw(angle))
    half = data.draw(st.floats(0.0, 0.15)) * direction(data.draw(angle))
    a, b, radius = centre - half, centre + half, data.draw(st.floats(0.0, 0.03))
    brute = brute_capsule(kind, body, T, a, b, radius)
    assume(brute > 0.003)
    assert abs(capsule_distance(kind, body, T, a, b, radius) - brute) < 1e-5


@pytest.mark.parametrize("kind", KINDS)
@SETTINGS
@given(data=st.data())
def test_capsule_through_the_centre_is_negative(kind, data):
    T = data.draw(poses())
    shape_kind = "disc" if kind == "polygon" else kind
    body = body_of(kind, data.draw(object_shapes(shape_kind)), data.draw(obstacles()), T)
    centre = np.mean(body, axis=0) if kind == "polygon" else interior_world(body, T)
    u = direction(data.draw(angle))
    length, at = data.draw(st.floats(0.0, 0.3)), data.draw(unit)
    a, b = centre - at * length * u, centre + (1 - at) * length * u
    radius = data.draw(st.floats(0.0, 0.03))
    d = capsule_distance(kind, body, T, a, b, radius)
    assert d < 0.0
    if kind == "disc":  # the axis passes through the centre: depth R + radius, exactly
        assert abs(d + float(body.radius) + radius) < 1e-9
    if kind == "polygon":
        # Deepest axis point plus radius, from the test's own signed distance on samples
        # (1-Lipschitz, so a sample is within half a spacing of the minimum).
        n = 20001
        sd = np_polygon_signed_distance(body, segment_samples(a, b, n))
        assert d <= np.min(sd) - radius + 1e-12
        assert np.min(sd) - radius - d <= 0.5 * length / (n - 1) + 1e-12


def test_disc_capsule_on_an_ellipse_closed_form():
    # A disc of radius 0.01 centred 0.05 above the top of an ellipse (0.08, 0.03).
    ellipse = shapes.Ellipse(jnp.asarray(0.08), jnp.asarray(0.03))
    T = np.array([0.1, -0.2, np.pi / 2])  # ellipse's y axis along world -x
    p = np.array([0.1 - 0.08, -0.2])
    assert abs(float(capsule_shape(ellipse, T, p, p, 0.01)) - 0.04) < 1e-7
    inside = np.array([0.1 - 0.01, -0.2])
    assert abs(float(capsule_shape(ellipse, T, inside, inside, 0.01)) + 0.03) < 1e-7


# ------------------------------------------------------------------ shape vs polygon

SHAPE_KINDS = ["disc", "ellipse", "rounded_polygon"]


@pytest.mark.parametrize("kind", SHAPE_KINDS)
@SETTINGS
@given(data=st.data())
def test_shape_polygon_matches_dense_sampling_when_separated(kind, data):
    shape, T = data.draw(object_shapes(kind)), data.draw(poses())
    offset = data.draw(st.floats(0.1, 0.35)) * direction(data.draw(angle))
    polygon = to_world(np.array([*offset, data.draw(angle)]), data.draw(obstacles()))
    brute = np.min(np_polygon_signed_distance(polygon, object_samples(shape, T)))
    assume(brute > 0.003 and not np_inside_object(shape, T, polygon[0]))
    assert abs(float(shape_polygon(shape, T, polygon)) - brute) < 1e-5


@pytest.mark.parametrize("kind", SHAPE_KINDS)
@SETTINGS
@given(data=st.data())
def test_shape_polygon_overlap_is_negative_and_at_least_the_mtd(kind, data):
    shape, T = data.draw(object_shapes(kind)), data.draw(poses())
    local = data.draw(obstacles())
    # Put the polygon's vertex mean or one vertex on an interior point of the object.
    anchor = np.mean(local, axis=0) if data.draw(st.booleans()) else local[0]
    polygon = to_world(np.array([0.0, 0.0, data.draw(angle)]), local - anchor)
    polygon = (
        polygon + interior_world(shape, T) + 0.01 * data.draw(unit) * direction(data.draw(angle))
    )
    sat = np_sat_shape_polygon(shape, T, polygon)  # -MTD up to 20000 directions
    assume(sat < -1e-4)
    d = float(shape_polygon(shape, T, polygon))
    assert d < 0.0
    # Every candidate gap is <= -MTD <= sat + sampling slack: never less penetration.
    assert d <= sat + 1e-6
    # and, in practice, the refined separating axis is the minimum translation, within
    # 0.2% of it: on a thin ellipse (semi axes 0.02 x 0.0975 m) hypothesis found the
    # kernel's axis giving 0.07182 m against the minimum 0.07172 m (the safe side).
    assert d >= sat - 1e-6 - 2e-3 * abs(sat)


def square(x0, y0, side_x, side_y):
    return np.array([[x0, y0], [x0 + side_x, y0], [x0 + side_x, y0 + side_y], [x0, y0 + side_y]])


# A 1 m square with a (collinear) midpoint vertex on its top edge: five vertices, like the
# random obstacles, so every shape-polygon test shares one compiled kernel per shape type.
BIG_SQUARE = np.insert(square(-0.5, -0.5, 1.0, 1.0), 3, [0.0, 0.5], axis=0)


@SETTINGS
@given(
    st.floats(0.02, 0.2), st.floats(-0.3, 0.3), st.floats(-0.25, 0.25), st.sampled_from(range(4))
)
def test_disc_polygon_matches_closed_form_near_an_edge(radius, along, height, side):
    # Centre beside the middle part of one edge: the deepest direction is its normal.
    rotate = np_rotation(side * np.pi / 2)
    centre = rotate @ np.array([along, -0.5 + height])
    T = np.array([*centre, 0.3])
    d = float(shape_polygon(shapes.Disc(jnp.asarray(radius)), T, BIG_SQUARE))
    expected = np_polygon_signed_distance(BIG_SQUARE, [centre])[0] - radius
    assert abs(d - expected) < 1e-6


@SETTINGS
@given(st.floats(0.05, 0.2), st.floats(0.2, 0.95), st.floats(0.3, np.pi / 2 - 0.3))
def test_disc_polygon_matches_closed_form_at_a_vertex(radius, depth_fraction, theta):
    # Centre outside the corner (-0.5, -0.5), disc overlapping it: the MTD is along the
    # vertex-to-centre direction, found by the refinement, not by a candidate.
    distance = radius * depth_fraction
    centre = np.array([-0.5, -0.5]) - distance * direction(theta)
    d = float(shape_polygon(shapes.Disc(jnp.asarray(radius)), np.array([*centre, 0.0]), BIG_SQUARE))
    assert abs(d - (distance - radius)) < 1e-6


# ------------------------------------------------------------------ polygon vs polygon


@SETTINGS
@given(obstacles(), obstacles(), st.floats(0.05, 0.35), angle, angle)
def test_polygon_polygon_matches_dense_sampling_when_separated(va, vb, gap, heading, spin):
    vb = to_world(np.array([*(gap * direction(heading)), spin]), vb)
    brute = np.min(np_polygon_signed_distance(vb, polygon_samples(va, 8000)))
    assume(brute > 0.003 and np_polygon_signed_distance(va, vb[:1])[0] > 0)
    assert abs(float(polygon_polygon(va, vb)) - brute) < 1e-6


@SETTINGS
@given(obstacles(), obstacles(), st.floats(0.0, 0.04), angle, angle)
def test_polygon_polygon_overlap_is_minus_the_mtd(va, vb, gap, heading, spin):
    vb = to_world(np.array([*(gap * direction(heading)), spin]), vb)
    sat = np_sat_polygons(va, vb)
    assume(sat < -1e-4)
    assert abs(float(polygon_polygon(va, vb)) - sat) < 1e-5


@SETTINGS
@given(st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8))
def test_overlapping_axis_aligned_squares_closed_form(xs):
    ax, ay, bx, by = (0.5 * x for x in xs[:4])
    aw, ah, bw, bh = (0.1 + 0.5 * x for x in xs[4:])
    # Depth along an axis: the shorter push that separates the projections.
    overlap_x = min(ax + aw - bx, bx + bw - ax)
    overlap_y = min(ay + ah - by, by + bh - ay)
    assume(min(overlap_x, overlap_y) > 1e-6)
    d = float(polygon_polygon(square(ax, ay, aw, ah), square(bx, by, bw, bh)))
    assert abs(d + min(overlap_x, overlap_y)) < 1e-12


# ------------------------------------------------------------------ continuity


CONTINUITY_SHAPES = [
    shapes.Disc(jnp.asarray(0.1)),
    shapes.Ellipse(jnp.asarray(0.12), jnp.asarray(0.04)),
    shapes.rounded_polygon(
        np.array([[0, 0], [0.1, -0.02], [0.14, 0.04], [0.12, 0.08], [0.02, 0.1]]), 0.01
    ),
]


@pytest.mark.parametrize("shape", CONTINUITY_SHAPES, ids=["disc", "ellipse", "rounded_polygon"])
@pytest.mark.parametrize("heading", [0.0, 0.6, 1.3], ids=["edge", "vertex", "skew"])
def test_sliding_across_contact_is_continuous(shape, heading):
    # Slide the object along a straight line into the big square, across first contact.
    start = np.array([-0.5, -0.5]) - 0.4 * direction(heading)

    def distance(t):
        T = np.array([*(start + t * direction(heading)), 0.4])
        return float(shape_polygon(shape, T, BIG_SQUARE))

    steps = 301
    ts = np.linspace(0.0, 0.6, steps)
    d = np.array([distance(t) for t in ts])
    assert d[0] > 0.05 and d[-1] < -0.05
    # A signed distance is 1-Lipschitz in translation, and only falls as the object goes in.
    step = ts[1] - ts[0]
    assert np.max(np.abs(np.diff(d))) <= step * (1 + 1e-9) + 1e-12
    assert np.all(np.diff(d) <= 1e-12)
    # Bisect to the sign change: both sides of it, 1e-11 m of travel apart, are ~0, so the
    # separated (exact) and overlap (separating-axis) branches meet without a step.
    lo, hi = ts[d > 0][-1], ts[d <= 0][0]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if distance(mid) > 0 else (lo, mid)
    assert hi - lo < 1e-11
    assert 0.0 < distance(lo) < 1e-9
    assert -1e-9 < distance(hi) <= 0.0


# ------------------------------------------------------------------ float32, vmap, jit


def as32(tree):
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.float32), tree)


def float32_cases():
    """name -> (kernel, in_axes, batched float64 arguments, single-pair float64 reference)."""
    rng = np.random.default_rng(7)
    n = 16
    a, b = rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(-0.3, 0.3, (n, 2))
    c, e = rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(-0.3, 0.3, (n, 2))
    radius = rng.uniform(0.0, 0.05, n)
    Ts = np.concatenate([rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(0, 6, (n, 1))], axis=1)
    polygon = 1.2 * np.array(
        [[-0.1, -0.08], [0.12, -0.1], [0.15, 0.05], [0.0, 0.12], [-0.12, 0.04]]
    )
    polygons = np.stack([to_world(T, polygon) for T in Ts])
    ellipse = shapes.Ellipse(jnp.asarray(0.09), jnp.asarray(0.04))
    rounded = shapes.rounded_polygon(0.6 * polygon, 0.01)
    r = [float(x) for x in radius]
    rows = range(n)
    return {
        "segment_segment": (
            pc.segment_segment_distance,
            0,
            (a, b, c, e),
            [segment_segment(a[i], b[i], c[i], e[i]) for i in rows],
        ),
        "capsule_capsule": (
            pc.capsule_capsule_distance,
            0,
            (a, b, radius, c, e, radius),
            [capsule_capsule(a[i], b[i], r[i], c[i], e[i], r[i]) for i in rows],
        ),
        "capsule_ellipse": (
            pc.capsule_shape_distance,
            (None, 0, 0, 0, 0),
            (ellipse, Ts, a, b, radius),
            [capsule_shape(ellipse, Ts[i], a[i], b[i], r[i]) for i in rows],
        ),
        "capsule_polygon": (
            pc.capsule_polygon_distance,
            0,
            (polygons, a, b, radius),
            [capsule_polygon(polygons[i], a[i], b[i], r[i]) for i in rows],
        ),
        "ellipse_polygon": (
            pc.shape_polygon_distance,
            (None, None, 0),
            (ellipse, Ts[0], polygons),
            [shape_polygon(ellipse, Ts[0], polygons[i]) for i in rows],
        ),
        "rounded_polygon_polygon": (
            pc.shape_polygon_distance,
            (None, 0, None),
            (rounded, Ts, polygon),
            [shape_polygon(rounded, Ts[i], polygon) for i in rows],
        ),
        "polygon_polygon": (
            pc.polygon_polygon_distance,
            (None, 0),
            (polygon, polygons),
            [polygon_polygon(polygon, polygons[i]) for i in rows],
        ),
    }


FLOAT32_NAMES = [
    "segment_segment",
    "capsule_capsule",
    "capsule_ellipse",
    "capsule_polygon",
    "ellipse_polygon",
    "rounded_polygon_polygon",
    "polygon_polygon",
]


@pytest.mark.parametrize("name", FLOAT32_NAMES)
def test_float32_under_vmap_and_jit_matches_float64(name):
    fn, axes, args, reference = float32_cases()[name]
    d32 = jax.jit(jax.vmap(fn, in_axes=axes))(*as32(args))
    d64 = np.array([float(x) for x in reference])
    assert d32.dtype == jnp.float32 and d32.shape == d64.shape
    if name != "segment_segment":
        assert np.any(d64 < 0) and np.any(d64 > 0)  # both branches exercised
    np.testing.assert_allclose(np.asarray(d32), d64, atol=1e-4)
