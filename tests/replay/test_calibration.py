"""The squeeze: after the static settle at the start grasp, MuJoCo's measured normal
force at each fingertip (``mj_contactForce``) equals the planned normal force
(``-force . normal`` read from the plan file here) times the squeeze, within 2%."""

from __future__ import annotations

import numpy as np
import pytest

from reconfig.io.plan_file import read_plan
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.verify import scene_for_plan
from tests.replay.rigid_carry import planar_rigid_carry, spatial_rigid_carry


@pytest.mark.parametrize("builder", [spatial_rigid_carry, planar_rigid_carry])
@pytest.mark.parametrize("scale", [1.0, 2.0])
def test_settled_normal_forces_are_the_planned_ones(tmp_path, builder, scale):
    from reconfig.replay.replay import replay_plan

    path = (
        builder(tmp_path, normal=3.0, steps=2, lift=0.0, turn=0.0)
        if (builder is spatial_rigid_carry)
        else builder(tmp_path, normal=3.0, steps=2, shift=0.0, turn=0.0)
    )
    plan = read_plan(path)
    scene = scene_for_plan(path, plan)
    result = replay_plan(plan, scene, ReplaySettings(squeeze_scale=scale))
    step = plan["steps"][0]["contacts"]
    planned = np.array([-np.dot(c["force"], c["normal"]) for c in step])
    np.testing.assert_allclose(planned, 3.0)
    np.testing.assert_allclose(result.normal_force[0], scale * planned, rtol=0.02)
