"""``reconfig verify``: every check passes on valid plans and fires on tampered copies.

Two valid plans: the static fixture of ``tests.plan_fixtures`` (the object held still)
and a moving plan built here without the planner (the ellipse on its table translating
and turning while one contact rolls, one stays fixed and one slides), so the kinematics,
table friction and slip checks see real motion. Each tampered copy must fail the check
it breaks (its residual above the tolerance) and only checks plausibly related to it.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.modes import FIXED, ROLL, SLIDE
from kernels.planar import arm as planar_arm
from kernels.planar import contact as planar_contact
from kernels.planar import rollout as planar_rollout
from kernels.planar import shapes as planar_shapes
from reconfig.config.loading import load_scene
from reconfig.errors import ReconfigError
from reconfig.forces.contact_forces import solve_contact_forces
from reconfig.io.plan_file import PlanError, write_plan
from reconfig.planar import model as geometry
from reconfig.planar.document import plan_document, plan_external_wrenches
from reconfig.planar.placement import initial_state
from reconfig.planar.plan_checks import KINEMATICS_TOLERANCE, contact_geometry, external_wrenches
from reconfig.planar.scene import PolygonObstacle
from reconfig.verify import ConstraintCheck, format_report, verify_file, verify_plan
from tests.plan_fixtures import static_plan
from tests.scenes import ellipse_scene, toml_text

FIXED, ROLL, SLIDE = FIXED, ROLL, SLIDE

# ------------------------------------------------------------------ a moving plan


def _follow(shape, arms, T, u, phi_rel, advance, modes, q_previous):
    """Advance every contact by ``advance`` in ``modes``, place each fingertip with the
    object at ``T`` and solve each agent's IK from its previous configuration."""

    def one(arm, u_i, phi_i, ds_i, mode_i, q_i):
        state = planar_contact.advance_contact(
            shape, arm.tip_radius, planar_contact.ContactState(u_i, phi_i), ds_i, mode_i
        )
        target = planar_contact.fingertip_pose(T, shape, arm.tip_radius, state)
        q, residual = planar_arm.inverse_kinematics(arm, target, q_i)
        point, normal, _ = planar_contact.contact_frame(T, shape, state.u)
        return state.u, state.phi_rel, q, residual, point, normal

    return jax.vmap(one)(arms, u, phi_rel, advance, modes, q_previous)


def moving_plan(
    folder: Path,
    steps: int = 6,
    motion=(0.001, 0.0005, 0.004),
    modes=(ROLL, FIXED, SLIDE),
    advance=(0.0008, 0.0, -0.0005),
):
    """Write a solved plan of ``steps`` steps: the ellipse of ``ellipse_scene`` moving by
    ``motion`` (dx, dy, dtheta) per step while contact ``i`` advances ``advance[i]`` m
    per step in ``modes[i]``; IK from ``kernels.planar.arm``, minimum-norm forces from
    ``reconfig.forces.contact_forces``. The scene's goal is the last pose. Returns (plan path, scene
    path, plan document)."""
    data = ellipse_scene()
    start = np.asarray(data["object"]["start"], np.float64)
    poses = start[None] + np.arange(steps)[:, None] * np.asarray(motion, np.float64)[None]
    data["object"]["goal"] = [float(x) for x in poses[-1]]
    scene_path = Path(folder) / "scene.toml"
    scene_path.write_text(toml_text(data))
    scene = load_scene(scene_path)
    shape = geometry.object_shape(scene.object.shape)
    arms = geometry.stacked_arms(scene.agents)
    contacts, q_now = initial_state(scene)
    u_now, phi_now = contacts.u, contacts.phi_rel
    n = len(scene.agents)
    leaving = np.repeat(np.asarray(modes, int)[None], steps, axis=0)
    leaving[-1] = FIXED
    u, q, points, normals = [], [], [], []
    for k in range(steps):
        ds = np.zeros(n) if k == 0 else np.asarray(advance, np.float64)
        entering = np.full(n, FIXED) if k == 0 else leaving[k - 1]
        u_now, phi_now, q_now, residual, point, normal = geometry.evaluate(
            _follow,
            shape,
            arms,
            jnp.asarray(poses[k]),
            jnp.asarray(u_now),
            jnp.asarray(phi_now),
            jnp.asarray(ds),
            jnp.asarray(entering),
            jnp.asarray(q_now),
        )
        assert np.max(residual) < 1e-9
        u.append(u_now)
        q.append(q_now)
        points.append(point)
        normals.append(normal)
    w_ext = plan_external_wrenches(poses, scene)
    mass = geometry.mass_properties(scene.object)
    mu = np.array([a.friction for a in scene.agents])
    slips = np.where(np.asarray(advance) < 0, -1.0, 1.0)
    f = scene.forces
    forces = []
    for k in range(steps):
        com = geometry.com_world(poses[k], mass.com_object)
        G = geometry.evaluate(
            planar_contact.grasp_matrix, jnp.asarray(points[k] - com), jnp.asarray(normals[k])
        )
        solution = solve_contact_forces(
            G, w_ext[k], mu, leaving[k], slips, f.min_normal_force, f.max_normal_force
        )
        assert solution.solved, solution.message
        forces.append(solution.forces)
    document = plan_document(
        scene,
        poses=poses,
        u=np.stack(u),
        q=np.stack(q),
        modes=leaving,
        forces=np.stack(forces),
        external_wrenches=w_ext,
        status="solved",
        message="",
        seed=0,
        subgoals=poses[[0, -1]],
        stats={},
        scene_file="scene.toml",
    )
    plan_path = Path(folder) / "plan.json"
    write_plan(plan_path, document)
    return plan_path, scene_path, document


# ------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def static(tmp_path_factory):
    plan_path, scene_path, document = static_plan(tmp_path_factory.mktemp("static"), steps=4)
    return plan_path, load_scene(scene_path), document


@pytest.fixture(scope="module")
def moving(tmp_path_factory):
    plan_path, scene_path, document = moving_plan(tmp_path_factory.mktemp("moving"))
    return plan_path, load_scene(scene_path), document


def failing(report) -> set[str]:
    return {c.name for c in report.failures}


def tampered(document, scene, change, expected, allowed=()):
    """Verify a copy of ``document`` changed by ``change(copy)``: the untampered plan
    passes; ``expected`` checks fail (residual above tolerance) and nothing outside
    ``expected | allowed`` does. Returns the tampered report."""
    assert verify_plan(document, scene).ok
    copied = copy.deepcopy(document)
    change(copied)
    report = verify_plan(copied, scene)
    for name in expected:
        check = report.check(name)
        assert check.worst > check.tolerance, check
    assert set(expected) <= failing(report) <= set(expected) | set(allowed), format_report(report)
    return report


# ------------------------------------------------------------------ valid plans


def test_static_plan_passes_every_check(static):
    plan_path, scene, document = static
    report = verify_file(plan_path)
    assert report.ok, format_report(report)
    assert report.status == "solved" and report.steps == 4
    assert report.scene_path == str(plan_path.parent / "scene.toml")
    assert all(isinstance(c, ConstraintCheck) and c.ok for c in report.checks)
    names = [c.name for c in report.checks]
    assert len(names) == len(set(names)) == 27
    # Nothing rolls or slides: those checks have nothing to check.
    for name in ("rolling kinematics", "sliding kinematics", "friction (slide)"):
        assert report.check(name).worst == 0.0 and report.check(name).where == ""


def test_moving_plan_passes_every_check_with_motion(moving):
    plan_path, scene, document = moving
    report = verify_file(plan_path)
    assert report.ok, format_report(report)
    # The motion is real: every mode's kinematics and the slip were checked.
    assert report.check("step translation").worst > 1e-3
    assert report.check("step rotation").worst == pytest.approx(0.004)
    assert report.check("rolling kinematics").where.endswith("agent 'top'")
    assert report.check("fixed kinematics").where.endswith("agent 'left'")
    assert report.check("sliding kinematics").where.endswith("agent 'right'")
    assert report.check("slip direction").worst < -0.1  # f_t along the slip, not at 0
    assert report.check("friction (slide)").where != ""
    # The table's friction is in the wrench the plan carries.
    assert np.linalg.norm(document["steps"][0]["external_wrench"][:2]) > 1.0


def test_external_wrenches_match_the_plan_writer(moving):
    _, scene, document = moving
    poses = np.array([s["object_pose"] for s in document["steps"]])
    ours = external_wrenches(poses, scene)
    np.testing.assert_allclose(ours, plan_external_wrenches(poses, scene), atol=1e-12)
    assert np.all(ours[-1] == 0.0)  # at rest on a horizontal table
    mass = geometry.mass_properties(scene.object)
    f_max = scene.environment.support_friction * mass.mass * planar_contact.STANDARD_GRAVITY
    assert np.all(np.linalg.norm(ours[:-1, :2], axis=1) < f_max)


def test_collision_checks_follow_the_planner_rules(moving):
    _, scene, document = moving
    report = verify_plan(document, scene)
    steps = document["steps"]
    poses = jnp.asarray([s["object_pose"] for s in steps])
    q = jnp.asarray([[c["q"] for c in s["contacts"]] for s in steps])
    segment = geometry.segment(scene, poses[0], poses[-1])
    _, to_object, _, pairwise, _ = geometry.evaluate(
        jax.vmap(planar_rollout.step_residuals, in_axes=(None, 0, 0)), segment, poses, q
    )
    assert report.check("collision: agent-object").worst == pytest.approx(
        -np.min(to_object), abs=1e-12
    )
    assert report.check("collision: agent-agent").worst == pytest.approx(
        -np.min(pairwise), abs=1e-12
    )


def test_failed_plan_can_be_consistent(moving):
    _, scene, document = moving
    failed = copy.deepcopy(document)
    failed["status"], failed["message"] = "failed", "segment 2: no admissible motion"
    report = verify_plan(failed, scene)
    # Every step it reached is checked as usual; the goal is not required of it.
    assert report.ok and report.status == "failed"
    assert report.check("goal pose").worst == 0.0 and report.check("goal pose").where == ""
    text = format_report(report)
    assert text.splitlines()[-1] == (
        "OK: all 27 checks within tolerance; the plan's status is 'failed': "
        "segment 2: no admissible motion"
    )


# ------------------------------------------------------------------ tampered copies


def test_force_off_by_five_centinewtons_breaks_equilibrium(static):
    _, scene, document = static

    def change(plan):
        plan["steps"][2]["contacts"][1]["force"][0] += 0.05

    report = tampered(document, scene, change, {"equilibrium"}, {"friction (roll/fixed)"})
    assert report.check("equilibrium").worst == pytest.approx(0.05, rel=0.5)
    assert report.check("equilibrium").where == "step 2"


def test_joint_angle_off_by_a_hundredth_misses_the_contact(static):
    _, scene, document = static

    def change(plan):
        plan["steps"][1]["contacts"][0]["q"][1] += 0.01

    report = tampered(
        document,
        scene,
        change,
        {"fingertip on contact"},
        {"fixed kinematics", "collision: agent-object", "collision: agent-agent"},
    )
    assert report.check("fingertip on contact").where == "step 1, agent 'top'"


def test_object_moved_by_a_millimetre_leaves_the_contacts(static):
    _, scene, document = static
    related = {
        "contact normal",
        "fixed kinematics",
        "external wrench",
        "equilibrium",
        "fingertip on contact",
        "collision: agent-object",
    }

    def middle(plan):
        plan["steps"][1]["object_pose"][0] += 0.001

    report = tampered(document, scene, middle, {"contact on object"}, related)
    assert report.check("contact on object").where.startswith("step 1,")
    assert report.check("contact on object").worst > 1e-4

    def first(plan):
        plan["steps"][0]["object_pose"][1] += 0.001

    tampered(document, scene, first, {"start pose", "contact on object"}, related)


def test_rolling_or_fixed_contact_called_sliding_with_an_interior_force(static, moving):
    _, scene, document = static
    step = document["steps"][0]
    margins = []
    for contact, agent in zip(step["contacts"], scene.agents, strict=True):
        n = np.asarray(contact["normal"])
        f = np.asarray(contact["force"])
        margins.append(-agent.friction * (f @ n) - abs(f @ np.array([-n[1], n[0]])))
    inner = int(np.argmax(margins))
    assert margins[inner] > 1e-3  # strictly inside its cone

    def change(plan):
        plan["steps"][0]["contacts"][inner]["mode"] = "slide"

    tampered(document, scene, change, {"friction (slide)"})

    # A rolling contact turns relative to the object: as a slide it breaks the kinematics.
    _, scene, document = moving

    def roll_to_slide(plan):
        plan["steps"][2]["contacts"][0]["mode"] = "slide"

    report = tampered(
        document,
        scene,
        roll_to_slide,
        {"sliding kinematics"},
        {"friction (slide)", "slip direction"},
    )
    assert report.check("sliding kinematics").where == "step 2 (to 3), agent 'top'"


def test_changed_scene_hash_breaks_scene_identity(static):
    _, scene, document = static

    def change(plan):
        plan["scene_sha256"] = "0" * 64

    report = tampered(document, scene, change, {"scene identity"})
    assert "scene_sha256" in report.check("scene identity").where


def test_agents_out_of_order_are_not_checked(static):
    _, scene, document = static

    def change(plan):
        contacts = plan["steps"][1]["contacts"]
        contacts[0], contacts[1] = contacts[1], contacts[0]

    plan = copy.deepcopy(document)
    change(plan)
    report = verify_plan(plan, scene)
    assert report.check("scene identity").worst == 1.0
    assert "steps[1].contacts" in report.check("scene identity").where
    others = [c for c in report.checks if c.name != "scene identity"]
    assert all(c.worst == np.inf and c.where.startswith("not checked") for c in others)
    # The same checks, tolerances and units as a checked plan's report, in its order.
    checked = verify_plan(document, scene)
    assert [(c.name, c.tolerance, c.unit) for c in report.checks] == [
        (c.name, c.tolerance, c.unit) for c in checked.checks
    ]
    assert "FAIL" in format_report(report)


def test_solved_plan_short_of_its_goal(moving):
    _, scene, document = moving

    def change(plan):
        plan["steps"].pop()

    # The new last step still carries the motion's modes and table friction.
    report = tampered(
        document,
        scene,
        change,
        {"goal pose", "last step at rest"},
        {"external wrench", "equilibrium"},
    )
    assert report.check("goal pose").worst == pytest.approx(0.004)
    assert "not fixed: 'top', 'right'" in report.check("last step at rest").where


def test_jump_in_theta(moving):
    _, scene, document = moving

    def change(plan):
        plan["steps"][3]["object_pose"][2] += 0.2

    related = {
        "contact on object",
        "contact normal",
        "fixed kinematics",
        "rolling kinematics",
        "sliding kinematics",
        "external wrench",
        "equilibrium",
        "slip direction",
        "collision: agent-object",
    }
    report = tampered(document, scene, change, {"step rotation"}, related)
    assert report.check("step rotation").worst == pytest.approx(0.204)
    assert report.check("step rotation").where in ("step 2 (to 3)", "step 3 (to 4)")


def test_ik_branch_flip_is_a_joint_jump(moving):
    _, scene, document = moving
    agent = scene.agents[1]
    arm = geometry.arm_model(agent)
    q = np.asarray(document["steps"][3]["contacts"][1]["q"])
    tip = geometry.evaluate(planar_arm.tip_pose, arm, jnp.asarray(q))
    flipped, residual = geometry.evaluate(
        planar_arm.inverse_kinematics_3r,
        arm,
        jnp.asarray(tip),
        jnp.asarray([0.0, -np.sign(q[1]) * 1.5, 0.0]),  # steers to the other elbow branch
    )
    assert residual < 1e-9 and abs(flipped[1] + q[1]) < 1e-9

    def change(plan):
        plan["steps"][3]["contacts"][1]["q"] = [float(x) for x in flipped]

    tampered(
        document,
        scene,
        change,
        {"joint step"},
        {"joint limits", "collision: agent-object", "collision: agent-agent", "swept collisions"},
    )


def test_joint_and_torque_limits(static):
    _, scene, document = static
    q = np.asarray(document["steps"][0]["contacts"][2]["q"])
    agents = list(scene.agents)
    limits = [list(pair) for pair in agents[2].joint_limits]
    limits[0][1] = q[0] - 0.01
    agents[2] = dataclasses.replace(agents[2], joint_limits=tuple(map(tuple, limits)))
    agents[0] = dataclasses.replace(agents[0], max_torque=(1e-4, 1e-4, 1e-4))
    limited = dataclasses.replace(scene, agents=tuple(agents))
    report = verify_plan(document, limited)
    assert failing(report) == {"joint limits", "torque limits"}
    assert report.check("joint limits").worst == pytest.approx(0.01)
    assert report.check("joint limits").where.endswith("agent 'right'")
    assert report.check("torque limits").where.endswith("agent 'top'")
    unlimited = dataclasses.replace(
        limited, forces=dataclasses.replace(limited.forces, torque_limits=False)
    )
    check = verify_plan(document, unlimited).check("torque limits")
    assert check.worst == 0.0 and check.where == ""


def test_obstacles_in_the_way(static):
    _, scene, document = static
    top = scene.agents[0]  # its base is at (0, 0.53); the object is at (0, 0.30)
    bx, by = top.base[:2]
    around_base = ((bx - 0.01, by - 0.01), (bx + 0.01, by - 0.01), (bx + 0.01, by + 0.01),
                   (bx - 0.01, by + 0.01))  # fmt: skip
    under_object = ((-0.02, 0.25), (0.02, 0.25), (0.02, 0.27), (-0.02, 0.27))
    far = ((0.5, 0.5), (0.6, 0.5), (0.6, 0.6), (0.5, 0.6))
    environment = dataclasses.replace(
        scene.environment,
        obstacles=tuple(PolygonObstacle(v) for v in (far, around_base, under_object)),
    )
    report = verify_plan(document, dataclasses.replace(scene, environment=environment))
    assert failing(report) == {
        "collision: agent-obstacle",
        "collision: object-obstacle",
        "swept collisions",
    }
    assert report.check("collision: agent-obstacle").where.endswith("agent 'top', obstacle 1")
    assert report.check("collision: object-obstacle").where.endswith("obstacle 2")
    assert report.check("collision: object-obstacle").worst == pytest.approx(0.01, abs=1e-4)


def test_sliding_against_the_slip(moving):
    _, scene, document = moving

    def change(plan):
        # Mirror the sliding contact's force about its normal: still on the cone
        # boundary, but opposing the agent's slip.
        for step in plan["steps"][:-1]:
            contact = step["contacts"][2]
            n = np.asarray(contact["normal"])
            f = np.asarray(contact["force"])
            contact["force"] = [float(x) for x in 2 * (f @ n) * n - f]

    report = tampered(document, scene, change, {"slip direction"}, {"equilibrium"})
    assert report.check("slip direction").where.endswith("agent 'right'")


# ------------------------------------------------------------------ files and the report


def test_verify_file_finds_the_scene(static, tmp_path):
    plan_path, scene, document = static
    explicit = verify_file(plan_path, plan_path.parent / "scene.toml")
    assert explicit.ok
    moved = tmp_path / "elsewhere.json"
    moved.write_text(json.dumps(document))
    with pytest.raises(ReconfigError, match=r"elsewhere\.json.*scene\.toml.*does not exist"):
        verify_file(moved)
    assert verify_file(moved, plan_path.parent / "scene.toml").ok
    nameless = {k: v for k, v in document.items() if k != "scene_file"}
    (tmp_path / "nameless.json").write_text(json.dumps(nameless))
    with pytest.raises(ReconfigError, match="names no scene file"):
        verify_file(tmp_path / "nameless.json")
    with pytest.raises(PlanError):
        verify_plan({**document, "steps": []}, scene)


def test_format_report(static):
    _, scene, document = static
    text = format_report(verify_plan(document, scene, plan_path="plan.json"))
    lines = text.splitlines()
    assert lines[0].startswith("plan plan.json (scene ") and "status solved, 4 steps" in lines[0]
    assert "constraint" in lines[1] and "tolerance" in lines[1] and "where" in lines[1]
    assert len(lines) == 2 + 27 + 1
    assert all(line.rstrip().endswith("ok") for line in lines[2:-1])
    assert lines[-1] == "OK: all 27 checks within tolerance"
    broken = copy.deepcopy(document)
    broken["steps"][2]["contacts"][1]["force"][0] += 0.05
    lines = format_report(verify_plan(broken, scene)).splitlines()
    row = next(line for line in lines if line.lstrip().startswith("equilibrium"))
    assert row.endswith("FAIL") and "step 2" in row
    assert lines[-1].startswith("FAIL: 1 of 27 checks exceed their tolerance (equilibrium)")


def test_kinematics_tolerance_is_far_above_rounding(moving):
    _, scene, document = moving
    report = verify_plan(document, scene)
    for name in ("fixed kinematics", "rolling kinematics", "sliding kinematics"):
        assert report.check(name).worst < KINEMATICS_TOLERANCE * 1e-3


@pytest.mark.parametrize("name", ["disc", "ellipse", "rounded_polygon"])
def test_contact_parameter_is_recovered_from_the_point(name):
    from reconfig.config.loading import parse_scene
    from tests.scenes import SCENES

    shape = geometry.object_shape(parse_scene(SCENES[name]()).object.shape)
    period = float(geometry.evaluate(planar_shapes.parameter_period, shape))
    u = np.concatenate([[0.0, 1e-9, period - 1e-9], np.linspace(0, period, 13)[1:-1] + 0.01])
    pose = np.array([0.1, -0.2, 0.7])
    points, normals, _ = geometry.evaluate(
        jax.vmap(planar_contact.contact_frame, in_axes=(None, None, 0)),
        jnp.asarray(pose),
        shape,
        jnp.asarray(u),
    )
    distance, recovered, normal, arc = geometry.evaluate(
        contact_geometry, shape, jnp.asarray(pose[None]), jnp.asarray(points[None])
    )
    gap = (recovered[0] - u + period / 2) % period - period / 2
    assert np.max(np.abs(gap)) < 1e-9
    assert np.all((0 <= recovered) & (recovered < period))
    assert np.max(np.abs(distance)) < 1e-9
    np.testing.assert_allclose(normal[0], normals, atol=1e-9)
    expected = geometry.evaluate(
        jax.vmap(planar_shapes.arc_length, in_axes=(None, 0)), shape, jnp.asarray(recovered[0])
    )
    np.testing.assert_allclose(arc[0], expected, atol=1e-12)


def test_single_step_plan(static):
    _, scene, document = static
    single = copy.deepcopy(document)
    single["steps"] = single["steps"][:1]
    report = verify_plan(single, scene)
    assert report.ok, format_report(report)
    assert report.check("step translation").where == ""
