"""The robots shipped in examples/robots: the 6-DOF arm of the spatial scenes against its
DH rows (kernels.spatial.arm), and the Panda with a three-fingered hand against the bare
Panda, its geometry, and fingertips that move."""

from __future__ import annotations

import math
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.spatial import arm, robot_tree, robot_tree_ik
from reconfig.robots.tree_arrays import tree_arrays, tree_structure
from reconfig.robots.urdf_tree import load_robot_tree
from tests.robots.test_urdf_tree import EXAMPLES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

jax.config.update("jax_enable_x64", True)

ROBOTS = EXAMPLES / "robots"
TIPS = ("f1_tip", "f2_tip", "f3_tip")
ARM_DOWN = [0.0, -0.3, 0.0, -2.36, 0.0, 2.05, 0.0]  # flange pointing down at z ~ 0.45 m
FINGERS_BENT = [0.1, 0.5, 0.6, 0.5]  # abduction, three flexions (rad)
FINGER_JOINTS = tuple(f"{f}_joint{k}" for f in ("f1", "f2", "f3") for k in range(4))


def kinematics(tree):
    return tree_structure(tree), tree_arrays(tree, jnp.float64)


# ---------------------------------------------------------------------- six-dof-arm.urdf


@pytest.fixture(scope="module")
def sphere_scene():
    return tomllib.loads((EXAMPLES / "spatial-sphere.toml").read_text())


def test_six_dof_arm_frames_equal_the_dh_chain(sphere_scene):
    tree = load_robot_tree(ROBOTS / "six-dof-arm.urdf")
    structure, arrays = kinematics(tree)
    agent = sphere_scene["agents"][1]  # a base turned about z, off the origin
    dh_arm = arm.spatial_arm(
        agent["base"], agent["dh"], agent["joint_limits"], agent["tip_radius"],
        agent["link_radius"], jnp.float64,
    )  # fmt: skip
    base = jnp.asarray(agent["base"], jnp.float64)
    dh_frames = jax.jit(lambda q: arm.frames(dh_arm, q))
    poses = jax.jit(lambda q: robot_tree.link_poses(structure, arrays, base, q))
    links = ["base", *(f"link{i}" for i in range(1, 7))]
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = jnp.asarray(rng.uniform(tree.lower, tree.upper))
        expected, got = np.asarray(dh_frames(q)), np.asarray(poses(q))
        for i, name in enumerate(links):
            np.testing.assert_allclose(got[tree.link_index(name)], expected[i], atol=1e-12)
        np.testing.assert_allclose(got[tree.link_index("tip")], expected[6], atol=1e-12)


def test_six_dof_arm_joints_and_limits_are_the_scenes(sphere_scene):
    tree = load_robot_tree(ROBOTS / "six-dof-arm.urdf")
    assert tree.joint_names == tuple(f"joint{i}" for i in range(1, 7))
    for agent in sphere_scene["agents"]:
        limits = np.asarray(agent["joint_limits"])
        np.testing.assert_array_equal(tree.lower, limits[:, 0])
        np.testing.assert_array_equal(tree.upper, limits[:, 1])


def test_six_dof_arm_collisions_are_its_link_capsules(sphere_scene):
    """One cylinder of link_radius along every DH link of non-zero length, from the
    origin of frame i-1 to that of frame i (the last stops the tip radius short of the
    fingertip centre, as the spatial_arm's does against the object); none on the tip."""
    tree = load_robot_tree(ROBOTS / "six-dof-arm.urdf")
    structure, arrays = kinematics(tree)
    agent = sphere_scene["agents"][0]
    dh_arm = arm.spatial_arm(
        agent["base"], agent["dh"], agent["joint_limits"], agent["tip_radius"],
        agent["link_radius"], jnp.float64,
    )  # fmt: skip
    q = jnp.asarray([0.3, -0.7, 1.1, 0.4, -0.9, 2.0])
    segments = np.array(arm.link_capsules(dh_arm, q))
    lengths = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    last = segments[-1, 1] - segments[-1, 0]
    segments[-1, 1] = segments[-1, 0] + last * (1 - agent["tip_radius"] / np.linalg.norm(last))
    poses = np.asarray(robot_tree.link_poses(structure, arrays, jnp.asarray(agent["base"]), q))
    assert len(tree.capsules) == int(np.sum(lengths > 0)) == 4 and not tree.boxes
    for c in tree.capsules:
        i = int(tree.links[c.link].removeprefix("link")) - 1  # DH link i+1
        T = poses[c.link]
        ends = np.stack([T[:3, :3] @ c.a + T[:3, 3], T[:3, :3] @ c.b + T[:3, 3]])
        assert c.radius == agent["link_radius"]
        np.testing.assert_allclose(np.sort(ends, axis=0), np.sort(segments[i], axis=0), atol=1e-12)


# ---------------------------------------------------------------------- panda-hand.urdf


@pytest.fixture(scope="module")
def hand():
    return load_robot_tree(ROBOTS / "panda-hand.urdf")


def test_panda_hand_loads_with_the_arm_joints_then_twelve_finger_joints(hand):
    panda = load_robot_tree(ROBOTS / "panda.urdf")
    assert hand.joint_names == (*panda.joint_names, *FINGER_JOINTS)
    assert len(hand.joint_names) == 7 + 12
    np.testing.assert_array_equal(hand.lower[:7], panda.lower)
    np.testing.assert_array_equal(hand.upper[:7], panda.upper)
    # Allegro's finger limits (abduction, then the three flexion joints), rad.
    np.testing.assert_array_equal(hand.lower[7:11], [-0.47, -0.196, -0.174, -0.227])
    np.testing.assert_array_equal(hand.upper[7:11], [0.47, 1.61, 1.709, 1.618])
    np.testing.assert_array_equal(hand.lower[7:], np.tile(hand.lower[7:11], 3))
    np.testing.assert_array_equal(hand.upper[7:], np.tile(hand.upper[7:11], 3))


def test_panda_hand_flange_moves_as_the_bare_panda(hand):
    panda = load_robot_tree(ROBOTS / "panda.urdf")
    base = jnp.asarray([0.1, -0.2, 0.05, math.cos(0.3), 0.0, 0.0, math.sin(0.3)])
    hand_poses = jax.jit(lambda q: robot_tree.link_poses(*kinematics(hand), base, q))
    panda_poses = jax.jit(lambda q: robot_tree.link_poses(*kinematics(panda), base, q))
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(hand.lower, hand.upper)
        got = np.asarray(hand_poses(jnp.asarray(q)))
        expected = np.asarray(panda_poses(jnp.asarray(q[:7])))
        for name in panda.links:
            np.testing.assert_allclose(
                got[hand.link_index(name)], expected[panda.link_index(name)], atol=1e-12
            )


def test_panda_hand_geometry_is_primitives_with_bare_tips(hand):
    assert hand.approximated == ()
    for tip in TIPS:
        link = hand.link_index(tip)
        assert not [c for c in hand.capsules if c.link == link]
        assert not [b for b in hand.boxes if b.link == link]
        # The distal cylinder ends at least a fingertip radius short of the tip centre.
        distal = hand.link_index(tip.replace("tip", "link3"))
        centre = hand.origins[link][:3, 3]  # in the distal link's frame
        (cylinder,) = [c for c in hand.capsules if c.link == distal]
        assert hand.parents[link] == distal
        far_end = max((cylinder.a, cylinder.b), key=lambda p: float(np.dot(p, centre)))
        assert np.linalg.norm(centre - far_end) >= 0.012 - 1e-12
        assert cylinder.radius == pytest.approx(0.009)
    assert [hand.links[b.link] for b in hand.boxes] == ["palm"]


def test_panda_hand_fingers_sit_at_120_degrees_and_flex_inward(hand):
    """Flange down, straight fingers: the three fingertips at 120 degrees about the palm
    axis, equally far from it; flexing every finger brings its tip closer to the axis."""
    structure, arrays = kinematics(hand)
    base = jnp.asarray([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    q = np.zeros(19)
    q[:7] = ARM_DOWN

    def tips_in_palm(q):
        poses = np.asarray(robot_tree.link_poses(structure, arrays, base, jnp.asarray(q)))
        palm = poses[hand.link_index("palm")]
        return np.stack([(np.linalg.inv(palm) @ poses[hand.link_index(t)])[:3, 3] for t in TIPS])

    straight = tips_in_palm(q)
    radii = np.linalg.norm(straight[:, :2], axis=1)
    np.testing.assert_allclose(radii, radii[0], atol=1e-12)
    angles = np.degrees(np.arctan2(straight[:, 1], straight[:, 0]))
    np.testing.assert_allclose(np.sort(angles), [-120.0, 0.0, 120.0], atol=1e-9)
    np.testing.assert_allclose(straight[:, 2], straight[0, 2], atol=1e-12)
    assert straight[0, 2] > 0.1  # along the palm normal, beyond the flange
    q[7:] = np.tile([0.0, 0.3, 0.3, 0.3], 3)
    bent = np.linalg.norm(tips_in_palm(q)[:, :2], axis=1)
    assert np.all(bent < radii - 0.02)


@pytest.fixture(scope="module")
def tip_solver(hand):
    structure, arrays = kinematics(hand)
    base = jnp.asarray([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    links = tuple(hand.link_index(t) for t in TIPS)
    points = jnp.zeros((3, 3))

    @jax.jit
    def solve(q0, targets, lower, upper):
        return robot_tree_ik.solve_tips(
            structure, arrays, base, q0, links, points, targets, lower, upper, iterations=40
        )

    @jax.jit
    def tips(q):
        return robot_tree.link_points(structure, arrays, base, q, links, points)

    return solve, tips


def test_each_fingertip_moves_5_mm(hand, tip_solver):
    """From a reachable configuration (flange down, fingers half bent), every fingertip in
    turn, and then all three at once, reach targets 5 mm away in random directions to
    1e-6 m, within the limits."""
    solve, tips = tip_solver
    q_ref = np.concatenate([ARM_DOWN, np.tile(FINGERS_BENT, 3)])
    lower, upper = jnp.asarray(hand.lower), jnp.asarray(hand.upper)
    start = np.asarray(tips(jnp.asarray(q_ref)))
    rng = np.random.default_rng(17)
    moves = []
    for t in range(3):
        for _ in range(3):
            d = rng.normal(size=3)
            move = np.zeros((3, 3))
            move[t] = 0.005 * d / np.linalg.norm(d)
            moves.append(move)
    d = rng.normal(size=(3, 3))
    moves.append(0.005 * d / np.linalg.norm(d, axis=1, keepdims=True))
    for move in moves:
        targets = start + move
        result = solve(jnp.asarray(q_ref), jnp.asarray(targets), lower, upper)
        q = np.asarray(result.q)
        assert float(result.miss.max()) < 1e-6
        np.testing.assert_allclose(np.asarray(tips(jnp.asarray(q))), targets, atol=1e-6)
        assert np.all(q >= hand.lower) and np.all(q <= hand.upper)


def test_each_finger_alone_moves_its_tip_in_every_direction(hand, tip_solver):
    """At the same configuration each fingertip's velocity over its own four joints has
    rank 3 (smallest singular value > 0.02 m/rad), and no other finger's joints move it."""
    _, tips = tip_solver
    q_ref = np.concatenate([ARM_DOWN, np.tile(FINGERS_BENT, 3)])
    J = np.asarray(jax.jacfwd(lambda q: tips(q).reshape(-1))(jnp.asarray(q_ref)))
    for t in range(3):
        own = slice(7 + 4 * t, 11 + 4 * t)
        assert np.linalg.svd(J[3 * t : 3 * t + 3, own], compute_uv=False)[-1] > 0.02
        others = np.delete(J[3 * t : 3 * t + 3, 7:], np.s_[4 * t : 4 * t + 4], axis=1)
        np.testing.assert_array_equal(others, 0.0)
