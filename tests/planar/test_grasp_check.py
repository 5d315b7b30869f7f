"""The start-grasp check: placements, collisions, holding forces, every failure reason."""

import numpy as np
import pytest

from kernels.planar import shapes as planar_shapes
from reconfig.config.loading import load_scene, parse_scene
from reconfig.errors import SceneError
from reconfig.planar import model as geometry
from reconfig.planar.grasp_check import check_grasp, format_report, validate_grasp
from tests.paths import example_scenes
from tests.scenes import disc_scene, ellipse_scene, with_key

EXAMPLES = example_scenes(2)  # the planar scenes


@pytest.fixture(scope="module")
def example_reports():
    return {path.stem: check_grasp(load_scene(path)) for path in EXAMPLES}


def test_every_example_is_a_valid_grasp(example_reports):
    for name, report in example_reports.items():
        assert report.valid, (name, report.problems)
        assert report.closure.closed


def test_placements_touch_the_object_and_reproduce_the_target(example_reports):
    for report in example_reports.values():
        scene = report.scene
        shape = geometry.object_shape(scene.object.shape)
        T = np.asarray(scene.object.start)
        c, s = np.cos(T[2]), np.sin(T[2])
        for agent, placement in zip(scene.agents, report.placements, strict=True):
            # Forward kinematics of the chosen joints puts the fingertip centre at
            # tip_radius from the object's boundary, along the outward normal.
            joints, _ = geometry.forward_kinematics(geometry.arm_model(agent), placement.q)
            centre_object = np.array([[c, s], [-s, c]]) @ (joints[-1] - T[:2])
            gap = float(planar_shapes.signed_distance(shape, centre_object))
            assert gap == pytest.approx(agent.tip_radius, abs=1e-9)
            np.testing.assert_allclose(
                joints[-1],
                placement.contact_point + agent.tip_radius * placement.normal,
                atol=1e-9,
            )
            lower, upper = np.array(agent.joint_limits).T
            assert np.all(placement.q >= lower) and np.all(placement.q <= upper)


def test_holding_forces_balance_the_external_wrench(example_reports):
    """Sum of world forces and torques about the COM, by hand, against -w_ext."""
    for report in example_reports.values():
        scene = report.scene
        com = geometry.com_world(
            np.asarray(scene.object.start), geometry.mass_properties(scene.object).com_object
        )
        for holding in report.holding:
            f = holding.solution.forces
            total_force, total_torque = np.zeros(2), 0.0
            for fi, p in zip(f, report.placements, strict=True):
                world = fi[0] * p.tangent + fi[1] * p.normal
                r = p.contact_point - com
                total_force += world
                total_torque += r[0] * world[1] - r[1] * world[0]
            wrench = np.concatenate([total_force, [total_torque]])
            np.testing.assert_allclose(wrench, -holding.w_ext, atol=1e-8)
            assert np.all(-f[:, 1] >= scene.forces.min_normal_force - 1e-9)
            mu = np.array([a.friction for a in scene.agents])
            assert np.all(np.abs(f[:, 0]) <= -mu * f[:, 1] + 1e-9)


def test_vertical_disc_forces_carry_its_weight(example_reports):
    report = example_reports["disc-vertical"]
    np.testing.assert_allclose(report.holding[0].w_ext, [0.0, -0.2 * 9.81, 0.0])


def test_unreachable_contact_is_named():
    data = with_key(ellipse_scene(), "agents[1].base", [-0.6, 0.1, 0.5])
    report = check_grasp(parse_scene(data))
    assert not report.valid
    assert any(p.startswith("agents[1].contact") and "cannot reach" in p for p in report.problems)
    with pytest.raises(SceneError, match=r"agents\[1\]\.contact"):
        validate_grasp(parse_scene(data))


def test_joint_limits_that_forbid_the_contact_are_named():
    data = with_key(ellipse_scene(), "agents[0].joint_limits", [[-0.1, 0.1]] * 3)
    report = check_grasp(parse_scene(data))
    assert any(p.startswith("agents[0].contact") for p in report.problems)


def test_start_and_goal_in_collision_are_named():
    data = ellipse_scene()
    data["environment"]["obstacles"] = [
        {"polygon": [[-0.02, 0.28], [0.02, 0.28], [0.02, 0.32], [-0.02, 0.32]]}
    ]
    report = check_grasp(parse_scene(data))
    assert any(p.startswith("object.start") for p in report.problems)
    data["object"]["goal"] = [0.0, 0.30, 0.0]
    report = check_grasp(parse_scene(data))
    assert any(p.startswith("object.goal") for p in report.problems)


def test_contacts_that_cannot_hold_the_object_are_named():
    # All three contacts on the disc's upper half cannot carry its weight upward...
    data = disc_scene()
    for i, angle in enumerate((60.0, 90.0, 120.0)):
        a = np.radians(angle)
        centre = np.array([0.0, 0.30]) + 0.23 * np.array([np.cos(a), np.sin(a)])
        data["agents"][i]["base"] = [float(centre[0]), float(centre[1]), float(a - np.pi)]
        data["agents"][i]["contact"] = float(a)
    report = check_grasp(parse_scene(data))
    assert any("cannot hold the object" in p for p in report.problems), report.problems
    assert not report.closure.closed


def test_colliding_agents_are_named():
    data = ellipse_scene()
    # Put two arms' bases on top of each other.
    data["agents"][1]["base"] = list(data["agents"][2]["base"])
    data["agents"][1]["contact"] = data["agents"][2]["contact"]
    report = check_grasp(parse_scene(data))
    assert any("collide" in p and "agents[1]" in p for p in report.problems)


def test_report_text_names_every_agent_and_the_verdict(example_reports):
    report = example_reports["three-arms-ellipse"]
    text = format_report(report)
    for agent in report.scene.agents:
        assert agent.name in text
    assert "valid grasp" in text and "force-closure margin" in text
