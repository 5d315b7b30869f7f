"""Controls: a generous rigid carry replays within the thresholds; the same plan with the
fingertips' friction cut to 0.05, or without the squeeze, must fail (MuJoCo, not the
project's physics, decides)."""

from __future__ import annotations

import pytest

from reconfig.io.plan_file import read_plan
from reconfig.replay.replay import replay_plan
from reconfig.replay.replay_report import verdict
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.verify import scene_for_plan
from tests.replay.rigid_carry import planar_rigid_carry, spatial_rigid_carry

BUILDERS = {"spatial sphere": spatial_rigid_carry, "planar ellipse on a table": planar_rigid_carry}


@pytest.fixture(scope="module", params=sorted(BUILDERS))
def carry(request, tmp_path_factory):
    path = BUILDERS[request.param](tmp_path_factory.mktemp("carry"))
    plan = read_plan(path)
    return plan, scene_for_plan(path, plan)


def test_rigid_carry_stays_on_the_plan(carry):
    plan, scene = carry
    settings = ReplaySettings()
    result = replay_plan(plan, scene, settings)
    assert not result.dropped
    assert verdict(result, settings).passed
    # Well inside the thresholds, every step measured, every fingertip touching.
    assert result.position_error.max() < 0.2 * settings.max_position_error
    assert result.rotation_error.max() < 0.2 * settings.max_rotation_error
    assert result.in_contact.all()


@pytest.mark.parametrize("override", [{"mu": 0.05}, {"squeeze_scale": 0.0}])
def test_rigid_carry_fails_without_friction_or_squeeze(carry, override):
    plan, scene = carry
    settings = ReplaySettings(**override)
    result = replay_plan(plan, scene, settings)
    judged = verdict(result, settings)
    assert not judged.passed
    assert judged.reasons
