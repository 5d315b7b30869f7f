"""Mesh obstacles, distance grids, surface samples and mass properties against independent
references: the analytic box and sphere distances (NumPy), trimesh's own inertia of finely
tessellated solids, and closed-form surface equations."""

import jax

jax.config.update("jax_enable_x64", True)


import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import trimesh  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from kernels.spatial import distance as sd  # noqa: E402
from reconfig.errors import SceneError  # noqa: E402
from reconfig.spatial.mass_properties import mass_properties  # noqa: E402
from reconfig.spatial.mesh import distance_grid, load_mesh, surface_samples  # noqa: E402
from tests.paths import ROOT  # noqa: E402

MESHES = ROOT / "examples" / "meshes"
grid_values = jax.jit(jax.vmap(sd.grid_distance, in_axes=(None, 0)))
grid_gradients = jax.jit(jax.vmap(jax.grad(sd.grid_distance, argnums=1), in_axes=(None, 0)))

BOX_HALF = np.array([0.04, 0.06, 0.1])
BOX_CENTER_MESH = np.array([0.01, -0.02, 0.1])  # the box mesh's centre in its own frame
POSE_QUAT = Rotation.from_rotvec([0.2, -0.4, 0.7]).as_quat(scalar_first=True)
POSE = np.concatenate([[0.3, -0.1, 0.2], POSE_QUAT])
SPHERE_RADIUS = 0.1


def numpy_box_distance(center, half, R, points):
    """Signed box distance by clamping (outside) and the nearest face (inside)."""
    q = (points - center) @ R
    closest = np.clip(q, -half, half)
    inside = np.all(np.abs(q) <= half, axis=1)
    depth = np.min(half - np.abs(q), axis=1)
    return np.where(inside, -depth, np.linalg.norm(q - closest, axis=1))


@pytest.fixture(scope="module")
def box_grid():
    mesh = trimesh.creation.box(2 * BOX_HALF)
    mesh.apply_translation(BOX_CENTER_MESH)
    grid = distance_grid(mesh, POSE, spacing=0.01, padding=0.03)
    R = Rotation.from_quat(POSE_QUAT, scalar_first=True).as_matrix()
    world_center = POSE[:3] + R @ BOX_CENTER_MESH
    return grid, R, world_center


@pytest.fixture(scope="module")
def sphere_grid():
    mesh = trimesh.creation.icosphere(3, radius=SPHERE_RADIUS)
    # Hausdorff gap between the icosphere and the sphere: the faces' least plane distance.
    planes = np.abs(np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0]))
    gap = SPHERE_RADIUS - planes.min()
    return distance_grid(mesh, [0, 0, 0, 1, 0, 0, 0], spacing=0.012, padding=0.03), gap


def node_positions(grid):
    axes = [
        np.asarray(grid.origin[d] + grid.spacing * np.arange(n))
        for d, n in enumerate(grid.values.shape)
    ]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def test_box_grid_nodes_are_the_exact_box_distance(box_grid):
    grid, _, _ = box_grid
    nodes = node_positions(grid).reshape(-1, 3)
    expected = numpy_box_distance(BOX_CENTER_MESH, BOX_HALF, np.eye(3), nodes)
    assert np.any(expected < 0)
    np.testing.assert_allclose(np.asarray(grid.values).ravel(), expected, atol=1e-12)


def test_box_grid_interpolation_within_bound_in_the_world(box_grid):
    grid, R, world_center = box_grid
    rng = np.random.default_rng(0)
    local = rng.uniform(-1, 1, (2000, 3)) * (BOX_HALF + 0.029)
    points = world_center + local @ R.T
    expected = numpy_box_distance(world_center, BOX_HALF, R, points)
    got = np.asarray(grid_values(grid, points))
    h = float(grid.spacing)
    assert np.all(np.abs(got - expected) <= np.sqrt(3) / 2 * h)
    # Trilinear interpolation reproduces the linear distance next to a face (the cell's
    # nearest feature is that face for all 8 corners): 1 mm outside a face's middle.
    normal_points = world_center + (np.array([BOX_HALF[0] + 0.001, 0.0, 0.0]) @ R.T)[None]
    np.testing.assert_allclose(grid_values(grid, normal_points), 0.001, atol=1e-12)


def test_sphere_grid_within_tessellation_and_interpolation_bounds(sphere_grid):
    grid, gap = sphere_grid
    h = float(grid.spacing)
    rng = np.random.default_rng(1)
    points = rng.uniform(-1, 1, (3000, 3)) * (SPHERE_RADIUS + 0.029)
    exact = np.linalg.norm(points, axis=1) - SPHERE_RADIUS
    got = np.asarray(grid_values(grid, points))
    assert np.all(np.abs(got - exact) <= gap + np.sqrt(3) / 2 * h)
    # Outside a convex mesh the distance's Hessian has trace <= 2 / d, so the trilinear
    # error is <= h^2 / (4 d_min), d_min the least distance over the cell.
    far = exact > 3 * h
    bound = gap + h * h / (4 * (exact[far] - np.sqrt(3) * h - gap))
    assert far.sum() > 100
    assert np.all(np.abs(got[far] - exact[far]) <= bound)
    # The node values: exact mesh distances, within the gap of the sphere's.
    nodes = node_positions(grid).reshape(-1, 3)
    node_exact = np.linalg.norm(nodes, axis=1) - SPHERE_RADIUS
    assert np.all(np.abs(np.asarray(grid.values).ravel() - node_exact) <= gap + 1e-12)
    assert np.all(
        np.sign(np.asarray(grid.values).ravel()[np.abs(node_exact) > gap])
        == np.sign(node_exact[np.abs(node_exact) > gap])
    )


def test_outside_extension_is_continuous_and_a_lower_bound(box_grid):
    grid, R, world_center = box_grid
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(300, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    local = directions * rng.uniform(0.2, 2.0, (300, 1))  # beyond the grid's box
    points = world_center + local @ R.T
    upper = np.asarray(grid.origin) + float(grid.spacing) * (np.array(grid.values.shape) - 1)
    mesh_frame = (points - POSE[:3]) @ np.asarray(grid.R)
    outside = np.any((mesh_frame < np.asarray(grid.origin)) | (mesh_frame > upper), axis=1)
    assert outside.all()
    exact = numpy_box_distance(world_center, BOX_HALF, R, points)
    got = np.asarray(grid_values(grid, points))
    h = float(grid.spacing)
    assert np.all(got <= exact + np.sqrt(2) / 2 * h)  # conservative, up to interpolation
    assert np.all(got >= exact / np.sqrt(2) - h)  # and not far below: sqrt(e^2+s^2) >= (e+s)/sqrt 2
    # Continuity across the grid's box: a ray from the centre, stepping 0.1 mm.
    ray = world_center + np.linspace(0, 0.4, 4001)[:, None] * (R @ directions[0])[None]
    along = np.asarray(grid_values(grid, ray))
    assert np.max(np.abs(np.diff(along))) <= 2 * 1e-4


def test_gradients_finite_on_nodes_faces_and_outside(box_grid, sphere_grid):
    for grid in (box_grid[0], sphere_grid[0]):
        nodes = node_positions(grid)
        picks = nodes.reshape(-1, 3)[:: max(1, nodes.size // 3 // 400)]
        corners = nodes[[0, -1]][:, [0, -1]][:, :, [0, -1]].reshape(-1, 3)
        mesh_points = np.concatenate(
            [picks, corners, corners * 3.0, picks + 0.5 * float(grid.spacing)]
        )
        world = mesh_points @ np.asarray(grid.R).T + np.asarray(grid.t)
        gradients = np.asarray(grid_gradients(grid, world))
        assert np.all(np.isfinite(gradients))
    # Between nodes the gradient matches central differences.
    grid = sphere_grid[0]
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.12, 0.12, (50, 3))
    step = 1e-7
    fd = np.stack(
        [
            (grid_values(grid, points + step * e) - grid_values(grid, points - step * e))
            / (2 * step)
            for e in np.eye(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(grid_gradients(grid, points), fd, atol=1e-5)


def test_float32_grid_keeps_float32():
    grid = sd.DistanceGrid(
        origin=jnp.zeros(3, jnp.float32),
        spacing=jnp.float32(0.1),
        values=jnp.ones((3, 3, 3), jnp.float32),
        R=jnp.eye(3, dtype=jnp.float32),
        t=jnp.zeros(3, jnp.float32),
    )
    out = jax.eval_shape(sd.grid_distance, grid, jnp.ones(3, jnp.float32))
    assert out.dtype == jnp.float32


# ------------------------------------------------------------------------ loading


def test_load_mesh_errors_name_the_file_and_what_is_allowed(tmp_path):
    with pytest.raises(SceneError, match=r"missing\.stl not found.*STL or OBJ"):
        load_mesh("missing.stl", tmp_path)
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(np.random.default_rng(4).bytes(300))
    with pytest.raises(SceneError, match=r"garbage\.stl.*STL or OBJ"):
        load_mesh("garbage.stl", tmp_path)
    (tmp_path / "empty.obj").write_text("# nothing here\n")
    with pytest.raises(SceneError, match=r"empty\.obj.*STL or OBJ"):
        load_mesh("empty.obj", tmp_path)
    open_box = trimesh.creation.box((0.1, 0.1, 0.1))
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)
    open_box.export(tmp_path / "open.stl")
    with pytest.raises(SceneError, match=r"open\.stl is not watertight.*closed"):
        load_mesh("open.stl", tmp_path)
    (tmp_path / "shape.ply").write_text("ply\n")
    with pytest.raises(SceneError, match=r"shape\.ply.*STL or OBJ"):
        load_mesh("shape.ply", tmp_path)


def test_shipped_pillar_loads_watertight_with_its_documented_size():
    mesh = load_mesh("pillar.stl", MESHES)
    assert mesh.is_watertight and mesh.volume > 0
    np.testing.assert_allclose(mesh.bounds, [[-0.04, -0.04, 0.0], [0.04, 0.04, 0.5]], atol=1e-6)
    # An octagon 0.08 across its flats: area 2 (sqrt 2 - 1) w^2 times the height.
    np.testing.assert_allclose(mesh.volume, 2 * (np.sqrt(2) - 1) * 0.08**2 * 0.5, rtol=1e-5)
    assert (MESHES / "pillar.stl").read_bytes()[80:84] == np.uint32(len(mesh.faces)).tobytes()


# ------------------------------------------------------------------------ surfaces, mass


def test_surface_samples_lie_on_the_surfaces_and_spread_by_area():
    sphere = surface_samples("sphere", {"radius": 0.05}, 500)
    assert sphere.shape == (500, 3)
    np.testing.assert_allclose(np.linalg.norm(sphere, axis=1), 0.05, atol=1e-14)
    assert np.linalg.norm(sphere.mean(axis=0)) < 1e-3
    axes = np.array([0.08, 0.05, 0.03])
    ellipsoid = surface_samples("ellipsoid", {"semi_axes": axes}, 400)
    np.testing.assert_allclose(np.linalg.norm(ellipsoid / axes, axis=1), 1.0, atol=1e-14)
    r, length = 0.03, 0.12
    cylinder = surface_samples("cylinder", {"radius": r, "length": length}, 1000)
    assert cylinder.shape == (1000, 3)
    on_cap = np.isclose(np.abs(cylinder[:, 2]), length / 2)
    on_side = np.isclose(np.hypot(cylinder[:, 0], cylinder[:, 1]), r)
    assert np.all(on_cap | on_side)
    assert np.all(np.hypot(cylinder[:, 0], cylinder[:, 1]) <= r + 1e-14)
    assert np.all(np.abs(cylinder[:, 2]) <= length / 2 + 1e-14)
    cap_fraction = 2 * np.pi * r * r / (2 * np.pi * r * r + 2 * np.pi * r * length)
    assert abs((on_cap & ~on_side).mean() - cap_fraction) < 0.01


@pytest.mark.parametrize(
    "shape_name, dims, mesh",
    [
        ("sphere", {"radius": 0.05}, trimesh.creation.icosphere(5, radius=0.05)),
        (
            "ellipsoid",
            {"semi_axes": [0.08, 0.05, 0.03]},
            trimesh.creation.icosphere(5).apply_scale([0.08, 0.05, 0.03]),
        ),
        (
            "cylinder",
            {"radius": 0.03, "length": 0.12},
            trimesh.creation.cylinder(radius=0.03, height=0.12, sections=512),
        ),
    ],
)
def test_mass_properties_match_trimesh_inertia(shape_name, dims, mesh):
    mass = 0.3
    mesh.density = mass / mesh.volume
    props = mass_properties(shape_name, dims, mass)
    assert props.mass == pytest.approx(mesh.mass)
    np.testing.assert_allclose(props.com, mesh.center_mass, atol=1e-6)
    np.testing.assert_allclose(props.inertia, mesh.moment_inertia, rtol=2e-3, atol=1e-9)
