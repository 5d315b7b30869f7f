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
from benchmarks import numpy_energy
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


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("path", HARD, ids=[p.stem for p in HARD])
def test_fixed_contacts_drive_a_wrist_out_of_its_range(path):
    """Carried rigidly with the object (every contact fixed), some fingertip needs its
    wrist beyond the joint's range before the first segment ends: the contacts must roll.
    Kinematics from the plain NumPy reference (``benchmarks.numpy_energy``)."""
    scene, state, target = first_segment(path)
    start = np.asarray(scene.object.start, np.float64)
    world = world_for(scene)
    base = np.array([a.base for a in scene.agents], np.float64)  # (n, 3)
    links = np.array([a.links for a in scene.agents], np.float64)  # (n, 3)
    low, high = np.moveaxis(np.array([a.joint_limits for a in scene.agents]), -1, 0)
    q0 = np.asarray(state.q, np.float64)[None]  # (1, n, 3)
    x, y = numpy_energy.forward_kinematics(base, links, q0)[-1]
    centres = np.stack([x[0], y[0]], axis=-1)  # (n, 2) fingertip centres, world
    last_angles = base[:, 2] + q0[0].sum(axis=-1)  # (n,) the last links' world angles
    # the start placement puts each fingertip on the object along its contact normal
    for agent, u, centre in zip(scene.agents, state.u, centres, strict=True):
        p_object, n_object = boundary_point(scene.object.shape, float(u))
        touching = start[:2] + _rotation(start[2]) @ (p_object + agent.tip_radius * n_object)
        np.testing.assert_allclose(centre, touching, atol=1e-6)
    excess = []
    for fraction in np.linspace(0.0, 1.0, 9):
        pose = world.interpolate(start, target, fraction)
        turn = pose[2] - start[2]
        carried = pose[:2] + (centres - start[:2]) @ _rotation(turn).T  # (n, 2)
        q = numpy_energy.inverse_kinematics_3r(
            base, links, carried[None, :, 0], carried[None, :, 1], (last_angles + turn)[None], q0
        )
        # every carried fingertip stays within the first two links' reach: the joints
        # found place it exactly there
        x, y = numpy_energy.forward_kinematics(base, links, q)[-1]
        np.testing.assert_allclose(np.stack([x[0], y[0]], axis=-1), carried, atol=1e-9)
        excess.append(float(np.max(np.maximum(low - q[0], q[0] - high))))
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
