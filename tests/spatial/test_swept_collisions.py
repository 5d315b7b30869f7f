"""Continuous collision checking of spatial motions (``reconfig.spatial.swept_collisions``):
an upper arm that tunnels through a thin plate between two clear steps is caught by the
planner's judgement and by ``reconfig verify``; a motion beside the plate is not; the
sampled distances match a plain NumPy evaluation and the documented sampling bound."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.spatial import arm as spatial_arm
from kernels.spatial import energy as spatial_energy
from reconfig import swept_motion as sm
from reconfig.config import loading
from reconfig.spatial import model as sg
from reconfig.spatial import scene as sp
from reconfig.spatial.placement import initial_state
from reconfig.spatial.robot_model import scene_robots
from reconfig.spatial.swept_collisions import sample_distances, step_distances, swept_violation
from reconfig.verify import format_report, verify_plan
from tests.paths import ROOT
from tests.spatial.test_spatial_verify import make_plan, start_contacts

PILLAR = '[[environment.obstacles]]\nmesh = { path = "meshes/pillar.stl", pose = [0.0, 0.21, 0.0, 1.0, 0.0, 0.0, 0.0] }\n\n'  # noqa: E501
BASE_A = "base = [0.35, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0]"
STRETCHED = "base = [0.4195, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0]"
"""Agent 'a' 7 cm further back: its elbow nearly straight (0.237 rad), so its mirror IK
branch is within 0.5 rad in every joint."""
PLATE = 0.002
"""m: the plate's thickness."""

# Every test builds and judges a spatial plan (minutes of compilation on 2 cores).
pytestmark = pytest.mark.slow


@jax.jit
def _ik(arm, R, p, q0):
    return spatial_arm.inverse_kinematics(arm, R, p, q0, iterations=200, orientation_weight=0.05)


@pytest.fixture(scope="module")
def flip(tmp_path_factory):
    """The spatial-sphere scene without its pillar, agent 'a' stretched; the sphere held
    three steps (every contact fixed) while 'a' switches to its elbow-mirrored IK branch
    between steps 0 and 1, the fingertip pose unchanged. Returns (scene, plan, the upper
    arm's end points (shoulder, elbow) at steps 0 and 1 (2, 2, 3))."""
    text = (ROOT / "examples" / "spatial-sphere.toml").read_text()
    assert PILLAR in text and BASE_A in text
    path = Path(tmp_path_factory.mktemp("flip")) / "scene.toml"
    path.write_text(text.replace(PILLAR, "").replace(BASE_A, STRETCHED))
    scene = loading.load_scene(path)
    _, q0 = initial_state(scene)
    q0 = np.asarray(q0).reshape(len(scene.agents), -1)  # per DH arm
    agent = scene.agents[0]
    arm = spatial_arm.spatial_arm(
        agent.base, agent.dh, agent.joint_limits, agent.tip_radius, agent.link_radius
    )
    R, p = spatial_arm.tip_pose(arm, jnp.asarray(q0[0]))
    # A seed on the other elbow branch of the nearly stretched arm: the shoulder, elbow
    # and wrist pitches negated (whichever branch the placement chose).
    mirrored = q0[0] * np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0])
    q_a, miss, turn = _ik(arm, R, p, jnp.asarray(mirrored))
    assert float(miss) < 1e-10 and float(turn) < 1e-9
    q_a = np.asarray(q_a)
    assert 0.4 < np.max(np.abs(q_a - q0[0])) < scene.planner.max_joint_step
    qs = [q0, *[np.array([q_a, q0[1], q0[2]])] * 2]
    start = np.asarray(scene.object.start)
    points, normals = start_contacts(scene)
    plan = make_plan(scene, [start] * 3, qs, [points] * 3, [normals] * 3, [["fixed"] * 3] * 3)
    upper = np.stack(
        [np.asarray(spatial_arm.frames(arm, jnp.asarray(q)))[1:3, :3, 3] for q in (q0[0], q_a)]
    )
    return scene, plan, upper


def _with(scene, *obstacles):
    environment = dataclasses.replace(scene.environment, obstacles=tuple(obstacles))
    return dataclasses.replace(scene, environment=environment)


def _plate(centre) -> sp.BoxObstacle:
    """A horizontal plate PLATE thick, 2 cm along x, 4 cm along y, at ``centre``."""
    return sp.BoxObstacle(tuple(map(float, centre)), (0.01, 0.02, PLATE / 2), (1.0, 0.0, 0.0, 0.0))


def _steps(plan):
    """Object poses (S, 7) and the robots' joint vectors (S, J): the three DH arms' joints
    in agent order."""
    poses = np.array([s["object_pose"] for s in plan["steps"]])
    q = np.array([np.concatenate([c["q"] for c in s["contacts"]]) for s in plan["steps"]])
    return poses, q


def failing(report) -> set[str]:
    return {c.name for c in report.failures}


# ------------------------------------------------------------------ the tunnelling test


def test_an_upper_arm_tunnelling_through_a_thin_plate_is_rejected(flip):
    scene, plan, upper = flip
    (shoulder, elbow_0), (_, elbow_1) = upper
    line = 0.5 * (elbow_0 + elbow_1)  # the straight arm's elbow at mid-motion
    walled = _with(scene, _plate(shoulder + 0.8 * (line - shoulder)))
    poses, q = _steps(plan)
    segment = sg.segment(walled, poses)
    # Every step is clear: a check at the steps alone passes the plan.
    at_steps = jax.jit(jax.vmap(lambda T, qk: spatial_energy.body_distances(segment, T, qk)))(
        jnp.asarray(poses), jnp.asarray(q)
    )
    assert float(jnp.min(at_steps)) > float(segment.clearance)
    # The judgement rejects it, naming the interval and the bodies.
    reason = swept_violation(segment, q, walled, 1e-6)
    assert reason.startswith("between steps 0 and 1 (at 0.")
    assert "link 2 of agent 'a' and an obstacle are -0.0" in reason
    # The verifier: every step check passes, the swept check fails.
    report = verify_plan(plan, walled)
    assert failing(report) == {"swept collisions"}, format_report(report)
    check = report.check("swept collisions")
    assert "step 0 (to 1)" in check.where
    assert "agent-obstacle: link 2 of agent 'a', obstacle 0" in check.where
    # The axis crosses the plate's middle: link radius + half the plate deep (plus the
    # clearance), seen within half a sample gap (SWEEP_FRACTION / 2 link radii).
    r = scene.agents[0].link_radius
    depth = scene.planner.clearance + r + PLATE / 2
    assert depth - sm.SWEEP_FRACTION / 2 * r - 1e-9 <= check.worst <= depth + 1e-9


def test_a_motion_beside_the_plate_is_accepted(flip):
    scene, plan, upper = flip
    (shoulder, elbow_0), (_, elbow_1) = upper
    line = 0.5 * (elbow_0 + elbow_1)
    # The plate on the far side of the arm at step 0 (the side the motion leaves), its
    # near face 5 mm outside the capsule where the link is farthest out over it.
    centre = shoulder + 0.8 * (line - shoulder)
    away = (elbow_0 - line) / np.linalg.norm(elbow_0 - line)
    s = 0.8 * np.linalg.norm(line - shoulder) + 0.01  # the plate's far end along the arm
    angle = math.atan2(np.linalg.norm(elbow_0 - line), np.linalg.norm(line - shoulder))
    outside = s * math.tan(angle) + scene.agents[0].link_radius / math.cos(angle)
    walled = _with(scene, _plate(centre + (outside + scene.planner.clearance + 0.005
                                           + PLATE / 2) * away))  # fmt: skip
    poses, q = _steps(plan)
    segment = sg.segment(walled, poses)
    assert swept_violation(segment, q, walled, 1e-6) == ""
    report = verify_plan(plan, walled)
    assert report.ok, format_report(report)
    margin = -report.check("swept collisions").worst  # distance minus the clearance
    assert 0.0 < margin < 0.01


# ------------------------------------------------------------------ the sampling


def _numpy_tip_centres(base, dh, q) -> np.ndarray:
    """(T, 3) plain NumPy: the fingertip centre (the last DH frame's origin) at joint
    angles ``q`` (T, L)."""
    w, x, y, z = base[3:]
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])  # fmt: skip
    T = np.tile(np.eye(4), (len(q), 1, 1))
    T[:, :3, :3], T[:, :3, 3] = R, base[:3]
    for (a, alpha, d, offset), angle in zip(dh, q.T, strict=True):
        ct, st = np.cos(angle + offset), np.sin(angle + offset)
        ca, sa = math.cos(alpha), math.sin(alpha)
        A = np.zeros((len(q), 4, 4))
        A[:, 0] = np.stack([ct, -st * ca, st * sa, a * ct], axis=1)
        A[:, 1] = np.stack([st, ct * ca, -ct * sa, a * st], axis=1)
        A[:, 2] = [0.0, sa, ca, d]
        A[:, 3, 3] = 1.0
        T = T @ A
    return T[:, :3, 3]


def test_sampled_distance_matches_numpy_and_the_sampling_bound(flip):
    scene, plan, _ = flip
    poses, q = _steps(plan)
    q = q.copy()
    q[1:] = q[0]
    q[1:, 0] += 0.3  # agent 'a' swings about its base's vertical axis
    agent = scene.agents[0]
    base, dh = np.asarray(agent.base), np.asarray(agent.dh)
    L = len(dh)
    tip_mid = _numpy_tip_centres(base, dh, q[:1, :L] + np.array([[0.15, 0, 0, 0, 0, 0]]))[0]
    radial = (tip_mid - base[:3]) * np.array([1.0, 1.0, 0.0])
    radial /= np.linalg.norm(radial)
    h = 1e-6  # a point obstacle: a tiny ball
    point = tip_mid + (agent.tip_radius + 0.004 + h) * radial  # 4 mm past the tip at mid
    segment = sg.segment(_with(scene, sp.SphereObstacle(tuple(point), h)), poses)
    d = sample_distances(segment, q, scene)
    labels = scene_robots(scene).distance_labels(spatial_energy.object_obstacle_count(segment))
    assert len(labels) == d.distances.shape[1]
    tip = labels.index("the fingertip of agent 'a' and an obstacle")
    first = d.interval == 0
    fraction, ours = d.fraction[first], d.distances[first, tip]
    # The fingertip swings 0.3 rad at 0.51 m from the axis (the DH lengths): its travel
    # per sample is at most SWEEP_FRACTION tip radii.
    assert 0.3 * 0.51 / (len(fraction) + 1) <= sm.SWEEP_FRACTION * agent.tip_radius
    assert not np.any(np.isclose(fraction, 0.5))
    # The same samples in NumPy: the interpolation and the distances agree.
    qa0, qa1 = q[0, :L], q[1, :L]
    tips = _numpy_tip_centres(base, dh, qa0 + fraction[:, None] * (qa1 - qa0))
    np.testing.assert_allclose(
        ours, np.linalg.norm(tips - point, axis=1) - agent.tip_radius - h, atol=1e-10
    )
    # Dense brute force: the sampled minimum is an actual distance along the motion and
    # misses the true one by at most half a sample gap (SWEEP_FRACTION / 2 tip radii).
    t = np.linspace(0.0, 1.0, 100001)
    dense = np.linalg.norm(
        _numpy_tip_centres(base, dh, qa0 + t[:, None] * (qa1 - qa0)) - point, axis=1
    ) - agent.tip_radius - h  # fmt: skip
    assert dense.min() == pytest.approx(0.004, abs=1e-7) and 0.1 < t[np.argmin(dense)] < 0.9
    sampled = float(ours.min())
    assert dense.min() - 1e-10 <= sampled <= dense.min() + sm.SWEEP_FRACTION / 2 * agent.tip_radius
    assert sampled - dense.min() > 1e-6  # the bound is exercised, not trivially met


def test_step_distances_are_the_body_distances_at_each_step(flip):
    """The judgement's per-step distances (``step_distances``, through the swept check's
    executable) equal ``body_distances`` evaluated at each step's own pose and joints, the
    last step included (fraction 1 of the last interval)."""
    scene, plan, _ = flip
    poses, q = _steps(plan)
    q = q.copy()
    q[:, 0] += np.linspace(0.0, 0.2, len(q))  # a different configuration at every step
    segment = sg.segment(scene, poses)
    ours = step_distances(segment, q)
    direct = jax.vmap(lambda T, qk: spatial_energy.body_distances(segment, T, qk))(
        segment.poses, jnp.asarray(q)
    )
    assert ours.shape == direct.shape and len(ours) == len(q)
    np.testing.assert_allclose(ours, np.asarray(direct), rtol=0, atol=1e-12)
    assert np.ptp(ours, axis=0).max() > 1e-4  # the steps differ: a wrong step would show
