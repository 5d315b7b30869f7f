"""Shared-joint IK: every fingertip of one robot placed together, checked with the
independent NumPy forward kinematics of test_urdf_tree."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.spatial import robot_tree, robot_tree_ik
from reconfig.robots.tree_arrays import tree_arrays, tree_structure
from reconfig.robots.urdf_tree import load_robot_tree
from tests.robots.test_urdf_tree import (
    BASE_POSE,
    EXAMPLES,
    MOVABLE,
    base_matrix,
    numpy_link_poses,
    urdf_text,
    write,
)

jax.config.update("jax_enable_x64", True)

TIPS = ("f1_tip", "f2_tip")
POINTS = np.array([[0.004, 0.0, 0.0], [0.0, 0.0, 0.01]])


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return load_robot_tree(write(tmp_path_factory.mktemp("urdf"), urdf_text()))


def numpy_tips(q) -> np.ndarray:
    poses = numpy_link_poses(dict(zip(MOVABLE, q, strict=True)), base_matrix())
    return np.stack(
        [poses[name][:3, :3] @ p + poses[name][:3, 3] for name, p in zip(TIPS, POINTS, strict=True)]
    )


def solver(tree, links):
    structure, arrays = tree_structure(tree), tree_arrays(tree, jnp.float64)
    lower, upper = jnp.asarray(tree.lower), jnp.asarray(tree.upper)
    return jax.jit(
        lambda q0, targets: robot_tree_ik.solve_tips(
            structure, arrays, jnp.asarray(BASE_POSE), q0, links, jnp.asarray(POINTS[: len(links)]),
            targets, lower, upper, iterations=40,
        )
    )  # fmt: skip


def test_two_fingertips_sharing_joints_reach_their_targets_together(tree):
    solve = solver(tree, tuple(tree.link_index(n) for n in TIPS))
    rng = np.random.default_rng(4)
    for _ in range(5):
        goal = np.array([rng.uniform(-0.08, 0.18), *rng.uniform(-0.9, 0.9, 3)])
        start = goal + rng.normal(scale=0.15, size=4)
        start[0] = np.clip(start[0], tree.lower[0], tree.upper[0])
        result = solve(jnp.asarray(start), jnp.asarray(numpy_tips(goal)))
        np.testing.assert_allclose(numpy_tips(np.asarray(result.q)), numpy_tips(goal), atol=1e-9)
        assert float(result.miss.max()) < 1e-9


def test_unreachable_target_stays_within_limits_and_reports_its_miss(tree):
    solve = solver(tree, (tree.link_index("f1_tip"),))
    far = jnp.asarray(numpy_tips(np.zeros(4))[:1] + np.array([0.0, 0.0, 1.0]))
    result = solve(jnp.zeros(4), far)
    q = np.asarray(result.q)
    assert np.all(q >= tree.lower) and np.all(q <= tree.upper)
    assert q[0] == pytest.approx(tree.upper[0])  # the slide pushed to its end
    expected_miss = np.linalg.norm(numpy_tips(q)[0] - np.asarray(far[0]))
    assert float(result.miss[0]) == pytest.approx(expected_miss, rel=1e-9)
    assert expected_miss > 0.5


def test_panda_flange_reaches_a_pose_from_a_nearby_start():
    panda = load_robot_tree(EXAMPLES / "robots" / "panda.urdf")
    structure, arrays = tree_structure(panda), tree_arrays(panda, jnp.float64)
    link = panda.link_index("panda_link8")
    base = jnp.array([0.0, 0, 0, 1, 0, 0, 0])
    rng = np.random.default_rng(5)
    goal = rng.uniform(panda.lower + 0.3, panda.upper - 0.3)
    target = robot_tree.link_points(
        structure, arrays, base, jnp.asarray(goal), (link,), jnp.zeros((1, 3))
    )
    start = goal + rng.normal(scale=0.2, size=7)
    result = robot_tree_ik.solve_tips(
        structure, arrays, base, jnp.asarray(start), (link,), jnp.zeros((1, 3)), target,
        jnp.asarray(panda.lower), jnp.asarray(panda.upper),
    )  # fmt: skip
    assert float(result.miss[0]) < 1e-9
