"""kernels.spatial.robots and reconfig.spatial.robot_model: a scene's robots as one tree.

Against independent computations: the DH arms joined under one root against
``kernels.spatial.arm`` (the DH product and its own IK) and a plain NumPy DH product;
a branching URDF tree whose two fingertips share joints against central differences
of its forward kinematics (Jacobians, torques by virtual work, joint travel bounds) and
against FK targets (shared-joint IK); the collision pairs against the adjacency rule
worked out by hand for that tree."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.spatial import arm as spatial_arm
from kernels.spatial import robots as kr
from reconfig.config import loading
from reconfig.spatial.robot_model import scene_robots
from tests.paths import EXAMPLES
from tests.spatial.test_spatial_arm import numpy_frames

LIMIT = "<limit lower='-2.5' upper='2.5' effort='10' velocity='1'/>"


def _revolute(name, parent, child, xyz, axis):
    return (
        f"<joint name='{name}' type='revolute'><parent link='{parent}'/><child link='{child}'/>"
        f"<origin xyz='{xyz}' rpy='0.1 -0.2 0.3'/><axis xyz='{axis}'/>{LIMIT}</joint>"
    )


def _link(name, length=None):
    if length is None:
        return f"<link name='{name}'/>"
    return (
        f"<link name='{name}'><collision><origin xyz='0 0 {length / 2}'/><geometry>"
        f"<cylinder radius='0.01' length='{length}'/></geometry></collision></link>"
    )


def y_robot() -> str:
    """A base, two shared joints, then two branches of four joints each ending in a tip
    link; ``hub`` (between the shared part and the branches) has no geometry."""
    parts = [_link("base", 0.1), _link("upper", 0.2), _link("hub")]
    joints = [
        _revolute("j1", "base", "upper", "0 0 0.1", "0 0 1"),
        _revolute("j2", "upper", "hub", "0 0 0.2", "0 1 0"),
    ]
    for side, y in (("l", 0.04), ("r", -0.04)):
        names = ["hub", *(f"{side}{k}" for k in range(1, 5))]
        for k in range(1, 5):
            parts.append(_link(f"{side}{k}", 0.05))
            axis = "0 1 0" if k % 2 else "1 0 0"
            xyz = f"0 {y} 0.02" if k == 1 else "0 0 0.05"
            joints.append(_revolute(f"{side}j{k}", names[k - 1], names[k], xyz, axis))
        parts.append(_link(f"{side}_tip"))
        joints.append(
            f"<joint name='{side}_fix' type='fixed'><parent link='{side}4'/>"
            f"<child link='{side}_tip'/><origin xyz='0 0 0.05'/></joint>"
        )
    return "<robot name='y'>" + "".join(parts + joints) + "</robot>"


SCENE = """
name = "y-robot"
dimension = 3

[object]
shape = "sphere"
radius = 0.03
mass = 0.1
start = [0.0, 0.0, 0.55, 1.0, 0.0, 0.0, 0.0]
goal = [0.0, 0.0, 0.55, 1.0, 0.0, 0.0, 0.0]

[environment]
gravity = [0.0, 0.0, -9.81]

[[robots]]
name = "y"
urdf = "y.urdf"
base = [0.1, -0.05, 0.02, 0.9238795325112867, 0.0, 0.0, 0.3826834323650898]

[[agents]]
name = "left"
kind = "robot_tip"
robot = "y"
tip_link = "l_tip"
tip_radius = 0.01
friction = 0.8
contact = [0.0, 1.5]

[[agents]]
name = "right"
kind = "robot_tip"
robot = "y"
tip_link = "r_tip"
tip_radius = 0.012
friction = 0.8
contact = [0.0, -1.5]
"""


@pytest.fixture(scope="module")
def y_scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("y")
    (folder / "y.urdf").write_text(y_robot())
    (folder / "scene.toml").write_text(SCENE)
    return loading.load_scene(folder / "scene.toml")


def _fk(robots, q):
    poses = kr.link_poses(robots, jnp.asarray(q))
    R, p = kr.tip_frames(robots, poses)
    return np.asarray(R), np.asarray(p)


def _log(R) -> np.ndarray:
    """Rotation vector of a rotation matrix (NumPy, angle < pi)."""
    angle = math.acos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))
    if angle < 1e-12:
        return np.zeros(3)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return angle / (2 * math.sin(angle)) * w


# ------------------------------------------------------------------ DH arms, joined


def test_joined_dh_arms_are_the_dh_product():
    scene = loading.load_scene(EXAMPLES / "spatial-sphere.toml")
    robots = scene_robots(scene)
    k = robots.kernel
    assert k.joints == 18 and k.robot_count == 3
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-2.5, 2.5, 18)
        poses = kr.link_poses(k, jnp.asarray(q))
        R, p = (np.asarray(x) for x in kr.tip_frames(k, poses))
        J = np.asarray(kr.tip_jacobians(k, poses))
        bodies = np.asarray(kr.bodies(k, poses))
        for i, agent in enumerate(scene.agents):
            qi = q[6 * i : 6 * i + 6]
            T = numpy_frames(np.asarray(agent.base), np.asarray(agent.dh), qi)
            np.testing.assert_allclose(p[i], T[-1][:3, 3], atol=1e-12)
            np.testing.assert_allclose(R[i], T[-1][:3, :3], atol=1e-12)
            arm = spatial_arm.spatial_arm(
                agent.base, agent.dh, agent.joint_limits, agent.tip_radius, agent.link_radius
            )
            J_dh = np.asarray(spatial_arm.jacobian(arm, jnp.asarray(qi)))
            np.testing.assert_allclose(J[i][:, 6 * i : 6 * i + 6], J_dh, atol=1e-12)
            assert np.all(np.delete(J[i], np.s_[6 * i : 6 * i + 6], axis=1) == 0.0)
            # Its bodies: the links of non-zero length between consecutive origins.
            origins = np.array([F[:3, 3] for F in T])
            links = [
                origins[j : j + 2]
                for j in range(6)
                if np.linalg.norm(origins[j + 1] - origins[j]) > 0
            ]
            own = f"of agent {agent.name!r}"
            mine = [
                bodies[b]
                for b, name in enumerate(robots.body_names)
                if name.endswith(own) and name.startswith("link")
            ]
            np.testing.assert_allclose(np.array(mine), np.array(links), atol=1e-12)


def test_joined_ik_takes_each_arms_own_steps():
    scene = loading.load_scene(EXAMPLES / "spatial-sphere.toml")
    k = scene_robots(scene).kernel
    rng = np.random.default_rng(4)
    q_goal = rng.uniform(-1.0, 1.0, 18)
    R, p = _fk(k, q_goal)
    start = q_goal + rng.normal(0.0, 0.2, 18)
    q, miss, turn = kr.inverse_kinematics(
        k, jnp.asarray(R), jnp.asarray(p), jnp.asarray(start), 12, orientation_weight=0.05
    )
    for i, agent in enumerate(scene.agents):
        arm = spatial_arm.spatial_arm(
            agent.base, agent.dh, agent.joint_limits, agent.tip_radius, agent.link_radius
        )
        s = slice(6 * i, 6 * i + 6)
        q_i, miss_i, turn_i = spatial_arm.inverse_kinematics(
            arm, jnp.asarray(R[i]), jnp.asarray(p[i]), jnp.asarray(start[s]), 12,
            orientation_weight=0.05,
        )  # fmt: skip
        np.testing.assert_allclose(np.asarray(q)[s], np.asarray(q_i), atol=1e-10)
        assert float(miss[i]) == pytest.approx(float(miss_i), abs=1e-12)


# ------------------------------------------------------------------ a branching tree


def test_tree_jacobians_are_central_differences(y_scene):
    robots = scene_robots(y_scene)
    k = robots.kernel
    assert k.joints == 10 and robots.robots[0].from_urdf
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.0, 1.0, 10)
    J = np.asarray(kr.tip_jacobians(k, kr.link_poses(k, jnp.asarray(q))))
    R0, _ = _fk(k, q)
    h = 1e-6
    for j in range(10):
        dq = np.zeros(10)
        dq[j] = h
        (Rp, pp), (Rm, pm) = _fk(k, q + dq), _fk(k, q - dq)
        for t in range(2):
            np.testing.assert_allclose(J[t, :3, j], (pp[t] - pm[t]) / (2 * h), atol=1e-8)
            omega = (_log(Rp[t] @ R0[t].T) - _log(Rm[t] @ R0[t].T)) / (2 * h)
            np.testing.assert_allclose(J[t, 3:, j], omega, atol=1e-7)
    # The shared joints move both fingertips; each branch only its own.
    assert np.all(np.abs(J[:, :, :2]).sum(axis=1) > 0)
    assert np.all(J[0, :, 6:] == 0.0) and np.all(J[1, :, 2:6] == 0.0)


def test_shared_joint_ik_places_both_fingertips(y_scene):
    k = scene_robots(y_scene).kernel
    rng = np.random.default_rng(6)
    q_goal = rng.uniform(-1.0, 1.0, 10)
    R, p = _fk(k, q_goal)
    start = q_goal + rng.normal(0.0, 0.05, 10)
    q, miss, turn = kr.inverse_kinematics(
        k, jnp.asarray(R), jnp.asarray(p), jnp.asarray(start), 30, orientation_weight=0.05
    )
    assert np.all(np.asarray(miss) < 1e-9) and np.all(np.asarray(turn) < 1e-8)
    # An unreachable target keeps the limits and reports its miss.
    far = p.copy()
    far[0] += [2.0, 0.0, 0.0]
    q, miss, _ = kr.inverse_kinematics(
        k, jnp.asarray(R), jnp.asarray(far), jnp.asarray(start), 30, orientation_weight=0.05
    )
    assert float(miss[0]) > 1.0
    assert np.all(np.asarray(q) >= -2.5 - 1e-12) and np.all(np.asarray(q) <= 2.5 + 1e-12)


def test_shared_joint_torques_are_the_virtual_work(y_scene):
    robots = scene_robots(y_scene)
    k = robots.kernel
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.0, 1.0, 10)
    normals = rng.normal(size=(2, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    forces = rng.normal(size=(2, 3))
    tau = np.asarray(kr.joint_torques(k, jnp.asarray(q), jnp.asarray(forces), jnp.asarray(normals)))
    R0, p0 = _fk(k, q)
    radii = np.asarray(k.tip_radius)
    local = [R0[t].T @ (-radii[t] * normals[t]) for t in range(2)]  # contacts, tip frames
    h = 1e-6
    for j in range(10):
        dq = np.zeros(10)
        dq[j] = h
        (Rp, pp), (Rm, pm) = _fk(k, q + dq), _fk(k, q - dq)
        work = sum(
            forces[t] @ ((pp[t] + Rp[t] @ local[t]) - (pm[t] + Rm[t] @ local[t])) / (2 * h)
            for t in range(2)
        )
        assert tau[j] == pytest.approx(work, abs=1e-8)


def test_collision_pairs_skip_adjacent_links_only(y_scene):
    robots = scene_robots(y_scene)
    layout = robots.kernel.layout
    names = robots.body_names
    pairs = {frozenset((names[i], names[j])) for i, j in layout.body_pairs}

    def body(link):
        return f"link {link!r} of robot 'y'"

    # Joined by one joint: not checked. Through 'hub', which has no geometry: adjacent.
    for a, b in [("base", "upper"), ("l1", "l2"), ("upper", "l1"), ("upper", "r1"),
                 ("l1", "r1"), ("l4", "the fingertip")]:  # fmt: skip
        b_name = "the fingertip of agent 'left'" if b == "the fingertip" else body(b)
        assert frozenset((body(a), b_name)) not in pairs
    # Two links apart, or on the two branches beyond their first links: checked.
    for a, b in [("base", "l1"), ("l1", "l3"), ("l2", "r2"), ("upper", "l2")]:
        assert frozenset((body(a), body(b))) in pairs
    assert frozenset((body("l3"), "the fingertip of agent 'left'")) in pairs
    assert frozenset((body("base"), "the fingertip of agent 'right'")) in pairs
    # The fingertips are not checked against the object; every link is.
    tips = set(layout.tip_bodies)
    assert set(layout.object_bodies) == set(range(len(names))) - tips


def test_joint_travel_bounds_hold(y_scene):
    robots = scene_robots(y_scene)
    k = robots.kernel
    rng = np.random.default_rng(8)
    ends = jax.jit(lambda q: kr.bodies(k, kr.link_poses(k, q)))
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 10)
        dq = rng.normal(0.0, 0.05, 10)
        moved = np.max(np.linalg.norm(np.asarray(ends(q + dq)) - np.asarray(ends(q)), axis=-1), 1)
        bound = robots.levers @ np.abs(dq)
        assert np.all(moved <= bound * (1 + 1e-9) + 1e-12)
    # The base moves with no joint; the shared joints move every body beyond 'hub'.
    assert np.all(robots.levers[0] == 0) and np.all(robots.levers[2:, :2] > 0)


def test_robot_tip_scene_plan_keys(y_scene):
    from reconfig.spatial.robot_model import joint_mismatches, joint_vectors, plan_joints

    robots = scene_robots(y_scene)
    q = np.random.default_rng(9).uniform(-1, 1, (3, 10))
    per_agent, per_robot = plan_joints(robots, q)
    assert per_agent == [None, None]
    ((name, joints, values),) = per_robot
    assert name == "y" and joints == ["j1", "j2", *(f"{s}j{k}" for s in "lr" for k in range(1, 5))]
    steps = [
        {"contacts": [{"agent": "left"}, {"agent": "right"}],
         "robots": [{"name": "y", "joints": joints, "q": list(values[k])}]}
        for k in range(3)
    ]  # fmt: skip
    plan = {"steps": steps}
    assert joint_mismatches(robots, y_scene, plan) == []
    np.testing.assert_array_equal(joint_vectors(robots, y_scene, plan), q)
    bad = {"steps": [dict(steps[0], contacts=[{"agent": "left", "q": [0.0]}, {"agent": "right"}],
                          robots=[])]}  # fmt: skip
    problems = joint_mismatches(robots, y_scene, bad)
    assert any("robot_tip" in p for p in problems) and any("robots list" in p for p in problems)


def test_box_capsules_contain_the_box_and_stay_thin():
    from reconfig.robots.urdf_tree import CollisionBox
    from reconfig.spatial.robot_model import box_capsules

    rng = np.random.default_rng(10)
    for half in ([0.07, 0.07, 0.01], [0.02, 0.1, 0.03], [0.05, 0.05, 0.05]):
        half = np.asarray(half)
        origin = np.eye(4)
        angle = rng.uniform(0, np.pi)
        origin[:3, :3] = [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                          [0, 0, 1]]  # fmt: skip
        origin[:3, 3] = rng.normal(0, 0.1, 3)
        capsules = box_capsules(CollisionBox(3, origin, half))
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        inside = np.concatenate([rng.uniform(-1, 1, (2000, 3)), corners]) * half
        points = inside @ origin[:3, :3].T + origin[:3, 3]

        def distance(c, p):
            d = c.b - c.a
            t = np.clip((p - c.a) @ d / (d @ d), 0.0, 1.0)
            return np.linalg.norm(p - (c.a + t[:, None] * d), axis=1) - c.radius

        nearest = np.min([distance(c, points) for c in capsules], axis=0)
        assert np.all(nearest <= 1e-12)  # every point of the box is in a capsule
        # No thicker than the box's smallest size allows (a plate is not one fat capsule).
        assert all(c.link == 3 for c in capsules)
        assert max(c.radius for c in capsules) <= np.sqrt(2) * half.min() * (1 + 1e-9) + 1e-12
