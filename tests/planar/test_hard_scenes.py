"""The shipped hard scenes (``examples/hard-*.toml``): hard for the reason their files
give, and hard for greedy descent at the default budget.

Each scene's first segment (its start to the first subgoal on the straight line to the
goal; no obstacles, so the global planner's path is that line) is the one its file
describes: with every contact fixed, a wrist leaves its narrow range (a plain NumPy
rigid-body motion with closed-form 3R inverse kinematics, independent of the planner),
and greedy descent at the default budget (128 chains x 400 iterations) fails it for most
seeds while the annealer, on the same budget, solves it for at least two seeds more.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import reconfig  # noqa: F401  (float64 on the host)
from reconfig.config.loading import load_scene
from reconfig.pipeline import subgoals_along
from reconfig.planar.local_planner import LocalPlanner, LocalState
from reconfig.world import world_for
from tests.paths import ROOT
from tests.scenes import boundary_point

pytestmark = pytest.mark.slow

HARD = sorted((ROOT / "examples").glob("hard-*.toml"))
SEEDS = range(5)


def test_there_are_hard_planar_scenes():
    assert {p.stem for p in HARD} >= {"hard-pentagon-wrists", "hard-triangle-wrists"}


def first_segment(path):
    scene = load_scene(path)
    start = np.asarray(scene.object.start, np.float64)
    goal = np.asarray(scene.object.goal, np.float64)
    target = subgoals_along(scene, np.stack([start, goal]))[1]
    return scene, LocalState.initial(scene), target


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def _fingertip(agent, q) -> tuple[np.ndarray, float]:
    """Planar 3R forward kinematics: fingertip centre (world, m) and the last link's
    world angle (rad)."""
    x, y, angle = agent.base
    point = np.array([x, y])
    for length, qi in zip(agent.links, q, strict=True):
        angle += qi
        point = point + length * _unit(angle)
    return point, angle


def _joints(agent, centre: np.ndarray, last_angle: float, elbow_sign: float) -> np.ndarray:
    """Closed-form 3R inverse kinematics on the elbow branch ``elbow_sign``."""
    l1, l2, l3 = agent.links
    x, y, base_angle = agent.base
    wrist = centre - l3 * _unit(last_angle) - np.array([x, y])
    cos_q2 = (wrist @ wrist - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    assert abs(cos_q2) <= 1, "the wrist point left the first two links' reach"
    q2 = math.copysign(math.acos(cos_q2), elbow_sign)
    q1 = math.atan2(wrist[1], wrist[0]) - base_angle
    q1 -= math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    q3 = last_angle - base_angle - q1 - q2
    return np.array([q1, q2, math.remainder(q3, 2 * math.pi)])


@pytest.mark.parametrize("path", HARD, ids=[p.stem for p in HARD])
def test_fixed_contacts_drive_a_wrist_out_of_its_range(path):
    """Carried rigidly with the object (every contact fixed), some fingertip needs its
    wrist beyond the joint's range before the first segment ends: the contacts must roll."""
    scene, state, target = first_segment(path)
    start = np.asarray(scene.object.start, np.float64)
    world = world_for(scene)
    tips = []
    for agent, q, u in zip(scene.agents, state.q, state.u, strict=True):
        centre, last_angle = _fingertip(agent, q)
        # the start placement puts the fingertip on the object along the contact normal
        p_object, n_object = boundary_point(scene.object.shape, float(u))
        c, s = math.cos(start[2]), math.sin(start[2])
        R = np.array([[c, -s], [s, c]])
        touching = start[:2] + R @ (p_object + agent.tip_radius * n_object)
        np.testing.assert_allclose(centre, touching, atol=1e-6)
        tips.append((centre, last_angle))
    excess = []
    for fraction in np.linspace(0.0, 1.0, 9):
        pose = world.interpolate(start, target, fraction)
        turn = pose[2] - start[2]
        c, s = math.cos(turn), math.sin(turn)
        R = np.array([[c, -s], [s, c]])
        worst = -np.inf
        for agent, q0, (centre, last_angle) in zip(scene.agents, state.q, tips, strict=True):
            q = _joints(agent, pose[:2] + R @ (centre - start[:2]), last_angle + turn, q0[1])
            low, high = np.asarray(agent.joint_limits).T
            worst = max(worst, float(np.max(np.maximum(low - q, q - high))))
        excess.append(worst)
    assert excess[0] <= 0  # the start is within every range
    assert max(excess) > 0.01, excess


def _successes(scene, state, target, method: str) -> int:
    settings = scene.annealer
    return sum(
        LocalPlanner(scene, dataclasses.replace(settings, method=method, seed=seed))
        .plan(state, target)
        .admissible
        for seed in SEEDS
    )


@pytest.mark.parametrize("path", HARD, ids=[p.stem for p in HARD])
def test_greedy_descent_fails_where_the_annealer_succeeds(path):
    """The scene's own (default) budget and settings, seeds 0-4."""
    scene, state, target = first_segment(path)
    assert (scene.annealer.chains, scene.annealer.iterations) == (128, 400)  # the defaults
    greedy = _successes(scene, state, target, "greedy")
    annealing = _successes(scene, state, target, "annealing")
    assert greedy <= len(SEEDS) // 2, f"greedy descent solved {greedy} of {len(SEEDS)}"
    assert annealing >= greedy + 2, f"annealing {annealing}, greedy {greedy}"
