"""The plan file's keys for robots from URDF (FORMATS.md): a step's ``robots`` list of
``{name, joints, q}`` and contacts without ``q``, validated without a scene."""

from __future__ import annotations

import copy

from reconfig.io.plan_file import plan_problems

STEP = {
    "object_pose": [0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0],
    "external_wrench": [0.0, 0.0, -0.98, 0.0, 0.0, 0.0],
    "contacts": [
        {
            "agent": "f1",
            "mode": "fixed",
            "point": [0.0, 0.04, 0.3],
            "normal": [0.0, 1.0, 0.0],
            "force": [0.0, -1.0, 0.5],
        },
    ],  # fmt: skip
    "robots": [{"name": "hand", "joints": ["j1", "j2"], "q": [0.1, -0.2]}],
}
PLAN = {
    "format": "reconfig-plan/1",
    "scene": "s",
    "scene_sha256": "0" * 64,
    "dimension": 3,
    "status": "solved",
    "message": "",
    "seed": 0,
    "subgoals": [],
    "steps": [STEP],
    "stats": {},
}


def _with(**step_changes) -> dict:
    plan = copy.deepcopy(PLAN)
    plan["steps"][0].update(step_changes)
    return plan


def test_robots_and_contacts_without_q_are_a_valid_plan():
    assert plan_problems(PLAN) == []


def test_bad_robot_entries_are_named():
    wrong_length = _with(robots=[{"name": "hand", "joints": ["j1", "j2"], "q": [0.1]}])
    assert any("steps[0].robots[0].q" in p for p in plan_problems(wrong_length))
    not_names = _with(robots=[{"name": "hand", "joints": [1, 2], "q": [0.1, 0.2]}])
    assert any("robots[0].joints" in p for p in plan_problems(not_names))
    missing = _with(robots=[{"name": "hand", "q": [0.1, 0.2]}])
    assert any("robots[0].joints: missing" in p for p in plan_problems(missing))
    unknown = _with(robots=[{"name": "hand", "joints": [], "q": [], "extra": 1}])
    assert any("robots[0].extra: unknown key" in p for p in plan_problems(unknown))
    assert any("steps[0].robots" in p for p in plan_problems(_with(robots={"hand": 1})))


def test_a_contact_q_if_given_is_still_checked():
    plan = copy.deepcopy(PLAN)
    plan["steps"][0]["contacts"][0]["q"] = []
    assert any("contacts[0].q" in p for p in plan_problems(plan))
