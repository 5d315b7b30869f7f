"""Continuous collision checking of planar motions (``reconfig.planar.swept_collisions``):
a link that tunnels through a thin wall between two clear steps is caught by the
planner's judgement and by ``reconfig verify``; a motion beside the wall is not; the
sampled clearances match a plain NumPy evaluation and the documented sampling bound."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.planar import rollout as planar_rollout
from reconfig import swept_motion as sm
from reconfig.config.loading import load_scene
from reconfig.planar import model as geometry
from reconfig.planar.scene import PolygonObstacle
from reconfig.planar.swept_collisions import sample_clearances, swept_violation
from reconfig.verify import format_report, verify_plan
from tests.plan_fixtures import static_plan
from tests.scenes import LINKS, arm, ellipse_scene

ELBOW = 0.24
"""rad: the top arm's elbow angle; its mirror branch is 2 ELBOW away in joint 2 (< 0.5)."""
WALL = 0.002
"""m: the wall's thickness."""


def _top_distance() -> float:
    """m: base-to-object-centre distance that leaves the top arm's elbow at ELBOW (the
    fingertip on the ellipse's top, b = 0.04, pointing at the base)."""
    l1, l2, l3 = LINKS
    wrist = math.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * math.cos(ELBOW))
    return 0.04 + 0.012 + l3 + wrist


def _mirrored(arm_model, q) -> np.ndarray:
    """The other IK branch of a 3R arm: links 1-2 mirrored about the base-wrist line, the
    fingertip pose unchanged."""
    joints, _ = geometry.forward_kinematics(arm_model, q)
    base_theta = float(arm_model.base[2])
    beta = math.atan2(*(joints[2] - joints[0])[::-1])
    a1 = base_theta + q[0]
    a2 = a1 + q[1]
    a3 = a2 + q[2]
    a1m, a2m = 2 * beta - a1, 2 * beta - a2
    return np.array([a1m - base_theta, a2m - a1m, a3 - a2m])


@pytest.fixture(scope="module")
def flip(tmp_path_factory):
    """A held object (three steps, every contact fixed) whose top arm switches to its
    mirror IK branch between steps 0 and 1: joint steps below 0.5 rad, and link 1 sweeps
    across the base-wrist line. Returns (scene, document, base (2,), link 1's angle off the
    line at step 0 (rad), the side of the line it is on at step 0 (+1: +x))."""
    data = ellipse_scene()
    data["agents"][0] = arm("top", 90, distance=_top_distance())
    plan_path, scene_path, document = static_plan(Path(tmp_path_factory.mktemp("flip")), 3, data)
    scene = load_scene(scene_path)
    top = geometry.arm_model(scene.agents[0])
    q0 = np.asarray(document["steps"][0]["contacts"][0]["q"])
    q1 = _mirrored(top, q0)
    np.testing.assert_allclose(
        geometry.forward_kinematics(top, q1)[1], geometry.forward_kinematics(top, q0)[1], atol=1e-12
    )
    assert np.max(np.abs(q1 - q0)) < scene.planner.max_joint_step
    for step in document["steps"][1:]:
        step["contacts"][0]["q"] = [float(x) for x in q1]
    joints, _ = geometry.forward_kinematics(top, q0)
    dx, dy = joints[1] - joints[0]
    return scene, document, np.asarray(top.base[:2]), abs(math.atan2(dx, -dy)), np.sign(dx)


def _wall(base, x_low: float, s_range=(0.12, 0.135)) -> PolygonObstacle:
    """A thin wall (WALL thick in x from ``x_low``) along the top arm's base-wrist line
    (straight down from its base), between ``s_range`` m below the base."""
    bx, by = base
    y0, y1 = by - s_range[1], by - s_range[0]
    x0, x1 = bx + x_low, bx + x_low + WALL
    return PolygonObstacle(((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


def _with(scene, *obstacles):
    environment = dataclasses.replace(scene.environment, obstacles=tuple(obstacles))
    return dataclasses.replace(scene, environment=environment)


def _steps(document):
    poses = np.array([s["object_pose"] for s in document["steps"]])
    q = np.array([[c["q"] for c in s["contacts"]] for s in document["steps"]])
    return poses, q


def failing(report) -> set[str]:
    return {c.name for c in report.failures}


# ------------------------------------------------------------------ the tunnelling test


@pytest.mark.slow  # compiles the judgement and the verifier (minutes on 2 cores)
def test_a_link_tunnelling_through_a_thin_wall_is_rejected(flip):
    scene, document, base, _, _ = flip
    walled = _with(scene, _wall(base, -WALL / 2))  # 2 mm thick, on the line
    poses, q = _steps(document)
    segment = geometry.segment(walled, poses[0], poses[-1])
    # Every step is clear: a check at the steps alone passes the plan.
    residuals = geometry.evaluate(
        jax.vmap(planar_rollout.step_residuals, in_axes=(None, 0, 0)),
        segment,
        jnp.asarray(poses),
        jnp.asarray(q),
    )
    assert np.min(residuals[2]) > 2e-3  # links and fingertips to the wall, m
    # The judgement rejects it, naming the interval and the agent.
    names = [a.name for a in walled.agents]
    reason = swept_violation(segment, poses, q, names, 1e-6)
    assert reason.startswith("between steps 0 and 1 (at 0.")
    assert "agent 'top' passes through an obstacle" in reason
    # The verifier: every step check passes, the swept check fails.
    report = verify_plan(document, walled)
    assert failing(report) == {"swept collisions"}, format_report(report)
    check = report.check("swept collisions")
    assert "step 0 (to 1)" in check.where
    assert "agent-obstacle: agent 'top', obstacle 0" in check.where
    # The link axis crosses the wall's middle: depth link radius + half the wall, seen
    # within half a sample gap (SWEEP_FRACTION / 2 link radii).
    depth = scene.agents[0].link_radius + WALL / 2
    gap = sm.SWEEP_FRACTION / 2 * scene.agents[0].link_radius
    assert depth - gap - 1e-9 <= check.worst <= depth + 1e-9


@pytest.mark.slow  # compiles the judgement and the verifier (minutes on 2 cores)
def test_a_motion_beside_the_wall_is_accepted(flip):
    scene, document, base, off_line, side = flip
    # The wall 2 mm outside link 1 at step 0 (level with the wall's far end, where the
    # link is farthest out), on the side the motion leaves.
    reach = 0.135 * math.tan(off_line) + scene.agents[0].link_radius / math.cos(off_line)
    x_low = reach + 0.002 if side > 0 else -reach - 0.002 - WALL
    walled = _with(scene, _wall(base, x_low))
    poses, q = _steps(document)
    segment = geometry.segment(walled, poses[0], poses[-1])
    names = [a.name for a in walled.agents]
    clearances = sample_clearances(segment, poses, q)
    near = float(np.min(clearances.to_obstacles[:, 0]))
    assert 0.0 < near < 5e-3  # near the wall, and clear of it
    assert swept_violation(segment, poses, q, names, 1e-6) == ""
    report = verify_plan(document, walled)
    assert report.ok, format_report(report)
    assert 0.0 < -report.check("swept collisions").worst < 5e-3


# ------------------------------------------------------------------ the sampling


def _numpy_tip_clearance(base, links, q, point, link_radius, tip_radius) -> np.ndarray:
    """(T,) plain NumPy: the least distance from ``point`` (2,) to a planar arm's link
    capsules and fingertip disc at joint angles ``q`` (T, L)."""
    angles = base[2] + np.cumsum(q, axis=1)  # (T, L)
    steps = np.stack([np.cos(angles), np.sin(angles)], axis=-1) * np.asarray(links)[:, None]
    joints = base[:2] + np.concatenate([np.zeros((len(q), 1, 2)), np.cumsum(steps, 1)], 1)
    a, b = joints[:, :-1], joints[:, 1:]
    lam = np.clip(np.sum((point - a) * (b - a), -1) / np.sum((b - a) ** 2, -1), 0.0, 1.0)
    links_d = np.linalg.norm(point - (a + lam[..., None] * (b - a)), axis=-1) - link_radius
    tip_d = np.linalg.norm(point - joints[:, -1], axis=-1) - tip_radius
    return np.minimum(links_d.min(axis=1), tip_d)


@pytest.mark.slow  # compiles the judgement and the verifier (minutes on 2 cores)
def test_sampled_clearance_matches_numpy_and_the_sampling_bound(flip):
    scene, document, _, _, _ = flip
    poses, q = _steps(document)
    q = q.copy()
    q[1:] = q[0]
    q[1:, 0, 0] += 0.29  # the top arm swings about its base: 23 substeps, none at 0.5
    top = scene.agents[0]
    arm_model = geometry.arm_model(top)
    base = np.asarray(top.base)
    mid = q[0, 0] + 0.5 * (q[1, 0] - q[0, 0])
    tip_mid = geometry.forward_kinematics(arm_model, mid)[1][:2]
    radial = (tip_mid - base[:2]) / np.linalg.norm(tip_mid - base[:2])
    point = tip_mid + (top.tip_radius + 0.004) * radial  # 4 mm past the tip at mid-swing
    h = 1e-7  # a point obstacle: a tiny square
    square = PolygonObstacle(tuple(tuple(point + np.array(c) * h) for c in
                                   ((-1, -1), (1, -1), (1, 1), (-1, 1))))  # fmt: skip
    segment = geometry.segment(_with(scene, square), poses[0], poses[1])
    c = sample_clearances(segment, poses, q)
    c = dataclasses.replace(c, **{k: getattr(c, k)[c.interval == 0] for k in
                                 ("interval", "fraction", "to_obstacles")})  # fmt: skip
    assert len(c.fraction) == 22 and not np.any(np.isclose(c.fraction, 0.5))
    # The same samples in NumPy: the interpolation and the clearances agree.
    q_top = q[0, 0] + c.fraction[:, None] * (q[1, 0] - q[0, 0])
    ours = _numpy_tip_clearance(base, top.links, q_top, point, top.link_radius, top.tip_radius)
    np.testing.assert_allclose(c.to_obstacles[:, 0], ours, atol=2 * h + 1e-9)
    # Dense brute force: the sampled minimum is an actual clearance along the motion and
    # misses the true one by at most half a sample gap (SWEEP_FRACTION / 2 link radii).
    t = np.linspace(0.0, 1.0, 200001)
    dense = _numpy_tip_clearance(
        base, top.links, q[0, 0] + t[:, None] * (q[1, 0] - q[0, 0]), point,
        top.link_radius, top.tip_radius,
    )  # fmt: skip
    assert 0.1 < t[np.argmin(dense)] < 0.9 and dense.min() == pytest.approx(0.004, abs=1e-6)
    sampled = float(np.min(c.to_obstacles[:, 0]))
    assert dense.min() - 2 * h <= sampled <= dense.min() + sm.SWEEP_FRACTION / 2 * top.link_radius
    assert sampled - dense.min() > 1e-6  # the bound is exercised, not trivially met


def test_substep_counts_follow_the_lever_arm_bound():
    links = np.array([0.15, 0.12, 0.04])
    dq = np.array([[0.1, 0.0, 0.0], [0.0, -0.2, 0.1], [0.0, 0.0, 0.0]])
    travel = sm.arm_sweep_bounds(links, dq)
    np.testing.assert_allclose(travel, [0.031, 0.2 * 0.16 + 0.1 * 0.04, 0.0])
    counts = sm.substep_counts(travel[:, None], np.array([0.008]))
    np.testing.assert_array_equal(counts, [math.ceil(0.031 / 0.004), 9, sm.MIN_SUBSTEPS])
    interval, fraction = sm.schedule(np.array([2, 3]))
    np.testing.assert_array_equal(interval, [0, 1, 1])
    np.testing.assert_allclose(fraction, [0.5, 1 / 3, 2 / 3])
    with pytest.raises(ValueError, match="positive body radii"):
        sm.substep_counts(travel[:, None], np.array([0.0]))


def test_the_static_plan_has_a_swept_check_at_every_midpoint(tmp_path):
    _, scene_path, document = static_plan(tmp_path, steps=4)
    report = verify_plan(copy.deepcopy(document), load_scene(scene_path))
    assert report.ok, format_report(report)
    check = report.check("swept collisions")
    # Nothing moves: the midpoints repeat the steps' clearances.
    assert check.worst == pytest.approx(report.check("collision: agent-object").worst, abs=1e-12)
    assert "at 0.50 of the motion" in check.where
