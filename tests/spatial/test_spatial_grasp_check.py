"""``reconfig check``'s start clearance between bodies (``reconfig.spatial.grasp_check``):
the closest pair at the start, evaluated through the planner's judgement executable,
equals ``body_distances`` at the start pose and joints, and a clearance above it is
reported as a problem."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.spatial import energy as spatial_energy
from reconfig.config.loading import load_scene, override_settings
from reconfig.spatial import model as sg
from reconfig.spatial.grasp_check import check_grasp
from reconfig.spatial.placement import initial_state
from tests.paths import ROOT


@pytest.mark.slow  # compiles the placement and two body-distance kernels (a minute)
def test_start_body_clearance_is_the_closest_pair_and_a_larger_clearance_is_a_problem():
    scene = load_scene(ROOT / "examples" / "spatial-sphere.toml")
    report = check_grasp(scene)
    assert report.valid, report.problems
    _, q = initial_state(scene)
    T = jnp.asarray(scene.object.start, jnp.float64)
    segment = sg.segment(scene, np.asarray(T)[None])
    direct = np.asarray(jax.jit(spatial_energy.body_distances)(segment, T, jnp.asarray(q)))
    assert abs(report.body_clearance - float(direct.min())) < 1e-12
    tight = override_settings(scene, {"planner.clearance": report.body_clearance + 1e-3})
    problems = check_grasp(tight).problems
    assert any("at the start two bodies" in p for p in problems), problems
