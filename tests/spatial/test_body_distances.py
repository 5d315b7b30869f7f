"""The planner's body distances (``kernels.spatial.energy``) against dense sampling of
the verifier's NumPy fields (``reconfig.spatial.plan_checks``): the golden-section
search along links, the fingertips as point queries, and a sphere object's closed
forms (capsule against the ball, the ball against obstacles)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.spatial import distance as sd
from kernels.spatial import energy as spatial_energy
from kernels.spatial import robots as kr
from reconfig.config import loading
from reconfig.spatial import model as sg
from reconfig.spatial import plan_checks as sv
from reconfig.spatial import scene as sp
from reconfig.spatial.placement import initial_state
from tests.paths import ROOT

SAMPLES = 4001


def _rotation(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _dense_minimum(field, a, b) -> np.ndarray:
    """(m,) least of ``field`` (points (N, 3) -> (N,)) over SAMPLES points of each
    segment ``a[i]``-``b[i]``."""
    t = np.linspace(0.0, 1.0, SAMPLES)
    return np.array(
        [field(a_i + t[:, None] * (b_i - a_i)).min() for a_i, b_i in zip(a, b, strict=True)]
    )


def test_segment_minimum_finds_a_convex_fields_minimum():
    box = sp.BoxObstacle((0.1, 0.0, 0.2), (0.03, 0.02, 0.05), (0.9, 0.1, -0.3, 0.3))
    R = sv.quat_matrices(np.array([box.quat]) / np.linalg.norm(box.quat))[0]
    centre, half = jnp.asarray(box.center), jnp.asarray(box.half_extents)

    def field(p):
        return sd.box_distance(centre, half, jnp.asarray(R), p)

    rng = np.random.default_rng(2)
    a, b = np.asarray(box.center) + rng.uniform(-0.1, 0.1, (2, 60, 3))
    found = np.asarray(
        jax.jit(jax.vmap(lambda a, b: spatial_energy.segment_minimum(field, a, b)))(a, b)
    )
    dense = _dense_minimum(sv.box_field(box), a, b)
    length = np.linalg.norm(b - a, axis=1)
    # Every value found is the field at a point of the segment; the dense samples miss
    # the minimum by at most half their gap, the search by the final bracket's width.
    bracket = 2 / (sd.SEGMENT_SEEDS - 1) * 0.618034**sd.GOLDEN_STEPS
    assert np.all(found >= dense - 0.5 / (SAMPLES - 1) * length - 1e-12)
    assert np.all(found <= dense + bracket * length + 1e-12)
    assert np.any(dense < 0) and np.any(dense > 0)  # crossing and clear segments both


@pytest.fixture(scope="module")
def sphere_world():
    """The sphere example with exact-field obstacles (a box table, a sphere beside the
    object), at its start placement and at joint angles moved from it."""
    scene = loading.load_scene(ROOT / "examples" / "spatial-sphere.toml")
    obstacles = (
        sp.BoxObstacle((0.0, 0.0, -0.01), (0.6, 0.6, 0.01), (1.0, 0.0, 0.0, 0.0)),
        sp.SphereObstacle((0.0, 0.13, 0.3), 0.05),
    )
    scene = dataclasses.replace(
        scene, environment=dataclasses.replace(scene.environment, obstacles=obstacles)
    )
    _, q0 = initial_state(scene)
    return scene, np.asarray(scene.object.start, float), np.asarray(q0, float)


def test_sphere_object_body_distances_match_dense_sampling(sphere_world):
    scene, pose, q0 = sphere_world
    segment = sg.segment(scene, np.stack([pose, pose]))
    robots = segment.robots
    layout = robots.layout
    radius = np.asarray(robots.body_radius)
    R_O = sv.quat_matrices(pose[None, 3:])[0]
    ball = scene.object.shape.radius
    box, sphere = scene.environment.obstacles
    box_field = sv.box_field(box)
    centre = np.asarray(sphere.center)

    def obstacle_field(p):
        return np.minimum(box_field(p), np.linalg.norm(p - centre, axis=-1) - sphere.radius)

    def object_field(p):  # the object's field at world points
        return sv.object_field(scene.object.shape, (p - pose[:3]) @ R_O)

    rng = np.random.default_rng(0)
    B = len(layout.body_links)
    count = spatial_energy.object_obstacle_count(segment)
    assert count == 1
    distances = jax.jit(lambda T, q: spatial_energy.body_distances(segment, T, q))
    for trial in range(4):
        q = q0 + (0.0 if trial == 0 else rng.normal(0.0, 0.3, q0.shape))
        d = np.asarray(distances(jnp.asarray(pose), jnp.asarray(q)))
        poses = kr.link_poses(robots, jnp.asarray(q))
        ends = np.asarray(kr.bodies(robots, poses))
        short = np.asarray(kr.bodies(robots, poses, against_object=True))
        to_obstacles = _dense_minimum(obstacle_field, ends[:, 0], ends[:, 1]) - radius
        on = list(layout.object_bodies)
        to_object = _dense_minimum(object_field, short[on, 0], short[on, 1]) - radius[on]
        length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
        slack = 0.5 / (SAMPLES - 1) * length + 1e-12
        bracket = 2 / 7 * 0.618034**sd.GOLDEN_STEPS * length
        assert np.all(d[:B] >= to_obstacles - slack) and np.all(
            d[:B] <= to_obstacles + bracket + 1e-12
        )
        tips = list(layout.tip_bodies)
        assert np.allclose(d[tips], obstacle_field(ends[tips, 0]) - radius[tips], atol=1e-12)
        # The closed form is exact: the dense samples bound it within their half gap.
        got = d[B : B + len(on)]
        assert np.all(got <= to_object + 1e-12) and np.all(got >= to_object - slack[on])
        # The ball against the obstacles: its surface sampled densely.
        u = rng.normal(size=(20000, 3))
        surface = pose[:3] + ball * u / np.linalg.norm(u, axis=1, keepdims=True)
        object_obstacle = obstacle_field(surface).min()
        assert d[B + len(on)] == pytest.approx(object_obstacle, abs=2e-4)
        assert d[B + len(on)] <= object_obstacle + 1e-12
