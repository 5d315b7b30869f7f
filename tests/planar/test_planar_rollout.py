"""The planar rollout against closed forms and brute-force distances."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.lie import se2
from kernels.modes import ROLL
from kernels.planar import collision as planar_collision
from kernels.planar import rollout as planar_rollout
from reconfig.config.loading import load_scene, parse_scene
from reconfig.errors import ReconfigError
from reconfig.planar import model as geometry
from reconfig.planar.placement import initial_state, place_agents
from tests.paths import ROOT
from tests.scenes import ellipse_scene

EXAMPLES = ROOT / "examples"
rollout = jax.jit(planar_rollout.rollout)


def start_of(scene):
    placements = place_agents(scene)
    contacts, q = initial_state(scene, placements)
    return geometry.object_shape(scene.object.shape), contacts, q, placements


def test_interpolate_is_a_constant_screw():
    start, end = jnp.asarray([0.1, 0.2, 0.3]), jnp.asarray([0.15, 0.18, 1.1])
    np.testing.assert_allclose(se2.interpolate(start, end, 0.0), start, atol=1e-15)
    np.testing.assert_allclose(se2.interpolate(start, end, 1.0), end, atol=1e-15)
    # The pole: the object point whose world position is the same at start and end
    # (solved here by least squares), stays put at every fraction.
    R0, R1 = np.asarray(se2.rotation(start[2])), np.asarray(se2.rotation(end[2]))
    p_local = np.linalg.solve(R0 - R1, np.asarray(end[:2] - start[:2]))
    pole = np.asarray(start[:2]) + R0 @ p_local
    for f in np.linspace(0, 1, 7):
        T = se2.interpolate(start, end, f)
        np.testing.assert_allclose(se2.transform_point(T, p_local), pole, atol=1e-14)
        assert float(T[2]) == pytest.approx(0.3 + f * 0.8)
    translation = se2.interpolate(start, start.at[:2].add(0.1), 0.25)
    np.testing.assert_allclose(translation, [0.125, 0.225, 0.3], atol=1e-15)


def test_rolling_on_a_disc_matches_the_closed_form():
    scene = load_scene(EXAMPLES / "disc-vertical.toml")
    shape, contacts, q0, _ = start_of(scene)
    R, r = scene.object.shape.radius, scene.agents[0].tip_radius
    start = np.asarray(scene.object.start)
    end = start + np.array([0.01, 0.005, 0.2])
    K, ds = 8, 0.0015
    n = len(scene.agents)
    X = jnp.full((n, K), ds)
    modes = jnp.full((n, K), ROLL)
    out = rollout(geometry.segment(scene, start, end), contacts, q0, X, modes)
    k = np.arange(K + 1)[:, None]
    u = np.asarray(contacts.u)[None] + k * ds / R
    phi = np.asarray(contacts.phi_rel)[None] + k * ds * (1 / R + 1 / r)
    np.testing.assert_allclose(out.contacts.u, u, atol=1e-12)
    np.testing.assert_allclose(out.contacts.phi_rel, phi, atol=1e-12)
    poses = np.asarray(out.poses)
    for step in range(K + 1):
        T = poses[step]
        angle = T[2] + u[step]
        centre = T[:2][None] + (R + r) * np.stack([np.cos(angle), np.sin(angle)], 1)
        np.testing.assert_allclose(out.tip_poses[step, :, :2], centre, atol=1e-12)
        np.testing.assert_allclose(out.tip_poses[step, :, 2], T[2] + phi[step], atol=1e-12)
        # Forward kinematics of the solved joints reaches those fingertip poses.
        for i, agent in enumerate(scene.agents):
            _, tip = geometry.forward_kinematics(geometry.arm_model(agent), out.q[step, i])
            np.testing.assert_allclose(tip[:2], centre[i], atol=1e-9)
            assert np.angle(np.exp(1j * (tip[2] - T[2] - phi[step, i]))) == pytest.approx(
                0, abs=1e-9
            )
    assert float(jnp.max(out.reach_error)) < 1e-9
    # The joints move continuously along the segment: each step turns a fingertip by
    # about 0.18 rad; an elbow-branch flip would move a joint by several radians.
    assert float(jnp.max(jnp.abs(jnp.diff(out.q, axis=0)))) < 0.5


def test_fixed_contacts_move_rigidly_with_the_object():
    scene = parse_scene(ellipse_scene())
    shape, contacts, q0, _ = start_of(scene)
    start = np.asarray(scene.object.start)
    end = start + np.array([0.01, 0.0, 0.1])
    X = jnp.full((3, 5), 0.01)  # ignored by fixed contacts
    out = rollout(geometry.segment(scene, start, end), contacts, q0, X, jnp.zeros((3, 5), int))
    np.testing.assert_allclose(out.contacts.u, np.broadcast_to(contacts.u, (6, 3)), atol=0)
    relative = out.tip_poses[:, :, 2] - out.poses[:, 2:3]
    np.testing.assert_allclose(relative, np.broadcast_to(relative[0], relative.shape), atol=1e-12)
    # The fingertip centres are fixed points of the object frame.
    for step in range(6):
        T = np.asarray(out.poses[step])
        local = np.asarray(se2.rotation(-T[2])) @ (np.asarray(out.tip_poses[step, :, :2]) - T[:2]).T
        local0 = (
            np.asarray(se2.rotation(-start[2]))
            @ (np.asarray(out.tip_poses[0, :, :2]) - start[:2]).T
        )
        np.testing.assert_allclose(local, local0, atol=1e-12)


def capsule_samples(a, b, radius, n=400):
    """Points densely covering a capsule's boundary."""
    t = np.linspace(0, 1, n)[:, None]
    axis = a + t * (b - a)
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = radius * np.stack([np.cos(angles), np.sin(angles)], 1)
    return (axis[:, None, :] + ring[None]).reshape(-1, 2)


@pytest.mark.slow  # dense brute-force sampling
def test_clearances_match_brute_force_sampling():
    data = ellipse_scene()
    data["environment"]["obstacles"] = [
        {"polygon": [[-0.035, 0.20], [0.015, 0.20], [0.015, 0.235], [-0.035, 0.235]]},
        {"polygon": [[0.15, 0.40], [0.2, 0.40], [0.17, 0.45]]},  # padded to 4 vertices
    ]
    scene = parse_scene(data)
    shape, contacts, q0, placements = start_of(scene)
    start = np.asarray(scene.object.start)
    out = rollout(
        geometry.segment(scene, start, start),
        contacts,
        q0,
        jnp.zeros((3, 1)),
        jnp.zeros((3, 1), int),
    )

    # Agents pairwise: least distance between densely sampled link capsules.
    def bodies(i):
        joints, agent = placements[i].joints, scene.agents[i]
        caps = [
            capsule_samples(joints[j], joints[j + 1], agent.link_radius)
            for j in range(len(joints) - 1)
        ]
        caps.append(capsule_samples(joints[-1], joints[-1], agent.tip_radius, n=2))
        return np.concatenate(caps)

    from scipy.spatial import cKDTree

    for i in range(3):
        for j in range(i + 1, 3):
            brute = cKDTree(bodies(j)).query(bodies(i))[0].min()
            assert float(out.agent_clearance[0, i, j]) == pytest.approx(brute, abs=2e-4)
            assert float(out.agent_clearance[0, j, i]) == float(out.agent_clearance[0, i, j])
    assert np.all(np.isinf(np.diagonal(out.agent_clearance[0])))
    # Object to obstacles: sampled ellipse boundary to sampled polygon edges.
    t = np.linspace(0, 2 * np.pi, 4000)
    ellipse = np.stack([0.06 * np.cos(t), 0.30 + 0.04 * np.sin(t)], 1)
    edges = []
    for o in data["environment"]["obstacles"]:
        v = np.asarray(o["polygon"])
        for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
            edges.append(a + np.linspace(0, 1, 2000)[:, None] * (b - a))
    brute = cKDTree(np.concatenate(edges)).query(ellipse)[0].min()
    assert float(out.object_obstacle_clearance[0]) == pytest.approx(brute, abs=1e-4)
    assert np.all(np.asarray(out.object_clearance) > 0)
    assert np.all(np.isfinite(np.asarray(out.obstacle_clearance)))


def test_chains_batch_under_vmap_and_float32_agrees():
    scene = load_scene(EXAMPLES / "three-arms-ellipse.toml")
    shape, contacts, q0, _ = start_of(scene)
    start = np.asarray(scene.object.start)
    end = start + np.array([0.005, 0.0, 0.1])
    segment = geometry.segment(scene, start, end)
    rng = np.random.default_rng(0)
    X = jnp.asarray(rng.normal(0, 0.002, (16, 3, 6)))
    modes = jnp.asarray(rng.integers(0, 3, (16, 3, 6)))
    batched = jax.jit(jax.vmap(planar_rollout.rollout, in_axes=(None, None, None, 0, 0)))
    out = batched(segment, contacts, q0, X, modes)
    assert out.q.shape == (16, 7, 3, 3)
    one = rollout(segment, contacts, q0, X[5], modes[5])
    np.testing.assert_allclose(out.q[5], one.q, atol=1e-12)
    f32 = jax.tree_util.tree_map(
        lambda x: x.astype(jnp.float32) if jnp.issubdtype(x.dtype, jnp.floating) else x,
        (segment, contacts, q0, X[5]),
    )
    low = rollout(*f32, modes[5])
    assert low.q.dtype == jnp.float32
    np.testing.assert_allclose(low.q, one.q, atol=2e-3)
    np.testing.assert_allclose(low.object_clearance, one.object_clearance, atol=1e-4)


def test_mixed_link_counts_are_a_clear_error():
    data = ellipse_scene()
    data["agents"][0]["links"] = [0.15, 0.12]
    data["agents"][0]["joint_limits"] = [[-2.8, 2.8]] * 2
    scene = parse_scene(data)
    with pytest.raises(ReconfigError, match="different numbers of links"):
        geometry.segment(scene, scene.object.start, scene.object.goal)


def test_padded_obstacles_keep_overlaps_finite():
    """Obstacles with fewer vertices than the most are padded; an overlap with a padded
    one must read as a negative clearance, never NaN (which compares as no collision)."""
    from tests.scenes import disc_scene

    data = disc_scene()
    data["environment"]["obstacles"] = [
        {"polygon": [[0.5, 0.5], [0.6, 0.5], [0.6, 0.6], [0.5, 0.6]]},
        {"polygon": [[-0.01, 0.29], [0.01, 0.29], [0.0, 0.31]]},  # inside the disc
    ]
    scene = parse_scene(data)
    seg = geometry.segment(scene, scene.object.start, scene.object.start)
    assert seg.obstacles.shape == (2, 4, 2)
    padded = np.asarray(seg.obstacles[1])
    assert np.all(np.linalg.norm(np.diff(padded, axis=0, append=padded[:1]), axis=1) > 1e-6)
    distance = geometry.evaluate(
        planar_collision.shape_polygon_distance,
        seg.shape,
        jnp.asarray(scene.object.start),
        seg.obstacles[1],
    )
    assert np.isfinite(float(distance)) and float(distance) < -0.01
