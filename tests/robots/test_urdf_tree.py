"""URDF kinematic trees: forward kinematics against a NumPy product of the joint
transforms written here and against yourdfpy's own, Jacobians against finite differences,
the shipped Panda against Franka's published DH table, and every refused URDF."""

from __future__ import annotations

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh
import yourdfpy

from kernels.spatial import robot_tree
from kernels.spatial import robots as kr
from reconfig.config.loading import load_scene
from reconfig.errors import SceneError
from reconfig.robots.tree_arrays import tree_arrays, tree_structure
from reconfig.robots.urdf_tree import bounding_capsule, load_robot_tree
from reconfig.spatial.robot_model import scene_robots

jax.config.update("jax_enable_x64", True)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

# A branching tree: a palm on a base, two fingers, a prismatic slide, a continuous
# joint, a fixed tip, a mimic joint, tilted origins and a non-axis-aligned unit axis.
# (name, type, parent, child, xyz, rpy, axis, (lower, upper) or None, mimic or None)
TILT = (0.0, 0.6, 0.8)
P, R, C, F = "prismatic", "revolute", "continuous", "fixed"
JOINTS = [
    ("slide", P, "base", "palm", (0.1, 0, 0.2), (0, 0, 0.3), (0, 0, 1), (-0.1, 0.2), None),
    ("f1_yaw", R, "palm", "f1_a", (0.03, 0.02, 0.05), (0.2, -0.4, 0.1), (0, 0, 1), (-1, 1), None),
    ("f1_pitch", R, "f1_a", "f1_b", (0, 0, 0.04), (1.5707963, 0, 0), TILT, (-1.5, 1.5), None),
    ("f1_tipfix", F, "f1_b", "f1_tip", (0.035, 0, 0), (0, 0.3, 0), None, None, None),
    ("f2_spin", C, "palm", "f2_a", (-0.03, 0.01, 0.05), (0, 0, -0.7), (1, 0, 0), None, None),
    ("f2_follow", R, "f2_a", "f2_tip", (0, 0.03, 0.02), (0.3, 0.2, 0.1), (0, 1, 0), (-2, 2),
     ("f1_pitch", 0.5, 0.1)),
]  # fmt: skip
LINKS = ["base", "palm", "f1_a", "f1_b", "f1_tip", "f2_a", "f2_tip"]
MOVABLE = ["slide", "f1_yaw", "f1_pitch", "f2_spin"]


def joint_xml(name, kind, parent, child, xyz, rpy, axis, limits, mimic) -> str:
    parts = [
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>',
        f'<origin xyz="{" ".join(map(repr, xyz))}" rpy="{" ".join(map(repr, rpy))}"/>',
    ]
    if axis is not None:
        parts.append(f'<axis xyz="{" ".join(map(repr, map(float, axis)))}"/>')
    if limits is not None:
        parts.append(
            f'<limit lower="{limits[0]!r}" upper="{limits[1]!r}" effort="1" velocity="1"/>'
        )
    if mimic is not None:
        parts.append(f'<mimic joint="{mimic[0]}" multiplier="{mimic[1]!r}" offset="{mimic[2]!r}"/>')
    return "".join(parts) + "</joint>"


def urdf_text(joints=JOINTS, links=LINKS, extra_links: str = "") -> str:
    body = "".join(f'<link name="{n}"/>' for n in links) + extra_links
    joints_xml = "".join(joint_xml(*j) for j in joints)
    return f'<?xml version="1.0"?><robot name="t">{body}{joints_xml}</robot>'


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ----------------------------------------------------------------- an independent NumPy FK


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def homogeneous(R, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def numpy_link_poses(q: dict[str, float], base: np.ndarray) -> dict[str, np.ndarray]:
    """World pose of every link from the JOINTS table: origin Rz(y) Ry(p) Rx(r), then
    the joint's motion (Rodrigues about the unit axis, or a slide along it)."""
    poses = {"base": base}
    for name, kind, parent, child, xyz, rpy, axis, _, mimic in JOINTS:
        origin = homogeneous(rot_z(rpy[2]) @ rot_y(rpy[1]) @ rot_x(rpy[0]), xyz)
        value = q.get(name, 0.0) if mimic is None else mimic[1] * q[mimic[0]] + mimic[2]
        motion = np.eye(4)
        if kind in ("revolute", "continuous"):
            k = np.asarray(axis, float) / np.linalg.norm(axis)
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            motion[:3, :3] = np.eye(3) + math.sin(value) * K + (1 - math.cos(value)) * K @ K
        elif kind == "prismatic":
            motion[:3, 3] = value * np.asarray(axis, float)
        poses[child] = poses[parent] @ origin @ motion
    return poses


BASE_POSE = np.array([0.2, -0.1, 0.3, math.cos(0.4), 0.0, math.sin(0.4) * 0.6, math.sin(0.4) * 0.8])


def base_matrix():
    w, x, y, z = BASE_POSE[3:]
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return homogeneous(R, BASE_POSE[:3])


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return load_robot_tree(write(tmp_path_factory.mktemp("urdf"), urdf_text()))


def random_q(rng):
    return np.array([rng.uniform(-0.1, 0.2), *rng.uniform(-1.0, 1.0, 3)])


def test_joint_vector_is_the_movable_joints_in_file_order(tree):
    assert list(tree.joint_names) == MOVABLE
    assert tree.lower[MOVABLE.index("f2_spin")] == -math.inf
    assert tree.upper[MOVABLE.index("slide")] == 0.2
    assert set(tree.links) == set(LINKS) and tree.links[0] == "base"
    for i, parent in enumerate(tree.parents[1:], start=1):
        assert parent < i  # every parent before its children


def test_forward_kinematics_match_numpy_product_and_yourdfpy(tree, tmp_path):
    structure, arrays = tree_structure(tree), tree_arrays(tree, jnp.float64)
    poses_fn = jax.jit(
        lambda q: robot_tree.link_poses(structure, arrays, jnp.asarray(BASE_POSE), q)
    )
    reference = yourdfpy.URDF.load(str(write(tmp_path, urdf_text())))
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = random_q(rng)
        ours = np.asarray(poses_fn(jnp.asarray(q)))
        expected = numpy_link_poses(dict(zip(MOVABLE, q, strict=True)), base_matrix())
        reference.update_cfg(q)
        for name in LINKS:
            i = tree.link_index(name)
            np.testing.assert_allclose(ours[i], expected[name], atol=1e-12)
            np.testing.assert_allclose(
                ours[i], base_matrix() @ reference.get_transform(name, "base"), atol=1e-12
            )


TREE_SCENE = """
name = "mimic-tree"
dimension = 3

[object]
shape = "sphere"
radius = 0.03
mass = 0.1
start = [0.3, -0.1, 0.6, 1.0, 0.0, 0.0, 0.0]
goal = [0.3, -0.1, 0.6, 1.0, 0.0, 0.0, 0.0]

[environment]
gravity = [0.0, 0.0, -9.81]

[[robots]]
name = "tree"
urdf = "robot.urdf"
base = BASE

[[agents]]
name = "one"
kind = "robot_tip"
robot = "tree"
tip_link = "f1_tip"
tip_radius = 0.01
friction = 0.8
contact = [0.0, 1.5]

[[agents]]
name = "two"
kind = "robot_tip"
robot = "tree"
tip_link = "f2_tip"
tip_radius = 0.008
friction = 0.8
contact = [0.0, -1.5]
"""


@pytest.fixture(scope="module")
def tree_robots(tmp_path_factory):
    """``kernels.spatial.robots.Robots`` of this tree alone, its fingertips at f1_tip and
    f2_tip, from a scene (the path every planner and verifier takes)."""
    folder = tmp_path_factory.mktemp("tree-scene")
    write(folder, urdf_text())
    base = "[" + ", ".join(repr(float(x)) for x in BASE_POSE) + "]"
    (folder / "scene.toml").write_text(TREE_SCENE.replace("BASE", base))
    return scene_robots(load_scene(folder / "scene.toml")).kernel


def numpy_tip_poses(q) -> list[np.ndarray]:
    """The two tip links' world poses by the NumPy product of this file's joints."""
    poses = numpy_link_poses(dict(zip(MOVABLE, q, strict=True)), base_matrix())
    return [poses["f1_tip"], poses["f2_tip"]]


def test_tree_jacobians_match_finite_differences_with_mimic_and_prismatic(tree_robots):
    """``point_jacobians`` of points held on the tip links and ``tip_jacobians``' angular
    rows against central differences of the NumPy product (a prismatic slide, a
    continuous joint and a mimic joint on the paths)."""
    rng = np.random.default_rng(1)
    offsets = np.array([[0.01, -0.02, 0.005], [-0.004, 0.0, 0.012]])  # tip-link frames
    h = 1e-6
    for _ in range(2):
        q = random_q(rng)
        poses = kr.link_poses(tree_robots, jnp.asarray(q))
        tips = numpy_tip_poses(q)
        points = np.stack([T[:3, :3] @ o + T[:3, 3] for T, o in zip(tips, offsets, strict=True)])
        J = np.asarray(kr.point_jacobians(tree_robots, poses, jnp.asarray(points)))
        J_tip = np.asarray(kr.tip_jacobians(tree_robots, poses))
        for k in range(len(q)):
            dq = np.zeros(len(q))
            dq[k] = h
            plus, minus = numpy_tip_poses(q + dq), numpy_tip_poses(q - dq)
            for t in range(2):
                p_plus = plus[t][:3, :3] @ offsets[t] + plus[t][:3, 3]
                p_minus = minus[t][:3, :3] @ offsets[t] + minus[t][:3, 3]
                np.testing.assert_allclose(J[t, :, k], (p_plus - p_minus) / (2 * h), atol=1e-8)
                dR = plus[t][:3, :3] @ minus[t][:3, :3].T  # exp(hat(w) 2h)
                w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2
                np.testing.assert_allclose(J_tip[t, 3:, k], w / (2 * h), atol=1e-8)
    # The mimic joint f2_follow moves f2_tip with f1_pitch: a nonzero column.
    assert np.linalg.norm(J_tip[1, 3:, MOVABLE.index("f1_pitch")]) > 0.4


def test_tree_torques_do_the_virtual_work_of_the_contact_forces(tree_robots):
    """``tau . dq`` equals ``sum_t f_t .`` (displacement of the contact point, held on its
    tip link ``r`` from the centre against the normal), by the NumPy product."""
    rng = np.random.default_rng(6)
    q = np.array([0.05, 0.3, -0.4, 0.7])
    radii = np.asarray(tree_robots.tip_radius)
    normals = rng.normal(size=(2, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    forces = rng.normal(size=(2, 3))
    tau = np.asarray(
        kr.joint_torques(tree_robots, jnp.asarray(q), jnp.asarray(forces), jnp.asarray(normals))
    )
    tips = numpy_tip_poses(q)
    local = [T[:3, :3].T @ (-r * n) for T, r, n in zip(tips, radii, normals, strict=True)]

    def contact_points(x):
        tips_x = numpy_tip_poses(x)
        return np.stack([T[:3, :3] @ c + T[:3, 3] for T, c in zip(tips_x, local, strict=True)])

    h = 1e-6
    for _ in range(4):
        dq = rng.normal(size=4)
        moved = contact_points(q + h * dq) - contact_points(q - h * dq)
        work = float(np.sum(forces * moved) / (2 * h))
        assert float(tau @ dq) == pytest.approx(work, rel=1e-7, abs=1e-10)


def modified_dh(a, d, alpha, theta):
    """Craig's modified DH: Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    T = np.eye(4)
    T[:3, :3] = rot_x(alpha) @ rot_z(theta)
    T[:3, 3] = rot_x(alpha) @ np.array([a, 0.0, 0.0]) + rot_x(alpha) @ rot_z(theta) @ [0, 0, d]
    return T


# Franka's published table: (a m, d m, alpha rad) of joints 1-7 and the flange.
PANDA_DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
    (0.0, 0.107, 0.0),
]


def test_shipped_panda_matches_the_published_dh_table():
    tree = load_robot_tree(EXAMPLES / "robots" / "panda.urdf")
    assert len(tree.joint_names) == 7
    structure, arrays = tree_structure(tree), tree_arrays(tree, jnp.float64)
    identity = jnp.array([0.0, 0, 0, 1, 0, 0, 0])
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(tree.lower, tree.upper)
        T = np.eye(4)
        for (a, d, alpha), theta in zip(PANDA_DH, [*q, 0.0], strict=True):
            T = T @ modified_dh(a, d, alpha, theta)
        poses = robot_tree.link_poses(structure, arrays, identity, jnp.asarray(q))
        np.testing.assert_allclose(poses[tree.link_index("panda_link8")], T, atol=1e-9)


def test_mesh_collision_becomes_a_bounding_capsule_that_contains_it(tmp_path):
    box = trimesh.creation.box(extents=(0.02, 0.03, 0.12))
    box.export(tmp_path / "finger.stl")
    link = (
        '<link name="mesh_link"><collision><origin xyz="0.01 0 0.05" rpy="0.3 0 0"/>'
        '<geometry><mesh filename="finger.stl" scale="1 1 1"/></geometry></collision></link>'
    )
    joint = ("j", "revolute", "base", "mesh_link", (0, 0, 0), (0, 0, 0), (0, 0, 1), (-1, 1), None)
    tree = load_robot_tree(write(tmp_path, urdf_text([joint], ["base"], link)))
    assert tree.approximated == ("mesh_link",)
    (capsule,) = tree.capsules
    R = rot_x(0.3)
    corners = np.asarray(box.vertices) @ R.T + np.array([0.01, 0, 0.05])
    assert_contains(capsule, corners, tolerance=1e-7)  # STL stores float32 vertices
    assert capsule.radius < 0.03  # along the long side, not a sphere around everything


def assert_contains(capsule, points, tolerance=1e-12):
    ab = capsule.b - capsule.a
    t = np.clip((points - capsule.a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
    distance = np.linalg.norm(points - (capsule.a + t[:, None] * ab), axis=1)
    assert distance.max() <= capsule.radius + tolerance


def test_bounding_capsule_contains_random_clouds():
    rng = np.random.default_rng(3)
    for scale in ([0.1, 0.01, 0.02], [0.01, 0.01, 0.01], [0.05, 0.05, 0.001]):
        points = rng.normal(size=(200, 3)) * scale
        assert_contains(bounding_capsule(0, points), points)


def test_cylinder_is_kept_as_its_containing_capsule(tmp_path):
    link = (
        '<link name="c"><collision><origin xyz="0 0 0.1" rpy="0 0 0"/>'
        '<geometry><cylinder radius="0.02" length="0.1"/></geometry></collision></link>'
    )
    joint = ("j", "fixed", "base", "c", (0, 0, 0), (0, 0, 0), None, None, None)
    (capsule,) = load_robot_tree(write(tmp_path, urdf_text([joint], ["base"], link))).capsules
    np.testing.assert_allclose(capsule.a, [0, 0, 0.05])
    np.testing.assert_allclose(capsule.b, [0, 0, 0.15])
    assert capsule.radius == 0.02


# ------------------------------------------------------------------------ refused URDFs

J = ("j", "revolute", "base", "arm", (0, 0, 0), (0, 0, 0), (0, 0, 1), (-1.0, 1.0), None)


def refused(tmp_path, text: str) -> str:
    with pytest.raises(SceneError) as caught:
        load_robot_tree(write(tmp_path, text))
    return str(caught.value)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(SceneError, match="no such file"):
        load_robot_tree(tmp_path / "absent.urdf")


def test_malformed_xml_is_refused(tmp_path):
    assert "not a URDF yourdfpy can read" in refused(tmp_path, "<robot name='x'><link")


def test_unknown_link_is_refused(tmp_path):
    bad = ("j", "revolute", "base", "nowhere", (0, 0, 0), (0, 0, 0), (0, 0, 1), (-1, 1), None)
    assert "child link 'nowhere', which the URDF does not define" in refused(
        tmp_path, urdf_text([bad], ["base"])
    )


def test_loop_is_refused(tmp_path):
    second = ("k", "revolute", "arm", "base", (0, 0, 0), (0, 0, 0), (0, 0, 1), (-1, 1), None)
    message = refused(tmp_path, urdf_text([J, second], ["base", "arm"]))
    assert "no single tree" in message or "loop" in message


def test_link_with_two_parents_is_refused(tmp_path):
    other = ("k", "revolute", "base2", "arm", (0, 0, 0), (0, 0, 0), (0, 0, 1), (-1, 1), None)
    assert "child of two joints" in refused(
        tmp_path, urdf_text([J, other], ["base", "base2", "arm"])
    )


def test_two_roots_are_refused(tmp_path):
    assert "roots 'base', 'loose'" in refused(tmp_path, urdf_text([J], ["base", "arm", "loose"]))


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_unsupported_joint_type_is_refused(tmp_path, kind):
    bad = ("j", kind, "base", "arm", (0, 0, 0), (0, 0, 0), None, None, None)
    assert f"type '{kind}'; allowed: revolute, continuous, prismatic, fixed" in refused(
        tmp_path, urdf_text([bad], ["base", "arm"])
    )


def test_non_unit_axis_is_refused(tmp_path):
    bad = ("j", "revolute", "base", "arm", (0, 0, 0), (0, 0, 0), (0, 0, 2), (-1, 1), None)
    assert "joint 'j' has axis [0.0, 0.0, 2.0] of norm 2; allowed: a unit vector" in refused(
        tmp_path, urdf_text([bad], ["base", "arm"])
    )


def test_revolute_without_limits_is_refused(tmp_path):
    bad = ("j", "revolute", "base", "arm", (0, 0, 0), (0, 0, 0), (0, 0, 1), None, None)
    assert "joint 'j' (revolute) has limits" in refused(tmp_path, urdf_text([bad], ["base", "arm"]))


def test_mimic_of_unknown_joint_is_refused(tmp_path):
    bad = (
        "j",
        "revolute",
        "base",
        "arm",
        (0, 0, 0),
        (0, 0, 0),
        (0, 0, 1),
        (-1, 1),
        ("ghost", 1.0, 0.0),
    )
    assert "mimics 'ghost'" in refused(tmp_path, urdf_text([bad], ["base", "arm"]))


def test_capsule_geometry_is_refused_with_the_cylinder_to_write(tmp_path):
    link = (
        '<link name="arm"><collision><geometry><capsule radius="0.01" length="0.1"/>'
        "</geometry></collision></link>"
    )
    message = refused(tmp_path, urdf_text([J], ["base"], link))
    assert "collision geometry yourdfpy does not read" in message and "cylinder" in message


def test_unreadable_collision_mesh_is_refused(tmp_path):
    link = (
        '<link name="arm"><collision><geometry><mesh filename="absent.stl"/>'
        "</geometry></collision></link>"
    )
    assert "collision mesh 'absent.stl' cannot be read" in refused(
        tmp_path, urdf_text([J], ["base"], link)
    )
