"""The world interface: both worlds implement every method of ``reconfig.world.World``
with the same names, and the dimension-free pipeline code (subgoals) works on both."""

from __future__ import annotations

import importlib
import inspect
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from reconfig.config.loading import load_scene
from reconfig.errors import ReconfigError
from reconfig.pipeline import STEP_BUDGET, subgoals_along
from reconfig.world import WORLD_PACKAGES, ModuleWorld, World, world_for, world_of_dimension
from tests.paths import EXAMPLES

SCENES = {2: "three-arms-ellipse.toml", 3: "spatial-sphere.toml"}


def _protocol_methods():
    return sorted(
        name
        for name, value in vars(World).items()
        if inspect.isfunction(value) and not name.startswith("_")
    )


def test_module_world_implements_the_whole_interface():
    missing = [m for m in _protocol_methods() if not hasattr(ModuleWorld, m)]
    assert missing == []


@pytest.mark.parametrize("dimension", sorted(WORLD_PACKAGES))
def test_every_world_package_has_the_functions_the_interface_calls(dimension):
    """Each role is a function of the same name in the same module of both packages."""
    package = WORLD_PACKAGES[dimension]
    roles = {
        "world": (
            "interpolate",
            "motion_size",
            "lattice",
            "initial_state",
            "local_planner",
            "save_scene_figure",
        ),
        "scene": ("read_world",),
        "grasp_check": ("check_grasp", "validate_grasp", "format_report"),
        "plan_steps": ("join_segments",),
        "plan_checks": ("plan_checks",),
        "plan_path": ("save_plan_path_figure",),
        "animation": ("save_plan_animation",),
    }
    absent = [
        f"{module}.{name}"
        for module, names in roles.items()
        for name in names
        if not callable(getattr(importlib.import_module(f"{package}.{module}"), name, None))
    ]
    assert absent == []


def test_world_for_follows_the_scene_dimension():
    for dimension, file in SCENES.items():
        scene = load_scene(EXAMPLES / file)
        assert world_for(scene).dimension == scene.dimension == dimension
    assert world_of_dimension(2).name == "planar" and world_of_dimension(3).name == "spatial"
    for bad in (1, 4, True, "3"):
        with pytest.raises(ReconfigError, match="allowed: 2 \\(planar\\) or 3"):
            world_of_dimension(bad)


def _rotation_between(a, b, dimension) -> float:
    """An independent rotation angle: the planar heading difference, or SciPy's angle
    between two scalar-first quaternions."""
    if dimension == 2:
        return abs(b[2] - a[2])
    ra = Rotation.from_quat(np.roll(a[3:], -1))
    rb = Rotation.from_quat(np.roll(b[3:], -1))
    return (ra.inv() * rb).magnitude()


@pytest.mark.parametrize("dimension", sorted(SCENES))
def test_subgoals_cover_the_path_in_the_fewest_pieces_within_the_step_limits(dimension):
    scene = load_scene(EXAMPLES / SCENES[dimension])
    world = world_for(scene)
    start = np.asarray(scene.object.start, np.float64)
    goal = np.asarray(scene.object.goal, np.float64)
    middle = np.array(world.interpolate(start, goal, 0.3))
    middle[0] += 0.04  # a bend, so the path has two straight pieces
    waypoints = np.stack([start, middle, goal])
    subgoals = subgoals_along(scene, waypoints)
    p, K = scene.planner, scene.annealer.steps_per_segment
    reach_t = K * p.max_step_translation * STEP_BUDGET
    reach_r = K * p.max_step_rotation * STEP_BUDGET
    np.testing.assert_array_equal(subgoals[0], start)
    np.testing.assert_allclose(subgoals[-1], goal, atol=1e-12)
    assert any(np.allclose(s, middle, atol=1e-12) for s in subgoals)  # a corner is kept
    for a, b in zip(subgoals[:-1], subgoals[1:], strict=True):
        assert np.linalg.norm(b[:dimension] - a[:dimension]) <= reach_t + 1e-12
        assert _rotation_between(a, b, dimension) <= reach_r + 1e-9
    fewest = sum(
        max(
            1,
            math.ceil(np.linalg.norm(b[:dimension] - a[:dimension]) / reach_t),
            math.ceil(_rotation_between(a, b, dimension) / reach_r - 1e-12),
        )
        for a, b in zip(waypoints[:-1], waypoints[1:], strict=True)
    )
    assert len(subgoals) - 1 == fewest
