"""The viewer's low-poly meshes and packed arrays against their definitions (NumPy only)."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from reconfig.viewer import meshes, traces


def _segment_distance(points, a, b):
    d = b - a
    t = np.clip(((points - a) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


def test_capsule_vertices_lie_on_the_capsule_surface():
    rng = np.random.default_rng(0)
    ends = rng.normal(size=(5, 2, 3))
    radii = rng.uniform(0.005, 0.05, size=5)
    mesh = meshes.capsules(ends, radii)
    assert mesh.vertices.shape[0] == 5 and mesh.faces.max() < mesh.vertices.shape[1]
    for k in range(5):
        distance = _segment_distance(mesh.vertices[k], *ends[k])
        np.testing.assert_allclose(distance, radii[k], atol=1e-12)
    # Both ends are reached: the poles lie on the axis, a radius beyond each end.
    axis = (ends[:, 1] - ends[:, 0]) / np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)[:, None]
    reach = np.einsum("kvi,ki->kv", mesh.vertices - ends[:, None, 0], axis)
    lengths = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    np.testing.assert_allclose(reach.max(axis=1), lengths + radii, atol=1e-12)
    np.testing.assert_allclose(reach.min(axis=1), -radii, atol=1e-12)


def test_a_capsule_of_zero_length_is_a_sphere():
    centre = np.array([0.1, -0.2, 0.3])
    mesh = meshes.capsules(np.stack([centre, centre])[None], 0.02)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices[0] - centre, axis=1), 0.02)


def test_sphere_vertices_lie_on_the_sphere_and_average_to_its_centre():
    centres = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    mesh = meshes.spheres(centres, np.array([0.01, 0.5]))
    for k, r in enumerate((0.01, 0.5)):
        np.testing.assert_allclose(np.linalg.norm(mesh.vertices[k] - centres[k], axis=1), r)
        np.testing.assert_allclose(mesh.vertices[k].mean(axis=0), centres[k], atol=1e-12)


def test_cone_opens_along_its_axis_at_its_half_angle():
    apex, axis = np.array([[0.1, 0.2, 0.3]]), np.array([[0.0, 0.6, -0.8]])
    mesh = meshes.cones(apex, axis, 0.05, np.arctan(0.7))
    np.testing.assert_allclose(mesh.vertices[0, 0], apex[0])
    rays = mesh.vertices[0, 1:] - apex[0]
    np.testing.assert_allclose(rays @ axis[0], 0.05, atol=1e-12)
    cosines = (rays @ axis[0]) / np.linalg.norm(rays, axis=1)
    np.testing.assert_allclose(np.arccos(cosines), np.arctan(0.7), atol=1e-12)


def test_fan_of_a_counter_clockwise_polygon_faces_up_and_covers_its_area():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    mesh = meshes.fan(square, z=0.25)
    assert np.all(mesh.vertices[:, 2] == 0.25)
    triangles = mesh.vertices[mesh.faces]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    assert np.all(normals[:, 2] > 0)
    np.testing.assert_allclose(0.5 * normals[:, 2].sum(), 2.0)


def test_join_keeps_every_triangle_of_every_mesh():
    rng = np.random.default_rng(1)
    batch = meshes.capsules(rng.normal(size=(3, 4, 2, 3)), 0.1)  # 3 frames of 4 capsules
    joined = meshes.join(batch)
    for frame in range(3):
        separate = np.concatenate([batch.vertices[frame, m][batch.faces] for m in range(4)])
        np.testing.assert_array_equal(joined.vertices[frame][joined.faces], separate)


def test_grid_mesh_wraps_its_columns_when_asked():
    grid = np.zeros((4, 6, 3))
    assert len(meshes.grid_mesh(grid).faces) == 2 * 3 * 5
    assert len(meshes.grid_mesh(grid, wrap=True).faces) == 2 * 3 * 6


@pytest.mark.parametrize("dtype, numpy_dtype", [("f4", "<f4"), ("u4", "<u4")])
def test_packed_arrays_decode_to_the_values(dtype, numpy_dtype):
    values = np.array([[0.5, 1.25], [3.0, 7.0]]) if dtype == "f4" else np.array([[0, 1], [3, 7]])
    spec = traces.packed(values, dtype)
    decoded = np.frombuffer(base64.b64decode(spec["bdata"]), numpy_dtype)
    assert spec["dtype"] == dtype
    np.testing.assert_array_equal(decoded, values.reshape(-1))


def test_segments_break_polylines_with_gaps():
    joined = traces.segments([np.zeros((2, 3)), np.ones((3, 3))])
    assert joined.shape == (6, 3) and np.all(np.isnan(joined[2]))


def test_matplotlib_colour_names_become_css_colours():
    assert traces.css("tab:blue") == "#1f77b4"
    assert traces.css(["#FBE5A6", "black"]) == ["#fbe5a6", "#000000"]
