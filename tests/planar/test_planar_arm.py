"""Tests for kernels.planar.arm against plain NumPy references (float64)."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from kernels.planar import arm as pa  # noqa: E402

fk = jax.jit(pa.forward_kinematics)
tip = jax.jit(pa.tip_pose)
jac = jax.jit(pa.jacobian)
ik_3r = jax.jit(pa.inverse_kinematics_3r)
ik_numeric = jax.jit(pa.inverse_kinematics_numeric)
ik = jax.jit(pa.inverse_kinematics)
torques = jax.jit(pa.joint_torques)
segments = jax.jit(pa.link_segments)
excess = jax.jit(pa.joint_limit_excess)
margin = jax.jit(pa.joint_limit_margin)
wrap = jax.jit(pa.wrap_angle)
reach = jax.jit(pa.reach_bounds)
tips_of_batch = jax.jit(jax.vmap(pa.tip_pose, in_axes=(None, 0)))

FAST = settings(max_examples=25, deadline=None)


# --------------------------------------------------------------------------- references


def numpy_joints(base, links, q):
    """(L+1, 2) joint positions and the last link's world angle, by an explicit loop."""
    x, y, angle = float(base[0]), float(base[1]), float(base[2])
    joints = [(x, y)]
    for length, qi in zip(links, q, strict=True):
        angle += qi
        x += length * np.cos(angle)
        y += length * np.sin(angle)
        joints.append((x, y))
    return np.array(joints), angle


def numpy_point_jacobian(base, links, q, point):
    """(2, L) positional Jacobian of a world point on the last link, column by column."""
    joints, _ = numpy_joints(base, links, q)
    columns = []
    for j in range(len(links)):
        r = np.asarray(point) - joints[j]
        columns.append([-r[1], r[0]])  # z x r for a unit rotation about joint j
    return np.array(columns).T


def rng_from(seed):
    return np.random.default_rng(seed)


# --------------------------------------------------------------------------- problem builders


def random_arm(rng, num_links, limit=2.8):
    """An arm with random base and links in [0.3, 1.2] m, symmetric limits +-``limit`` rad."""
    base = [rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)]
    links = rng.uniform(0.3, 1.2, num_links)
    limits = np.tile([-limit, limit], (num_links, 1))
    return pa.planar_arm(base, links, limits, 0.05, 0.03)


def well_conditioned_q(rng, num_links, limit=2.5):
    """Joint angles in limits, joints after the first kept away from 0 and pi (no folding)."""
    q = rng.uniform(-limit, limit, num_links)
    if num_links > 1:
        magnitude = rng.uniform(0.3, 2.5, num_links - 1)
        q[1:] = np.sign(rng.uniform(-1, 1, num_links - 1)) * magnitude
    return q


seeds = st.integers(0, 2**32 - 1)


# --------------------------------------------------------------------------- forward kinematics


@FAST
@given(seed=seeds, num_links=st.integers(1, 5))
def test_forward_kinematics_matches_numpy_loop(seed, num_links):
    rng = rng_from(seed)
    arm = random_arm(rng, num_links)
    q = rng.uniform(-4, 4, num_links)
    joints, pose = fk(arm, jnp.asarray(q))
    joints_ref, angle_ref = numpy_joints(np.asarray(arm.base), np.asarray(arm.links), q)
    assert joints.shape == (num_links + 1, 2)
    np.testing.assert_allclose(joints, joints_ref, atol=1e-12)
    np.testing.assert_allclose(pose[:2], joints_ref[-1], atol=1e-12)
    np.testing.assert_allclose(pose[2], angle_ref, atol=1e-12)
    np.testing.assert_allclose(tip(arm, jnp.asarray(q)), pose, atol=0)


@FAST
@given(seed=seeds, num_links=st.integers(1, 5))
def test_link_segments_chain_the_joints(seed, num_links):
    rng = rng_from(seed)
    arm = random_arm(rng, num_links)
    q = rng.uniform(-3, 3, num_links)
    segs = np.asarray(segments(arm, jnp.asarray(q)))
    joints_ref, _ = numpy_joints(np.asarray(arm.base), np.asarray(arm.links), q)
    assert segs.shape == (num_links, 2, 2)
    np.testing.assert_allclose(segs[:, 0], joints_ref[:-1], atol=1e-12)
    np.testing.assert_allclose(segs[:, 1], joints_ref[1:], atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1), np.asarray(arm.links), atol=1e-12
    )


def test_forward_kinematics_under_vmap_matches_single_calls():
    rng = rng_from(0)
    arm = random_arm(rng, 4)
    qs = jnp.asarray(rng.uniform(-3, 3, (16, 4)))
    joints_batch, poses = jax.jit(jax.vmap(pa.forward_kinematics, in_axes=(None, 0)))(arm, qs)
    assert joints_batch.shape == (16, 5, 2) and poses.shape == (16, 3)
    for k in range(16):
        joints_ref, angle_ref = numpy_joints(np.asarray(arm.base), np.asarray(arm.links), qs[k])
        np.testing.assert_allclose(joints_batch[k], joints_ref, atol=1e-12)
        np.testing.assert_allclose(poses[k, 2], angle_ref, atol=1e-12)


def test_vmap_over_a_stack_of_arms():
    rng = rng_from(1)
    arms = [random_arm(rng, 3) for _ in range(5)]
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *arms)
    qs = jnp.asarray(rng.uniform(-2, 2, (5, 3)))
    poses = jax.jit(jax.vmap(pa.tip_pose))(stacked, qs)
    for k, arm in enumerate(arms):
        joints_ref, angle_ref = numpy_joints(np.asarray(arm.base), np.asarray(arm.links), qs[k])
        np.testing.assert_allclose(poses[k], [*joints_ref[-1], angle_ref], atol=1e-12)


# --------------------------------------------------------------------------- Jacobian


@FAST
@given(seed=seeds, num_links=st.integers(1, 5))
def test_jacobian_matches_central_differences(seed, num_links):
    rng = rng_from(seed)
    arm = random_arm(rng, num_links)
    q = rng.uniform(-3, 3, num_links)
    h = 1e-6
    numeric = np.empty((3, num_links))
    for j in range(num_links):
        step = np.zeros(num_links)
        step[j] = h
        plus = np.asarray(tip(arm, jnp.asarray(q + step)))
        minus = np.asarray(tip(arm, jnp.asarray(q - step)))
        numeric[:, j] = (plus - minus) / (2 * h)
    J = np.asarray(jac(arm, jnp.asarray(q)))
    assert J.shape == (3, num_links)
    np.testing.assert_allclose(J, numeric, atol=1e-7)


def test_jacobian_under_vmap_matches_numpy_jacobian():
    rng = rng_from(2)
    arm = random_arm(rng, 5)
    qs = rng.uniform(-3, 3, (8, 5))
    Js = jax.jit(jax.vmap(pa.jacobian, in_axes=(None, 0)))(arm, jnp.asarray(qs))
    for k in range(8):
        joints_ref, _ = numpy_joints(np.asarray(arm.base), np.asarray(arm.links), qs[k])
        J_ref = numpy_point_jacobian(arm.base, arm.links, qs[k], joints_ref[-1])
        np.testing.assert_allclose(Js[k, :2], J_ref, atol=1e-12)
        np.testing.assert_allclose(Js[k, 2], np.ones(5), atol=0)


# --------------------------------------------------------------------------- closed-form 3R IK


@FAST
@given(seed=seeds)
def test_ik_3r_recovers_the_joint_angles_that_made_the_target(seed):
    rng = rng_from(seed)
    # The first joint's limits are wider than pi, so the wrapping to q_reference is exercised.
    arm = random_arm(rng, 3)._replace(
        joint_limits=jnp.asarray([[-4.0, 4.0], [-2.8, 2.8], [-4.0, 4.0]])
    )
    q = well_conditioned_q(rng, 3)
    q[0] = rng.uniform(-4.0, 4.0)
    q[2] = rng.uniform(-4.0, 4.0)
    target = tip(arm, jnp.asarray(q))
    q_reference = q + rng.uniform(-0.02, 0.02, 3)
    q_solved, residual = ik_3r(arm, target, jnp.asarray(q_reference))
    assert float(residual) < 1e-9
    joints_ref, angle_ref = numpy_joints(np.asarray(arm.base), np.asarray(arm.links), q_solved)
    np.testing.assert_allclose(joints_ref[-1], np.asarray(target[:2]), atol=1e-9)
    assert abs(float(wrap(angle_ref - target[2]))) < 1e-9
    np.testing.assert_allclose(q_solved, q, atol=1e-7)


def test_ik_3r_picks_the_other_elbow_branch_when_the_reference_is_there():
    rng = rng_from(3)
    arm = random_arm(rng, 3)
    q = np.array([0.4, 1.1, -0.7])
    target = tip(arm, jnp.asarray(q))
    q_up, _ = ik_3r(arm, target, jnp.asarray(q))
    q_down, residual = ik_3r(arm, target, jnp.asarray(q * np.array([1.0, -1.0, 1.0])))
    np.testing.assert_allclose(q_up, q, atol=1e-9)
    assert float(q_down[1]) < 0 and float(residual) < 1e-9
    np.testing.assert_allclose(tip(arm, q_down)[:2], target[:2], atol=1e-9)


def test_ik_3r_is_continuous_along_a_smooth_path_across_pi():
    arm = pa.planar_arm(
        [0.3, -0.2, 0.5], [1.0, 0.8, 0.3], [[-4.0, 4.0], [-3.0, 3.0], [-4.0, 4.0]], 0.05, 0.03
    )
    t = np.linspace(0.0, 1.0, 120)
    # Joint path whose first joint crosses pi and whose elbow swings widely, but not through 0.
    q_path = np.stack([2.6 + 1.0 * t, 0.4 + 2.0 * np.sin(np.pi * t), -1.0 + 4.5 * t], axis=1)
    targets = tips_of_batch(arm, jnp.asarray(q_path))
    max_path_step = np.max(np.abs(np.diff(q_path, axis=0)))

    def track(q_previous, target):
        q_next, residual = pa.inverse_kinematics(arm, target, q_previous)
        return q_next, (q_next, residual)

    # Each step's reference is the previous step's solution.
    track_path = jax.jit(lambda q_start, path: jax.lax.scan(track, q_start, path))
    _, (solutions, residuals) = track_path(jnp.asarray(q_path[0]), targets)
    assert float(jnp.max(residuals)) < 1e-9
    solutions = np.asarray(solutions)
    assert np.max(np.abs(np.diff(solutions, axis=0))) <= 1.5 * max_path_step
    np.testing.assert_allclose(solutions, q_path, atol=1e-7)


def test_ik_3r_under_vmap_over_targets():
    rng = rng_from(4)
    arm = random_arm(rng, 3)
    qs = np.array([well_conditioned_q(rng, 3) for _ in range(12)])
    targets = tips_of_batch(arm, jnp.asarray(qs))
    batched = jax.jit(jax.vmap(pa.inverse_kinematics_3r, in_axes=(None, 0, 0)))
    q_solved, residuals = batched(arm, targets, jnp.asarray(qs + 0.01))
    assert q_solved.shape == (12, 3) and residuals.shape == (12,)
    np.testing.assert_allclose(q_solved, qs, atol=1e-7)
    assert float(jnp.max(residuals)) < 1e-9


@FAST
@given(
    seed=seeds,
    excess_distance=st.floats(0.01, 2.0),
)
def test_ik_3r_out_of_reach_reports_the_distance_out_of_reach(seed, excess_distance):
    rng = rng_from(seed)
    arm = random_arm(rng, 3)
    l1, l2, l3 = (float(v) for v in arm.links)
    phi = rng.uniform(-np.pi, np.pi)
    direction = rng.uniform(-np.pi, np.pi)
    wrist_distance = l1 + l2 + excess_distance
    wrist = np.asarray(arm.base[:2]) + wrist_distance * np.array(
        [np.cos(direction), np.sin(direction)]
    )
    target = np.array([*(wrist + l3 * np.array([np.cos(phi), np.sin(phi)])), phi])
    q, residual = ik_3r(arm, jnp.asarray(target), jnp.zeros(3))
    np.testing.assert_allclose(float(residual), excess_distance, atol=1e-9)
    # The arm points straight at the wrist and still meets the orientation.
    assert abs(float(q[1])) < 1e-6
    assert abs(float(wrap(tip(arm, q)[2] - phi))) < 1e-9


@pytest.mark.parametrize(("l1", "l2"), [(1.0, 0.4), (0.4, 1.0)])
def test_ik_3r_too_close_reports_the_distance_inside_the_inner_reach(l1, l2):
    limits = np.tile([-3.0, 3.0], (3, 1))
    arm = pa.planar_arm([1.0, 2.0, 0.3], [l1, l2, 0.2], limits, 0.05, 0.03)
    phi = 0.9
    wrist = np.array([1.0, 2.0]) + 0.2 * np.array([np.cos(-1.0), np.sin(-1.0)])
    target = np.array([*(wrist + 0.2 * np.array([np.cos(phi), np.sin(phi)])), phi])
    q, residual = ik_3r(arm, jnp.asarray(target), jnp.zeros(3))
    np.testing.assert_allclose(float(residual), abs(l1 - l2) - 0.2, atol=1e-9)
    assert abs(abs(float(q[1])) - np.pi) < 1e-6  # folded back as far as it goes


def test_ik_3r_rejects_other_link_counts():
    arm = random_arm(rng_from(5), 4)
    with pytest.raises(ValueError, match="3 links"):
        pa.inverse_kinematics_3r(arm, jnp.zeros(3), jnp.zeros(4))


# --------------------------------------------------------------------------- numeric IK


@FAST
@given(seed=seeds, num_links=st.sampled_from([2, 4, 5]))
def test_numeric_ik_reaches_reachable_targets_from_a_nearby_start(seed, num_links):
    rng = rng_from(seed)
    arm = random_arm(rng, num_links)
    q = well_conditioned_q(rng, num_links)
    target = tip(arm, jnp.asarray(q))
    q_init = q + rng.uniform(-0.1, 0.1, num_links)
    q_solved, residual = ik_numeric(arm, target, jnp.asarray(q_init))
    assert float(residual) < 1e-6
    joints_ref, angle_ref = numpy_joints(np.asarray(arm.base), np.asarray(arm.links), q_solved)
    np.testing.assert_allclose(joints_ref[-1], np.asarray(target[:2]), atol=1e-6)
    if num_links >= 3:
        assert abs(float(wrap(angle_ref - target[2]))) < 1e-6
    assert float(jnp.max(excess(arm, q_solved))) == 0.0


def test_numeric_ik_keeps_joints_within_limits():
    arm = pa.planar_arm([0.0, 0.0, 0.0], [1.0, 1.0], [[-0.5, 0.5], [0.2, 1.0]], 0.05, 0.03)
    target = jnp.asarray([-1.5, 0.5, 0.0])  # needs the first joint far past its limit
    q, residual = ik_numeric(arm, target, jnp.zeros(2))
    assert float(jnp.max(excess(arm, q))) == 0.0
    assert float(residual) > 0.1


def test_numeric_ik_under_vmap_and_dispatch():
    rng = rng_from(6)
    arm = random_arm(rng, 4)
    qs = np.array([well_conditioned_q(rng, 4) for _ in range(10)])
    targets = tips_of_batch(arm, jnp.asarray(qs))
    batched = jax.jit(jax.vmap(pa.inverse_kinematics, in_axes=(None, 0, 0)))
    q_solved, residuals = batched(arm, targets, jnp.asarray(qs + 0.05))
    assert q_solved.shape == (10, 4)
    assert float(jnp.max(residuals)) < 1e-6
    reached = tips_of_batch(arm, q_solved)
    np.testing.assert_allclose(reached[:, :2], targets[:, :2], atol=1e-6)


def test_dispatch_uses_the_closed_form_for_three_links():
    rng = rng_from(7)
    arm = random_arm(rng, 3)
    q = well_conditioned_q(rng, 3)
    target = tip(arm, jnp.asarray(q))
    # Far from the solution: the closed form still finds it exactly, a local solver would not.
    q_solved, residual = ik(arm, target, jnp.asarray(q + np.array([2.0, 0.0, -2.0])))
    assert float(residual) < 1e-9


# --------------------------------------------------------------------------- limits, reach


def test_joint_limit_excess_and_margin_hand_built():
    arm = pa.planar_arm(
        [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [[-1.0, 1.0], [0.0, 2.0], [-3.0, -1.0]], 0.05, 0.03
    )
    q = jnp.asarray([0.25, 2.5, -3.5])
    np.testing.assert_allclose(excess(arm, q), [0.0, 0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(margin(arm, q), [0.75, -0.5, -0.5], atol=1e-15)
    q_edge = jnp.asarray([1.0, 0.0, -2.0])
    np.testing.assert_allclose(excess(arm, q_edge), [0.0, 0.0, 0.0], atol=0)
    np.testing.assert_allclose(margin(arm, q_edge), [0.0, 0.0, 1.0], atol=1e-15)
    batch = jnp.stack([q, q_edge])
    np.testing.assert_allclose(
        jax.vmap(pa.joint_limit_excess, in_axes=(None, 0))(arm, batch)[0], [0.0, 0.5, 0.5]
    )


@pytest.mark.parametrize(
    ("links", "r_min", "r_max"),
    [
        ([0.7], 0.7, 0.7),
        ([1.0, 0.5], 0.5, 1.5),
        ([1.0, 1.0, 1.0], 0.0, 3.0),
        ([3.0, 1.0, 1.0], 1.0, 5.0),
    ],
)
def test_reach_bounds_hand_built(links, r_min, r_max):
    limits = np.tile([-np.pi, np.pi], (len(links), 1))
    arm = pa.planar_arm([0.5, -1.0, 2.0], links, limits, 0.05, 0.03)
    low, high = reach(arm)
    np.testing.assert_allclose([low, high], [r_min, r_max], atol=1e-15)


@FAST
@given(seed=seeds, num_links=st.integers(1, 5))
def test_reach_bounds_contain_sampled_tips_and_are_attained(seed, num_links):
    rng = rng_from(seed)
    arm = random_arm(rng, num_links)
    base, links = np.asarray(arm.base), np.asarray(arm.links)
    r_min, r_max = (float(v) for v in reach(arm))
    qs = rng.uniform(-np.pi, np.pi, (64, num_links))
    tips = tips_of_batch(arm, jnp.asarray(qs))
    distances = np.linalg.norm(np.asarray(tips[:, :2]) - base[:2], axis=1)
    assert np.all(distances <= r_max + 1e-12) and np.all(distances >= r_min - 1e-12)
    # Straight arm attains r_max; folding every other link back on the longest attains r_min
    # when it is positive.
    straight, _ = numpy_joints(base, links, np.zeros(num_links))
    np.testing.assert_allclose(np.linalg.norm(straight[-1] - base[:2]), r_max, atol=1e-12)
    if r_min > 0:
        longest = int(np.argmax(links))
        q_fold = np.zeros(num_links)
        q_fold[longest] = np.pi if longest > 0 else 0.0
        if longest + 1 < num_links:
            q_fold[longest + 1] = np.pi
        folded, _ = numpy_joints(base, links, q_fold)
        np.testing.assert_allclose(np.linalg.norm(folded[-1] - base[:2]), r_min, atol=1e-12)


# --------------------------------------------------------------------------- torques


@FAST
@given(seed=seeds, num_links=st.integers(1, 5))
def test_joint_torques_satisfy_virtual_work(seed, num_links):
    rng = rng_from(seed)
    arm = random_arm(rng, num_links)
    base, links = np.asarray(arm.base), np.asarray(arm.links)
    q = rng.uniform(-3, 3, num_links)
    force = rng.uniform(-5, 5, 2)
    joints, last_angle = numpy_joints(base, links, q)
    # A point on the fingertip disc, carried rigidly by the last link.
    offset_angle = rng.uniform(-np.pi, np.pi)
    point = joints[-1] + float(arm.tip_radius) * np.array(
        [np.cos(offset_angle), np.sin(offset_angle)]
    )
    c, s = np.cos(last_angle), np.sin(last_angle)
    point_in_last_link = np.array([[c, s], [-s, c]]) @ (point - joints[-2])

    def material_point(q_moved):
        joints_moved, angle = numpy_joints(base, links, q_moved)
        cm, sm = np.cos(angle), np.sin(angle)
        return joints_moved[-2] + np.array([[cm, -sm], [sm, cm]]) @ point_in_last_link

    tau = np.asarray(torques(arm, jnp.asarray(q), jnp.asarray(force), jnp.asarray(point)))
    h = 1e-6
    for j in range(num_links):
        step = np.zeros(num_links)
        step[j] = h
        virtual_work = force @ (material_point(q + step) - material_point(q - step)) / (2 * h)
        np.testing.assert_allclose(tau[j], virtual_work, atol=1e-7)
    J_p = numpy_point_jacobian(base, links, q, point)
    np.testing.assert_allclose(tau, J_p.T @ force, atol=1e-12)


def test_joint_torques_under_vmap_sign_convention():
    # One link along +x, force +y at the tip: counter-clockwise, positive torque l * f.
    arm = pa.planar_arm([0.0, 0.0, 0.0], [2.0], [[-3.0, 3.0]], 0.05, 0.03)
    forces = jnp.asarray([[0.0, 1.0], [0.0, -3.0], [1.0, 0.0]])
    point = jnp.asarray([2.0, 0.0])
    tau = jax.jit(jax.vmap(pa.joint_torques, in_axes=(None, None, 0, None)))(
        arm, jnp.zeros(1), forces, point
    )
    np.testing.assert_allclose(tau[:, 0], [2.0, -6.0, 0.0], atol=1e-15)


# --------------------------------------------------------------------------- angles, dtypes


def test_wrap_angle_range_and_identity():
    angles = np.array([0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 7.0, -7.0, 2 * np.pi, 1e-18])
    wrapped = np.asarray(wrap(jnp.asarray(angles)))
    assert np.all(wrapped > -np.pi) and np.all(wrapped <= np.pi)
    np.testing.assert_allclose(wrapped[[1, 2, 3, 4]], np.pi, atol=1e-12)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)
    np.testing.assert_allclose(wrapped[[5, 6]], [7.0 - 2 * np.pi, -7.0 + 2 * np.pi], atol=1e-12)


def test_float32_inputs_stay_float32():
    arm = pa.planar_arm(
        [0.1, 0.2, 0.3],
        [1.0, 0.8, 0.3],
        np.tile([-3.0, 3.0], (3, 1)),
        0.05,
        0.03,
        dtype=jnp.float32,
    )
    q = jnp.asarray([0.4, 1.1, -0.7], dtype=jnp.float32)
    target = jax.jit(pa.tip_pose)(arm, q)
    outputs = [
        *jax.jit(pa.forward_kinematics)(arm, q),
        jax.jit(pa.jacobian)(arm, q),
        jax.jit(pa.link_segments)(arm, q),
        jax.jit(pa.joint_limit_excess)(arm, q),
        jax.jit(pa.joint_limit_margin)(arm, q),
        *jax.jit(pa.reach_bounds)(arm),
        jax.jit(pa.joint_torques)(arm, q, target[:2], target[:2]),
        *jax.jit(pa.inverse_kinematics_3r)(arm, target, q),
        *jax.jit(pa.inverse_kinematics_numeric)(arm, target, q),
        jax.jit(pa.wrap_angle)(q),
    ]
    assert all(out.dtype == jnp.float32 for out in outputs), [out.dtype for out in outputs]
    q_solved, residual = jax.jit(pa.inverse_kinematics_3r)(arm, target, q)
    assert float(residual) < 1e-5
    np.testing.assert_allclose(q_solved, q, atol=1e-4)


def test_clearance_segments_drop_the_part_inside_the_fingertip():
    arm = pa.planar_arm([0.1, 0.2, 0.3], [0.15, 0.12, 0.04], [[-3, 3]] * 3, 0.012, 0.008)
    q = jnp.asarray([0.3, -0.5, 0.9])
    full = np.asarray(pa.link_segments(arm, q))
    clear = np.asarray(pa.clearance_segments(arm, q))
    np.testing.assert_allclose(clear[:-1], full[:-1])
    np.testing.assert_allclose(clear[-1, 0], full[-1, 0])
    # The last axis now ends on the fingertip circle, along the last link.
    end_to_centre = full[-1, 1] - clear[-1, 1]
    assert np.linalg.norm(end_to_centre) == pytest.approx(0.012)
    link = full[-1, 1] - full[-1, 0]
    assert abs(link[0] * end_to_centre[1] - link[1] * end_to_centre[0]) < 1e-12
