"""Spatial signed distances against independent computations: NumPy clamping for boxes,
Eberly's root-finding closest point (SciPy brentq) for ellipsoids, dense surface and
segment sampling for cylinders and segments, closed forms for parallel and degenerate
segments; gradients finite at every singular point."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.optimize import brentq  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from kernels.spatial import distance as sd  # noqa: E402

box = jax.jit(jax.vmap(sd.box_distance, in_axes=(None, None, None, 0)))
ellipsoid = jax.jit(jax.vmap(sd.ellipsoid_distance, in_axes=(None, 0)))
cylinder = jax.jit(jax.vmap(sd.cylinder_distance, in_axes=(None, None, 0)))
segments = jax.jit(jax.vmap(sd.segment_segment_distance))


def numpy_box_distance(center, half, R, points):
    """Signed box distance by clamping (outside) and the nearest face (inside)."""
    q = (points - center) @ R  # rows: R^T (p - c)
    closest = np.clip(q, -half, half)
    outside = np.linalg.norm(q - closest, axis=1)
    inside = np.all(np.abs(q) <= half, axis=1)
    depth = np.min(half - np.abs(q), axis=1)
    return np.where(inside, -depth, outside)


def test_box_distance_matches_numpy_clamping_inside_and_outside():
    rng = np.random.default_rng(0)
    for _ in range(5):
        center = rng.uniform(-1, 1, 3)
        half = rng.uniform(0.05, 0.4, 3)
        R = Rotation.random(random_state=rng).as_matrix()
        points = center + rng.uniform(-0.8, 0.8, (400, 3))
        expected = numpy_box_distance(center, half, R, points)
        got = np.asarray(box(center, half, R, points))
        assert np.any(expected < 0) and np.any(expected > 0)
        np.testing.assert_allclose(got, expected, atol=1e-12)


def test_sphere_distance_closed_form():
    rng = np.random.default_rng(1)
    center = np.array([0.1, -0.2, 0.3])
    points = rng.normal(size=(100, 3)) * 0.2
    got = jax.vmap(sd.sphere_distance, in_axes=(None, None, 0))(center, 0.15, points)
    np.testing.assert_allclose(got, np.linalg.norm(points - center, axis=1) - 0.15, atol=1e-14)
    assert float(sd.object_sphere_distance(jnp.asarray(0.15), jnp.zeros(3))) == -0.15


def eberly_ellipsoid_distance(axes, p):
    """Exact signed distance to an ellipsoid: the closest point is ``a_i^2 p_i / (a_i^2 + t)``
    at the largest root t > -a_min^2 of ``sum (a_i p_i / (a_i^2 + t))^2 = 1``."""
    a2 = axes**2

    def excess(t):
        return np.sum((axes * p / (a2 + t)) ** 2) - 1.0

    lo = -a2.min() + 1e-15
    hi = np.linalg.norm(axes * p) + 1.0
    t = brentq(excess, lo, hi, xtol=1e-16, rtol=1e-15, maxiter=500)
    closest = a2 * p / (a2 + t)
    inside = np.sum((p / axes) ** 2) < 1.0
    return (-1.0 if inside else 1.0) * np.linalg.norm(p - closest)


def test_ellipsoid_distance_sign_and_documented_bounds():
    rng = np.random.default_rng(2)
    axes = np.array([0.08, 0.05, 0.03])
    kappa = 2 * axes.min() * axes.max() / (axes.min() ** 2 + axes.max() ** 2)
    # Generic points: avoid the axis planes where Eberly's root can be degenerate.
    unit_ball = rng.normal(size=(100, 3))
    unit_ball *= rng.uniform(0, 1, (100, 1)) ** (1 / 3) / np.linalg.norm(unit_ball, axis=1)[:, None]
    points = np.concatenate([rng.uniform(-0.15, 0.15, (300, 3)), 0.99 * unit_ball * axes])
    points = points[np.min(np.abs(points), axis=1) > 1e-3]
    exact = np.array([eberly_ellipsoid_distance(axes, p) for p in points])
    approx = np.asarray(ellipsoid(axes, points))
    inside = exact < 0
    assert inside.sum() > 5 and (~inside).sum() > 100
    np.testing.assert_array_equal(approx < 0, inside)
    out, ins = ~inside, inside
    assert np.all(approx[out] <= exact[out] + 1e-12)
    assert np.all(approx[out] >= kappa * exact[out] - 1e-12)
    assert np.all(np.abs(approx[ins]) >= kappa * np.abs(exact[ins]) - 1e-12)
    assert np.all(np.abs(approx[ins]) <= axes.max() / axes.min() * np.abs(exact[ins]) + 1e-12)
    # First-order exact next to the surface: 1 mm out, the error is far below 1 mm.
    directions = rng.normal(size=(50, 3))
    on_surface = directions / np.linalg.norm(directions / axes, axis=1, keepdims=True)
    normals = on_surface / axes**2
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    near = on_surface + 1e-3 * normals
    np.testing.assert_allclose(ellipsoid(axes, near), 1e-3, atol=2e-5)


def test_ellipsoid_with_equal_axes_is_the_exact_sphere_distance():
    rng = np.random.default_rng(3)
    points = rng.normal(size=(100, 3)) * 0.1
    got = ellipsoid(np.full(3, 0.06), points)
    np.testing.assert_allclose(got, np.linalg.norm(points, axis=1) - 0.06, atol=1e-14)


def test_cylinder_distance_matches_dense_surface_sampling():
    r, half = 0.04, 0.07
    angles = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    heights = np.linspace(-half, half, 281)
    lateral = np.stack(
        [
            np.repeat(r * np.cos(angles), len(heights)),
            np.repeat(r * np.sin(angles), len(heights)),
            np.tile(heights, len(angles)),
        ],
        axis=1,
    )
    radii = np.linspace(0, r, 80)
    disc = np.stack(
        [np.outer(radii, np.cos(angles)).ravel(), np.outer(radii, np.sin(angles)).ravel()], axis=1
    )
    caps = [np.column_stack([disc, np.full(len(disc), z)]) for z in (half, -half)]
    tree = cKDTree(np.concatenate([lateral, *caps]))
    # Sampling error: half the largest gap between samples (arc 2 pi r / 720, step 0.5 mm).
    tolerance = 0.5 * np.hypot(2 * np.pi * r / 720, 2 * half / 280) + 1e-9
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.1, 0.1, (400, 3))
    unsigned, _ = tree.query(points)
    inside = (np.hypot(points[:, 0], points[:, 1]) < r) & (np.abs(points[:, 2]) < half)
    expected = np.where(inside, -unsigned, unsigned)
    got = np.asarray(cylinder(r, half, points))
    assert inside.sum() > 10
    assert np.all(np.abs(got - expected) <= tolerance)
    # Sampled distances can only overstate |d|, outside and inside.
    assert np.all(got[~inside] <= expected[~inside] + 1e-12)
    assert np.all(np.abs(got[inside]) <= np.abs(expected[inside]) + 1e-12)


def brute_segments(a0, a1, b0, b1, n=801):
    lam = np.linspace(0, 1, n)[:, None]
    pa = a0 + lam * (a1 - a0)
    pb = b0 + lam * (b1 - b0)
    d, _ = cKDTree(pb).query(pa)
    gap = 0.5 * (np.linalg.norm(a1 - a0) + np.linalg.norm(b1 - b0)) / (n - 1)
    return d.min(), gap


def test_segment_segment_distance_matches_dense_sampling():
    rng = np.random.default_rng(5)
    ends = rng.uniform(-0.3, 0.3, (200, 4, 3))
    got = np.asarray(segments(ends[:, 0], ends[:, 1], ends[:, 2], ends[:, 3]))
    for k, (a0, a1, b0, b1) in enumerate(ends):
        sampled, gap = brute_segments(a0, a1, b0, b1)
        assert got[k] <= sampled + 1e-12
        assert got[k] >= sampled - gap - 1e-12


def test_segment_segment_parallel_degenerate_and_crossing_cases():
    e = np.eye(3)
    z = np.zeros(3)
    cases = [
        # parallel, overlapping, offset 0.2 along y: the offset
        (z, e[0], 0.5 * e[0] + 0.2 * e[1], 1.5 * e[0] + 0.2 * e[1], 0.2),
        # parallel, disjoint along the axis: endpoint gap (0.5, 0.2)
        (z, e[0], 1.5 * e[0] + 0.2 * e[1], 2.5 * e[0] + 0.2 * e[1], np.hypot(0.5, 0.2)),
        # collinear, overlapping
        (z, e[0], 0.5 * e[0], 2 * e[0], 0.0),
        # crossing at the origin
        (-e[0], e[0], -e[1], e[1], 0.0),
        # skew lines' common perpendicular interior to both: z-offset 0.3
        (-e[0], e[0], -e[1] + 0.3 * e[2], e[1] + 0.3 * e[2], 0.3),
        # a zero-length segment (a point) against a segment
        (0.5 * e[0] + 0.4 * e[1], 0.5 * e[0] + 0.4 * e[1], z, e[0], 0.4),
        # two points
        (z, z, e[1], e[1], 1.0),
        # almost parallel (det ~ 1e-16): still the endpoint-based answer
        (z, e[0], 0.3 * e[2], e[0] + 0.3 * e[2] + 1e-8 * e[1], 0.3),
    ]
    ends = [np.stack(column) for column in zip(*[case[:4] for case in cases], strict=True)]
    got = np.asarray(segments(*ends))
    np.testing.assert_allclose(got, [case[4] for case in cases], atol=1e-9)
    grad = jax.grad(sd.segment_segment_distance, argnums=(0, 1, 2, 3))
    grads = jax.jit(jax.vmap(grad))(*ends)
    assert all(np.all(np.isfinite(g)) for g in grads)


def test_capsule_distances():
    a, b = np.array([-0.1, 0.0, 0.0]), np.array([0.1, 0.0, 0.0])
    center = np.array([0.03, 0.2, 0.05])
    exact = float(sd.point_segment_distance(center, a, b)) - 0.05 - 0.01
    assert exact == pytest.approx(np.hypot(0.2, 0.05) - 0.06)

    def field(p):
        return sd.sphere_distance(center, 0.05, p)

    capsule = jax.jit(sd.capsule_field_distance, static_argnums=(0, 4))
    for samples in (2, 5, 41):
        got = float(capsule(field, a, b, 0.01, samples))
        assert exact - 1e-12 <= got <= exact + 0.2 / (2 * (samples - 1)) + 1e-12
    got = float(sd.capsule_capsule_distance(a, b, 0.01, center, center, 0.05))
    assert got == pytest.approx(exact, abs=1e-14)


def test_gradients_finite_at_singular_points_and_match_finite_differences():
    half = np.array([0.1, 0.2, 0.3])
    R = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    center = np.array([0.1, 0.0, -0.1])
    singular = {
        "box centre": lambda p: sd.box_distance(center, half, R, p),
        "ellipsoid": lambda p: sd.ellipsoid_distance(jnp.array([0.1, 0.05, 0.03]), p),
        "cylinder": lambda p: sd.cylinder_distance(0.04, 0.07, p),
        "sphere": lambda p: sd.sphere_distance(jnp.zeros(3), 0.1, p),
    }
    special = {
        "box centre": [center, center + R @ half, center + R @ (half * [1, 0, 0])],
        "ellipsoid": [np.zeros(3), np.array([0.1, 0.0, 0.0])],
        "cylinder": [np.zeros(3), np.array([0.0, 0.0, 0.07]), np.array([0.04, 0, 0.07])],
        "sphere": [np.zeros(3)],
    }
    rng = np.random.default_rng(6)
    step = 1e-6
    for name, f in singular.items():
        grad = jax.jit(jax.vmap(jax.grad(f)))
        values = jax.jit(jax.vmap(f))
        assert np.all(np.isfinite(grad(jnp.asarray(np.stack(special[name]))))), name
        points = rng.uniform(-0.3, 0.3, (5, 3))
        fd = np.stack(
            [
                (values(points + step * e) - values(points - step * e)) / (2 * step)
                for e in np.eye(3)
            ],
            axis=1,
        )
        np.testing.assert_allclose(grad(points), fd, atol=1e-6, err_msg=name)


def test_dtype_preserved_in_float32():
    p = jnp.array([0.3, 0.1, -0.2], jnp.float32)
    f32 = jnp.float32
    shapes = [
        lambda: sd.box_distance(
            jnp.zeros(3, f32), jnp.ones(3, f32) * 0.1, jnp.eye(3, dtype=f32), p
        ),
        lambda: sd.sphere_distance(jnp.zeros(3, f32), f32(0.1), p),
        lambda: sd.ellipsoid_distance(jnp.array([0.1, 0.2, 0.3], f32), p),
        lambda: sd.cylinder_distance(f32(0.1), f32(0.2), p),
        lambda: sd.segment_segment_distance(p, 2 * p, -p, jnp.zeros(3, f32)),
        lambda: sd.capsule_field_distance(
            lambda q: sd.sphere_distance(-p, f32(0.1), q), p, 2 * p, f32(0.01), 4
        ),
    ]
    assert all(jax.eval_shape(shape).dtype == jnp.float32 for shape in shapes)
