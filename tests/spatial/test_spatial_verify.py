"""reconfig.spatial.plan_checks: the independent checker of spatial plans.

Plans are built here without the planner: the arms of ``examples/spatial-sphere.toml``
at their start contacts (``spatial_placement.initial_state``), fingertip poses placed in
closed form (the object and fingertips moving rigidly; a fingertip sphere rolling on the
sphere object along a great circle), joint angles by IK, forces by the exact-cone QP.
The valid plans pass every check; each targeted corruption fails exactly the checks it
should, naming the step and agent.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.modes import FIXED, ROLL, SLIDE
from kernels.spatial import arm as spatial_arm
from kernels.spatial.force_feasibility import grasp_matrix
from reconfig.config import loading
from reconfig.spatial import plan_checks as sv
from reconfig.spatial import scene as sp
from reconfig.spatial.forces import refine_spatial_forces
from reconfig.verify import format_report, verify_plan
from tests.paths import ROOT

SCENE = ROOT / "examples" / "spatial-sphere.toml"
MODE_CODES = {"fixed": FIXED, "roll": ROLL, "slide": SLIDE}


def rotation(axis, angle) -> np.ndarray:
    """Rodrigues' rotation matrix about ``axis`` (any length) by ``angle`` times its length."""
    axis = np.asarray(axis, np.float64)
    angle = angle * np.linalg.norm(axis)
    if angle == 0:
        return np.eye(3)
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def quaternion(R) -> np.ndarray:
    w = math.sqrt(max(0.0, 1 + np.trace(R))) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w)])  # fmt: skip


@jax.jit
def _ik(arm, R, p, q0):
    return spatial_arm.inverse_kinematics(arm, R, p, q0, iterations=60, orientation_weight=0.05)


@pytest.fixture(scope="module")
def world():
    from reconfig.spatial.placement import initial_state

    scene = loading.load_scene(SCENE)
    # The start placement looks ahead along the carry to the goal; these plans roll and
    # slide at the start pose instead, so they start from the arms placed for a scene
    # whose goal is its start (the widest joint-limit margin at the start).
    held = dataclasses.replace(scene.object, goal=scene.object.start)
    _, q0 = initial_state(dataclasses.replace(scene, object=held))
    arms = [
        spatial_arm.spatial_arm(a.base, a.dh, a.joint_limits, a.tip_radius, a.link_radius)
        for a in scene.agents
    ]
    return scene, np.asarray(q0).reshape(len(scene.agents), -1), arms  # per DH arm


def tip_pose(arm, q):
    R, p = spatial_arm.tip_pose(arm, jnp.asarray(q))
    return np.asarray(R), np.asarray(p)


def reach(arm, R, p, q_start) -> np.ndarray:
    q, miss, turn = _ik(arm, jnp.asarray(R), jnp.asarray(p), jnp.asarray(q_start))
    assert float(miss) < 1e-10 and float(turn) < 1e-9
    return np.asarray(q)


def contact_frame(n) -> np.ndarray:
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    x = np.cross(helper, n)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(n, x), n], axis=1)


def solve_forces(scene, pose, points, normals, modes, slips_world):
    """World forces (n, 3) on the object balancing gravity, by the exact-cone QP."""
    frames = np.stack([contact_frame(n) for n in normals])
    G = np.asarray(grasp_matrix(jnp.asarray(points - pose[:3]), jnp.asarray(frames)))
    w_ext = sv.external_wrenches(pose[None], scene)[0]
    slips = np.zeros((len(points), 2))
    for i, s in enumerate(slips_world):
        if s is not None:
            local = frames[i].T @ s
            slips[i] = local[:2] / np.linalg.norm(local[:2])
    mu = np.array([a.friction for a in scene.agents])
    codes = np.array([MODE_CODES[m] for m in modes])
    fs = scene.forces
    solution = refine_spatial_forces(
        G, w_ext, mu, codes, slips, fs.min_normal_force, fs.max_normal_force
    )
    assert solution.status == "solved", solution.reason
    return np.einsum("nij,nj->ni", frames, solution.forces)


def make_plan(scene, poses, qs, points, normals, modes, slips=None) -> dict:
    """A FORMATS.md plan: poses (N, 7), qs (N, n, L), points/normals (N, n, 3), modes
    (N, n) (the last row is forced to "fixed"), slips (N, n) world slip or None."""
    N, n = len(poses), len(scene.agents)
    steps = []
    for k in range(N):
        mode_k = ["fixed"] * n if k == N - 1 else list(modes[k])
        slip_k = [None] * n if slips is None or k == N - 1 else slips[k]
        forces = solve_forces(scene, poses[k], points[k], normals[k], mode_k, slip_k)
        steps.append(
            {
                "object_pose": list(map(float, poses[k])),
                "external_wrench": list(map(float, sv.external_wrenches(poses[k][None], scene)[0])),
                "contacts": [
                    {
                        "agent": agent.name,
                        "mode": mode_k[i],
                        "q": list(map(float, qs[k][i])),
                        "point": list(map(float, points[k][i])),
                        "normal": list(map(float, normals[k][i])),
                        "force": list(map(float, forces[i])),
                    }
                    for i, agent in enumerate(scene.agents)
                ],
            }
        )
    return {
        "format": "reconfig-plan/1",
        "scene": scene.name,
        "scene_sha256": scene.sha256,
        "dimension": 3,
        "status": "failed",
        "message": "synthetic plan (no goal)",
        "seed": 0,
        "subgoals": [],
        "steps": steps,
        "stats": {},
    }


def start_contacts(scene):
    start = np.asarray(scene.object.start)
    R = sv.quat_matrices(start[3:])
    local = sv.chart_points(scene.object.shape, np.array([a.contact for a in scene.agents]))
    normals = local / np.linalg.norm(local, axis=1, keepdims=True) @ R.T
    return start[:3] + local @ R.T, normals


@pytest.fixture(scope="module")
def rigid_plan(world):
    """The object translates and turns 5 steps; every fingertip moves with it ("fixed")."""
    scene, q0, arms = world
    start = np.asarray(scene.object.start)
    points0, normals0 = start_contacts(scene)
    tips0 = [tip_pose(arm, q) for arm, q in zip(arms, q0, strict=True)]
    poses, qs, points, normals = [], [], [], []
    q_now = q0.copy()
    for k in range(6):
        R_k = rotation(np.array([0.3, 1.0, 0.2]) / math.sqrt(1.13), 0.03 * k)
        p_k = start[:3] + k * np.array([0.001, 0.0005, 0.001])
        poses.append(np.concatenate([p_k, quaternion(R_k)]))

        def move(x, p_k=p_k, R_k=R_k):
            return p_k + R_k @ (x - start[:3])

        points.append(np.array([move(x) for x in points0]))
        normals.append(normals0 @ R_k.T)
        q_now = np.array(
            [
                reach(arm, R_k @ R, move(p), q)
                for arm, (R, p), q in zip(arms, tips0, q_now, strict=True)
            ]
        )
        qs.append(q_now)
    modes = [["fixed"] * 3] * 6
    return make_plan(scene, poses, qs, points, normals, modes)


def rolling_plan(world, rolling=True, spin=0.0, label="roll"):
    """Agent 'a' rolls (or, ``rolling=False``, slides without turning) its fingertip 4
    steps along a great circle of the resting sphere; 'b' and 'c' hold still."""
    scene, q0, arms = world
    start = np.asarray(scene.object.start)
    R_obj, r = scene.object.shape.radius, scene.agents[0].tip_radius
    points0, normals0 = start_contacts(scene)
    n0 = normals0[0]
    t = np.array([0.0, 0.0, 1.0]) - n0[2] * n0
    t /= np.linalg.norm(t)
    axis = np.cross(n0, t)  # the great circle's axis, and the rolling ball's
    R_tip, _ = tip_pose(arms[0], q0[0])
    alpha = 0.05  # rad of the contact's arc on the object per step (2.5 mm)
    turn = alpha * R_obj * (1 / r + 1 / R_obj) if rolling else 0.0  # the ball's turn
    poses, qs, points, normals, slips = [], [], [], [], []
    q_a = q0[0].copy()
    for k in range(5):
        n_k = rotation(axis, alpha * k) @ n0
        if k > 0:  # one rotation per step: rolling about the axis, spin about n_mid
            n_mid = rotation(axis, alpha * (k - 0.5)) @ n0
            R_tip = rotation(turn * axis + spin * n_mid, 1.0) @ R_tip
        q_a = reach(arms[0], R_tip, start[:3] + (R_obj + r) * n_k, q_a)
        poses.append(start.copy())
        qs.append(np.array([q_a, q0[1], q0[2]]))
        points.append(np.array([start[:3] + R_obj * n_k, points0[1], points0[2]]))
        normals.append(np.array([n_k, normals0[1], normals0[2]]))
        slip = rotation(axis, alpha * (k + 0.5)) @ t  # the fingertip slides along the circle
        slips.append([slip if label == "slide" else None, None, None])
    modes = [[label, "fixed", "fixed"]] * 5
    return make_plan(scene, poses, qs, points, normals, modes, slips)


def failed(report) -> set[str]:
    return {c.name for c in report.failures}


def verify(plan, scene):
    return verify_plan(plan, scene)


# ------------------------------------------------------------------------ valid plans


def test_valid_rigid_plan_passes_every_check(world, rigid_plan):
    scene = world[0]
    report = verify(rigid_plan, scene)
    assert report.ok, format_report(report)
    text = format_report(report)
    assert f"OK: all {len(report.checks)} checks within tolerance" in text
    # The checks really looked at something: steps moved, bodies near each other.
    assert 0 < report.check("step translation").worst <= scene.planner.max_step_translation
    assert 0.02 < report.check("step rotation").worst <= 0.05
    assert report.check("fingertip on contact").worst < 1e-9
    assert report.check("equilibrium").worst < 1e-7
    assert report.check("collision: agent-obstacle").worst < 0  # a margin, not "nothing"
    assert math.isfinite(report.check("collision: object-obstacle").worst)


def test_rolling_in_closed_form_passes_and_sliding_motion_fails_roll(world):
    scene = world[0]
    report = verify(rolling_plan(world), scene)
    assert report.ok, format_report(report)
    assert report.check("rolling kinematics").worst < 1e-5  # third-order: ~3e-6 m
    assert report.check("rolling kinematics").where.endswith("agent 'a'")
    skid = verify(rolling_plan(world, rolling=False), scene)
    assert failed(skid) == {"rolling kinematics"}, format_report(skid)
    check = skid.check("rolling kinematics")
    assert check.worst > 1e-3 and "agent 'a'" in check.where


def test_sliding_motion_labelled_slide_passes_with_forces_along_the_slip(world):
    scene = world[0]
    plan = rolling_plan(world, rolling=False, label="slide")
    report = verify(plan, scene)
    assert report.ok, format_report(report)
    assert report.check("slip direction").worst < 0  # f_t points along the slip
    # The reversed tangential force (still on the cone) opposes the slip.
    bad = copy.deepcopy(plan)
    contact = bad["steps"][1]["contacts"][0]
    f, n = np.array(contact["force"]), np.array(contact["normal"])
    f_n = f @ n
    contact["force"] = list(f_n * n - (f - f_n * n))
    assert "slip direction" in failed(verify(bad, scene))
    assert verify(bad, scene).check("slip direction").where == "step 1 (to 2), agent 'a'"


def _turned_tangential_force(contact, angle):
    """The contact's force with its tangential part turned by ``angle`` about the normal."""
    f, n = np.array(contact["force"]), np.array(contact["normal"])
    f_n = f @ n
    return list(f_n * n + rotation(n, angle) @ (f - f_n * n))


def test_sliding_force_off_the_slip_fails_slip_direction(world):
    """A sliding force on the Coulomb ray but 45 degrees off the slip fails (the old
    half-plane test accepted up to 90); one 1 degree off passes (the measured slip's
    allowance: the floor plus the normal's 0.05 rad turn per step); the residual is the
    chord ``2 mu |f_n| sin(phi / 2)`` beyond the allowance."""
    scene = world[0]
    plan = rolling_plan(world, rolling=False, label="slide")
    contact = plan["steps"][2]["contacts"][0]
    f, n = np.array(contact["force"]), np.array(contact["normal"])
    ray = scene.agents[0].friction * abs(f @ n)
    allowance = sv.SLIP_ANGLE_FLOOR + sv.SLIP_TURN_FACTOR * 0.05
    report = verify(plan, scene)
    rays = [
        scene.agents[0].friction * abs(np.dot(c["force"], c["normal"]))
        for c in (step["contacts"][0] for step in plan["steps"][:-1])
    ]
    assert report.check("slip direction").where.endswith("agent 'a'")
    # Every sliding force lies on its slip: its whole allowance is left.
    assert report.check("slip direction").worst == pytest.approx(-min(rays) * allowance, rel=1e-6)
    for angle, fails in ((math.pi / 4, True), (-math.pi / 4, True), (math.radians(1.0), False)):
        bad = copy.deepcopy(plan)
        bad["steps"][2]["contacts"][0]["force"] = _turned_tangential_force(contact, angle)
        check = verify(bad, scene).check("slip direction")
        assert check.ok != fails, check
        if fails:
            assert check.where == "step 2 (to 3), agent 'a'"
            chord = 2 * ray * math.sin(abs(angle) / 2)
            assert check.worst == pytest.approx(chord - ray * allowance, abs=1e-6)


def test_sliding_contact_that_does_not_slip_is_reported(world, rigid_plan):
    """A contact labelled "slide" whose fingertip does not move on the object has no slip
    direction: "slip direction" reports its whole tangential force (no division by 0)."""
    scene = world[0]
    plan = copy.deepcopy(rigid_plan)
    contact = plan["steps"][2]["contacts"][1]
    contact["mode"] = "slide"
    f, n = np.array(contact["force"]), np.array(contact["normal"])
    report = verify(plan, scene)
    check = report.check("slip direction")
    assert not check.ok and check.where == "step 2 (to 3), agent 'b'"
    assert check.worst == pytest.approx(np.linalg.norm(f - (f @ n) * n), rel=1e-9)
    no_slip = sv.slip_direction_excess(np.ones((1, 3)), np.ones(1), np.zeros((1, 3)), np.ones(1))
    assert no_slip[0] == pytest.approx(math.sqrt(3))


# ------------------------------------------------------------------------ corruptions


def test_moved_contact_point_fails_contact_checks(world, rigid_plan):
    scene = world[0]
    plan = copy.deepcopy(rigid_plan)
    contact = plan["steps"][2]["contacts"][1]
    contact["point"] = list(np.array(contact["point"]) + 0.002 * np.array(contact["normal"]))
    report = verify(plan, scene)
    assert failed(report) == {
        "contact on object",
        "fingertip on contact",
        "fixed kinematics",
        "equilibrium",
    }, format_report(report)
    assert report.check("contact on object").where == "step 2, agent 'b'"
    assert report.check("contact on object").worst == pytest.approx(0.002, rel=1e-6)
    assert report.check("fingertip on contact").where == "step 2, agent 'b'"
    assert "agent 'b'" in report.check("fixed kinematics").where


def test_force_outside_the_cone_fails_friction(world, rigid_plan):
    scene = world[0]
    plan = copy.deepcopy(rigid_plan)
    contact = plan["steps"][3]["contacts"][2]
    f, n = np.array(contact["force"]), np.array(contact["normal"])
    f_n = f @ n
    tangent = np.cross(n, [0.0, 0.0, 1.0])
    tangent /= np.linalg.norm(tangent)
    mu = scene.agents[2].friction
    contact["force"] = list(f_n * n + 2.0 * mu * abs(f_n) * tangent)
    report = verify(plan, scene)
    # Changing one force also unbalances the object: both, and nothing else.
    assert failed(report) == {"friction (roll/fixed)", "equilibrium"}, format_report(report)
    check = report.check("friction (roll/fixed)")
    assert check.where == "step 3, agent 'c'"
    assert check.worst == pytest.approx(mu * abs(f_n), rel=1e-9)
    assert report.check("equilibrium").where == "step 3"


def test_lower_friction_in_the_scene_fails_friction_only(world, rigid_plan):
    scene = world[0]
    f = np.array([c["force"] for c in rigid_plan["steps"][2]["contacts"]])
    n = np.array([c["normal"] for c in rigid_plan["steps"][2]["contacts"]])
    f_n = np.sum(f * n, axis=1)
    ratio = np.linalg.norm(f - f_n[:, None] * n, axis=1) / -f_n
    assert ratio[1] > 0.05  # the valid forces do use friction
    agents = list(scene.agents)
    agents[1] = dataclasses.replace(agents[1], friction=0.01)
    report = verify(rigid_plan, dataclasses.replace(scene, agents=tuple(agents)))
    assert failed(report) == {"friction (roll/fixed)"}, format_report(report)
    assert "agent 'b'" in report.check("friction (roll/fixed)").where


@pytest.mark.slow  # about 40 s: the swept check samples the flip densely
def test_joint_jump_of_a_wrist_flip_fails_joint_step_only(world, rigid_plan):
    scene, _, arms = world
    plan = copy.deepcopy(rigid_plan)
    contact = plan["steps"][2]["contacts"][2]
    q = np.array(contact["q"])
    limits = np.array(scene.agents[2].joint_limits)
    flip = q.copy()
    flip[4] = -q[4]
    for j in (3, 5):  # the spherical wrist's other solution: same fingertip pose
        flip[j] = q[j] + math.pi if q[j] + math.pi <= limits[j, 1] else q[j] - math.pi
    assert np.all((flip >= limits[:, 0]) & (flip <= limits[:, 1]))
    (R0, p0), (R1, p1) = tip_pose(arms[2], q), tip_pose(arms[2], flip)
    assert np.allclose(R0, R1, atol=1e-12) and np.allclose(p0, p1, atol=1e-12)
    contact["q"] = list(flip)
    report = verify(plan, scene)
    assert failed(report) == {"joint step"}, format_report(report)
    assert report.check("joint step").where in (
        "step 1 (to 2), agent 'c'",
        "step 2 (to 3), agent 'c'",
    )
    assert report.check("joint step").worst == pytest.approx(math.pi, abs=0.5)


def test_fingertip_spin_about_the_normal_fails_rolling_spin(world):
    scene = world[0]
    report = verify(rolling_plan(world, spin=0.03), scene)
    assert failed(report) == {"rolling spin"}, format_report(report)
    check = report.check("rolling spin")
    assert check.worst == pytest.approx(scene.agents[0].tip_radius * 0.03, rel=1e-6)
    assert "agent 'a'" in check.where


def test_rolling_labelled_fixed_fails_fixed_kinematics(world):
    scene = world[0]
    report = verify(rolling_plan(world, label="fixed"), scene)
    # The contact moves on the object (plan data) and the fingertip turns (its FK).
    assert failed(report) == {"fixed kinematics", "fixed rotation"}, format_report(report)
    assert report.check("fixed kinematics").where.endswith("agent 'a'")
    assert report.check("fixed kinematics").worst > 2e-3  # 2.5 mm on the object
    assert report.check("fixed rotation").where.endswith("agent 'a'")


def test_fixed_contact_creeping_below_the_old_tolerance_fails_fixed_kinematics(world, rigid_plan):
    """A fixed contact whose point creeps 50 um over the object in one step (within the
    old 2e-4 m kinematics tolerance, with its fingertip centre still within the IK's
    reach tolerance) fails the plan-data check of 1e-6 m."""
    scene = world[0]
    plan = copy.deepcopy(rigid_plan)
    contact = plan["steps"][3]["contacts"][0]
    n = np.array(contact["normal"])
    tangent = np.cross(n, [0.0, 0.0, 1.0])
    tangent /= np.linalg.norm(tangent)
    R = scene.object.shape.radius
    moved = np.array(contact["point"]) - np.asarray(plan["steps"][3]["object_pose"][:3])
    turned = rotation(np.cross(n, tangent), 5e-5 / R) @ moved  # 50 um along the sphere
    contact["point"] = list(np.asarray(plan["steps"][3]["object_pose"][:3]) + turned)
    contact["normal"] = list(turned / np.linalg.norm(turned))
    report = verify(plan, scene)
    assert "fixed kinematics" in failed(report), format_report(report)
    assert report.check("fixed kinematics").worst == pytest.approx(5e-5, rel=1e-3)
    assert report.check("fingertip on contact").ok
    assert report.check("contact on object").ok and report.check("contact normal").ok


def test_wrong_external_wrench_fails_external_wrench_only(world, rigid_plan):
    scene = world[0]
    plan = copy.deepcopy(rigid_plan)
    plan["steps"][4]["external_wrench"][2] += 0.1
    report = verify(plan, scene)
    assert failed(report) == {"external wrench"}, format_report(report)
    assert report.check("external wrench").where == "step 4"
    assert report.check("external wrench").worst == pytest.approx(0.1)


def test_obstacle_through_an_arm_fails_agent_obstacle(world, rigid_plan):
    scene, _, arms = world
    q = np.array(rigid_plan["steps"][3]["contacts"][1]["q"])
    origins = np.asarray(spatial_arm.frames(arms[1], jnp.asarray(q)))[:, :3, 3]
    middle = 0.5 * (origins[1] + origins[2])  # the upper arm of agent 'b'
    for obstacle in (
        sp.SphereObstacle(tuple(middle), 0.004),
        sp.BoxObstacle(tuple(middle), (0.004, 0.004, 0.004), (1.0, 0.0, 0.0, 0.0)),
    ):
        env = scene.environment
        edited = dataclasses.replace(
            scene, environment=dataclasses.replace(env, obstacles=env.obstacles + (obstacle,))
        )
        report = verify(rigid_plan, edited)
        assert failed(report) == {"collision: agent-obstacle", "swept collisions"}, format_report(
            report
        )
        check = report.check("collision: agent-obstacle")
        assert "agent 'b', obstacle 2" in check.where
        # link radius 1 cm + obstacle 4 mm around the axis point, plus the clearance
        assert check.worst == pytest.approx(scene.planner.clearance + 0.014, abs=2e-3)


def test_scene_mismatch_and_goal(world, rigid_plan):
    scene = world[0]
    plan = copy.deepcopy(rigid_plan)
    plan["steps"][0]["contacts"] = plan["steps"][0]["contacts"][::-1]
    report = verify(plan, scene)
    assert not report.check("scene identity").ok
    assert all(math.isinf(c.worst) for c in report.checks[1:])
    solved = copy.deepcopy(rigid_plan)
    solved["status"] = "solved"
    assert failed(verify(solved, scene)) == {"goal pose"}


def test_ellipsoid_and_cylinder_surface_geometry():
    rng = np.random.default_rng(0)
    ellipsoid = sp.Ellipsoid((0.08, 0.05, 0.03))
    uv = rng.uniform([-1.4, -math.pi], [1.4, math.pi], (50, 2))
    on = sv.chart_points(ellipsoid, uv)
    normals = on / np.array(ellipsoid.semi_axes) ** 2
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    for offset in (0.0, 0.003, -0.002):
        d, n = sv.surface_geometry(ellipsoid, on + offset * normals)
        assert np.allclose(d, offset, atol=1e-12) and np.allclose(n, normals, atol=1e-9)
    cylinder = sp.Cylinder(0.04, 0.1)
    p = sv.chart_points(cylinder, np.array([[0.3, 0.02], [2.0, -0.06]]))
    d, n = sv.surface_geometry(cylinder, p)
    assert np.allclose(d, 0.0, atol=1e-15) and np.allclose(n[:, 2], 0.0)
    assert sv.object_field(cylinder, np.array([0.0, 0.0, 0.07])) == pytest.approx(0.02)


def test_mesh_and_box_fields_and_segment_minimum(world):
    scene = world[0]
    pillar = scene.environment.obstacles[0]
    assert isinstance(pillar, sp.MeshObstacle)
    field = sv.mesh_field(pillar)  # the pillar: x, y within 4 cm of (0, 0.21), z in [0, 0.5]
    points = np.array([[0.0, 0.21, 0.6], [0.0, 0.21, 0.45], [0.0, 0.21, -0.02]])
    assert np.allclose(field(points), [0.1, -0.04, 0.02], atol=1e-12)
    box = sp.BoxObstacle(
        (0.1, 0.0, 0.2), (0.02, 0.03, 0.01), tuple(quaternion(rotation([0.2, -0.5, 0.7], 0.9)))
    )
    box_field = sv.box_field(box)
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0.0, 0.3, (2, 40, 3))
    t = np.linspace(0.0, 1.0, 20001)
    brute = box_field(a[:, None] + t[:, None] * (b - a)[:, None]).min(axis=1)
    found = sv.segment_field_minimum(box_field, a, b)
    # The brute force overstates the minimum by at most half a gap (1-Lipschitz field).
    slack = 0.5 / 20000 * np.linalg.norm(b - a, axis=1)
    assert np.all(found <= brute + 1e-12) and np.all(found >= brute - slack - 1e-12)


def test_torque_limits_use_the_moment_of_the_force_at_the_contact(world, rigid_plan):
    """Limits set between the old torques (``J_lin^T f``, the force at the fingertip
    centre) and the true ones (``J_c^T f``, the contact ``tip_radius`` away): the
    verifier fails the plan, and by the true excess; the same limits at the true
    torques' size pass."""
    scene, _, arms = world
    i = 1
    agent = scene.agents[i]
    true_tau, old_tau = [], []
    for step in rigid_plan["steps"]:
        contact = step["contacts"][i]
        q, f = np.array(contact["q"]), np.array(contact["force"])
        n = np.array(contact["normal"])
        J = np.asarray(spatial_arm.jacobian(arms[i], jnp.asarray(q)))
        r = -agent.tip_radius * n  # fingertip centre to contact
        true_tau.append(J[:3].T @ f + J[3:].T @ np.cross(r, f))  # wrench about the centre
        old_tau.append(J[:3].T @ f)
    true_tau, old_tau = np.abs(np.array(true_tau)), np.abs(np.array(old_tau))
    # The joint whose largest true torque most exceeds its largest old one.
    j = int(np.argmax(true_tau.max(axis=0) - old_tau.max(axis=0)))
    assert true_tau[:, j].max() - old_tau[:, j].max() > 1e-3  # the moment matters here
    limits = np.maximum(true_tau.max(axis=0), old_tau.max(axis=0)) * 1.01 + 1e-3
    limits[j] = 0.5 * (true_tau[:, j].max() + old_tau[:, j].max())
    assert np.all(old_tau <= limits)  # within the limits under the old formula
    agents = list(scene.agents)
    agents[i] = dataclasses.replace(agent, max_torque=tuple(map(float, limits)))
    forces = dataclasses.replace(scene.forces, torque_limits=True)
    limited = dataclasses.replace(scene, agents=tuple(agents), forces=forces)
    report = verify(rigid_plan, limited)
    assert failed(report) == {"torque limits"}, format_report(report)
    check = report.check("torque limits")
    assert "agent 'b'" in check.where
    assert check.worst == pytest.approx(np.max(true_tau - limits), abs=1e-9)
    agents[i] = dataclasses.replace(agent, max_torque=tuple(map(float, true_tau.max(0) + 1e-3)))
    assert verify(rigid_plan, dataclasses.replace(limited, agents=tuple(agents))).ok
