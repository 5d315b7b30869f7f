"""Spatial scenes with robots from URDF (``[[robots]]``, ``kind = "robot_tip"`` agents): a
good scene loads with the robot's joint vector, limits, initial guess and torque limits,
and every refused input is reported under its key with what is allowed, before any
planning."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

from reconfig.app.cli import main
from reconfig.config.loading import load_scene
from reconfig.errors import SceneError
from reconfig.spatial.robot_specs import RobotSpec, RobotTipSpec
from reconfig.spatial.scene import SpatialArmSpec
from tests.paths import ROOT

PANDA = ROOT / "examples" / "robots" / "panda.urdf"
JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
URDF_LIMITS = (
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
)

HEAD = """\
name = "robot-scene"
dimension = 3

[object]
shape = "sphere"
radius = 0.05
mass = 0.15
start = [0.5, 0.0, 0.30, 1.0, 0.0, 0.0, 0.0]
goal = [0.5, 0.1, 0.30, 1.0, 0.0, 0.0, 0.0]

[environment]
gravity = [0.0, 0.0, -9.81]
"""

ROBOT = """
[[robots]]
name = "panda"
urdf = "robots/panda.urdf"
base = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
"""

TIP = """
[[agents]]
name = "tip"
kind = "robot_tip"
robot = "panda"
tip_link = "panda_link8"
tip_radius = 0.01
friction = 0.8
contact = [0.0, 0.0]
"""

ARM = """
[[agents]]
name = "arm"
kind = "spatial_arm"
base = [0.35, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0]
dh = [[0.0, 1.5707963267948966, 0.10, 0.0], [0.20, 0.0, 0.0, 0.0]]
joint_limits = [[-3.0, 3.0], [-2.5, 2.5]]
tip_radius = 0.012
link_radius = 0.01
friction = 0.8
contact = [0.0, 3.0]
"""


def write(tmp_path: Path, text: str, urdf: Path | str | None = PANDA) -> Path:
    """The scene ``text`` as tmp_path/scene.toml, with ``urdf`` (a file to copy or URDF
    text) as tmp_path/robots/panda.urdf."""
    (tmp_path / "robots").mkdir(exist_ok=True)
    target = tmp_path / "robots" / "panda.urdf"
    if isinstance(urdf, Path):
        shutil.copy(urdf, target)
    elif isinstance(urdf, str):
        target.write_text(urdf)
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def robot(extra: str = "") -> str:
    return ROBOT + extra


def problems_of(tmp_path: Path, text: str, urdf: Path | str | None = PANDA) -> list[str]:
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, text, urdf))
    return info.value.problems


def assert_refused(problems: list[str], key: str, *fragments: str) -> None:
    hits = [p for p in problems if p.startswith(f"{key}:")]
    assert hits, problems
    assert any(all(f in p for f in fragments) and "allowed" in p for p in hits), hits


# ------------------------------------------------------------------------ a good scene


def test_a_robot_scene_loads_with_joints_limits_q_init_and_torques(tmp_path):
    text = (
        HEAD
        + robot(
            "q_init = { panda_joint2 = 0.4 }\n"
            "joint_limits = { panda_joint4 = [-2.5, -0.2], panda_joint1 = [-1.0, 2.0] }\n"
            "max_torque = { panda_joint1 = 87.0, panda_joint6 = 12 }\n"
        )
        + TIP
        + ARM
    )
    scene = load_scene(write(tmp_path, text))
    assert len(scene.robots) == 1
    panda = scene.robots[0]
    assert isinstance(panda, RobotSpec)
    assert panda.name == "panda" and panda.urdf == "robots/panda.urdf"
    assert panda.resolved == tmp_path / "robots" / "panda.urdf"
    assert panda.tree.joint_names == JOINTS
    assert panda.base == (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    expected = list(URDF_LIMITS)
    expected[0] = (-1.0, 2.0)
    expected[3] = (-2.5, -0.2)
    assert panda.joint_limits == tuple(expected)
    midpoints = [0.5 * (lo + hi) for lo, hi in expected]
    midpoints[1] = 0.4
    assert panda.q_init == pytest.approx(tuple(midpoints), abs=1e-15)
    assert panda.q_init[3] == pytest.approx(-1.35)
    torques = [math.inf] * 7
    torques[0], torques[5] = 87.0, 12.0
    assert panda.max_torque == tuple(torques)
    tip, arm = scene.agents
    assert tip == RobotTipSpec("tip", "panda", "panda_link8", 0.01, 0.8, (0.0, 0.0))
    assert tip.kind == "robot_tip"
    assert isinstance(arm, SpatialArmSpec)


def test_defaults_are_the_urdf_limits_their_midpoints_and_no_torque_limits(tmp_path):
    quarter = math.sqrt(0.5)
    text = HEAD + ROBOT.replace("1.0, 0.0, 0.0, 0.0]", f"{quarter}, 0.0, 0.0, {quarter}]") + TIP
    panda = load_scene(write(tmp_path, text)).robots[0]
    assert panda.joint_limits == URDF_LIMITS
    assert panda.q_init == tuple(0.5 * (lo + hi) for lo, hi in URDF_LIMITS)
    assert panda.max_torque is None
    assert math.isclose(sum(x * x for x in panda.base[3:]), 1.0, abs_tol=1e-15)


def test_a_scene_without_robots_has_none(tmp_path):
    scene = load_scene(write(tmp_path, HEAD + ARM, urdf=None))
    assert scene.robots == ()
    planar = load_scene(ROOT / "examples" / "three-arms-ellipse.toml")
    assert planar.robots == ()


# ------------------------------------------------------------------ refused inputs

# A continuous base joint, a revolute finger and a finger that mimics it, a fixed tip.
MIMIC_URDF = """<?xml version="1.0"?>
<robot name="hand">
  <link name="palm"/><link name="spin"/><link name="f1"/><link name="f2"/><link name="tip"/>
  <joint name="turn" type="continuous"><parent link="palm"/><child link="spin"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="close" type="revolute"><parent link="spin"/><child link="f1"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="follow" type="revolute"><parent link="spin"/><child link="f2"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="close" multiplier="-1" offset="0"/></joint>
  <joint name="fixed_tip" type="fixed"><parent link="f1"/><child link="tip"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/></joint>
</robot>
"""
HAND_TIP = TIP.replace('tip_link = "panda_link8"', 'tip_link = "tip"')

LOOP_URDF = """<?xml version="1.0"?>
<robot name="loop">
  <link name="a"/><link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="k" type="revolute"><parent link="b"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def test_the_mimic_urdf_loads_with_its_continuous_joint(tmp_path):
    panda = load_scene(write(tmp_path, HEAD + ROBOT + HAND_TIP, MIMIC_URDF)).robots[0]
    assert panda.tree.joint_names == ("turn", "close")
    assert panda.joint_limits == ((-math.inf, math.inf), (-1.0, 1.0))
    assert panda.q_init == (0.0, 0.0)


def test_missing_urdf_file(tmp_path):
    problems = problems_of(tmp_path, HEAD + ROBOT + TIP, urdf=None)
    assert_refused(problems, "robots[0].urdf", "no such file")


def test_missing_urdf_key(tmp_path):
    text = HEAD + ROBOT.replace('urdf = "robots/panda.urdf"\n', "") + TIP
    assert_refused(problems_of(tmp_path, text), "robots[0].urdf", "missing required key")


def test_bad_urdf_is_reported_under_its_key(tmp_path):
    problems = problems_of(tmp_path, HEAD + ROBOT + TIP, LOOP_URDF)
    hits = [p for p in problems if p.startswith("robots[0].urdf:")]
    assert hits and any("loop" in p or "no single tree" in p for p in hits), problems


def test_unknown_robot(tmp_path):
    text = HEAD + ROBOT + TIP.replace('robot = "panda"', 'robot = "kuka"')
    problems = problems_of(tmp_path, text)
    assert_refused(problems, "agents[0].robot", "'kuka'", "names no robot", "'panda'")


def test_robot_tip_without_any_robots(tmp_path):
    assert_refused(problems_of(tmp_path, HEAD + TIP), "agents[0].robot", "has none")


def test_unknown_tip_link(tmp_path):
    text = HEAD + ROBOT + TIP.replace('"panda_link8"', '"panda_hand"')
    problems = problems_of(tmp_path, text)
    assert_refused(problems, "agents[0].tip_link", "not a link", "panda_link8")


def test_two_agents_on_one_tip_link(tmp_path):
    text = HEAD + ROBOT + TIP + TIP.replace('name = "tip"', 'name = "tip2"')
    problems = problems_of(tmp_path, text)
    assert_refused(problems, "agents[1].tip_link", "already carries", "agents[0]")


def test_robot_with_no_agent(tmp_path):
    second = ROBOT.replace('name = "panda"', 'name = "idle"')
    problems = problems_of(tmp_path, HEAD + ROBOT + second + TIP)
    assert_refused(problems, "robots[1]", "'idle'", "carries no agent")


def test_duplicate_robot_names(tmp_path):
    problems = problems_of(tmp_path, HEAD + ROBOT + ROBOT + TIP)
    assert_refused(problems, "robots[1].name", "duplicate")


def test_unknown_robot_key(tmp_path):
    problems = problems_of(tmp_path, HEAD + robot("colour = 'red'\n") + TIP)
    assert_refused(problems, "robots[0].colour", "unknown key", "q_init")


def test_q_init_unknown_joint(tmp_path):
    problems = problems_of(tmp_path, HEAD + robot("q_init = { panda_joint9 = 0.1 }\n") + TIP)
    assert_refused(problems, "robots[0].q_init.panda_joint9", "unknown joint", "panda_joint7")


def test_q_init_fixed_joint(tmp_path):
    problems = problems_of(tmp_path, HEAD + robot("q_init = { panda_joint8 = 0.1 }\n") + TIP)
    assert_refused(problems, "robots[0].q_init.panda_joint8", "fixed joint", "panda_joint1")


def test_q_init_mimic_joint(tmp_path):
    text = HEAD + robot("q_init = { follow = 0.1 }\n") + HAND_TIP
    problems = problems_of(tmp_path, text, MIMIC_URDF)
    assert_refused(problems, "robots[0].q_init.follow", "mimic joint", "'close'", "turn, close")


def test_q_init_out_of_limits(tmp_path):
    problems = problems_of(tmp_path, HEAD + robot("q_init = { panda_joint4 = 0.5 }\n") + TIP)
    assert_refused(problems, "robots[0].q_init.panda_joint4", "outside", "-3.0718", "URDF")


def test_q_init_out_of_tightened_limits(tmp_path):
    extra = "q_init = { panda_joint4 = -0.1 }\njoint_limits = { panda_joint4 = [-2.5, -0.2] }\n"
    problems = problems_of(tmp_path, HEAD + robot(extra) + TIP)
    assert_refused(problems, "robots[0].q_init.panda_joint4", "outside", "tightened")


def test_q_init_not_a_number(tmp_path):
    problems = problems_of(tmp_path, HEAD + robot("q_init = { panda_joint1 = 'up' }\n") + TIP)
    assert_refused(problems, "robots[0].q_init.panda_joint1", "finite number")


def test_q_init_not_a_table(tmp_path):
    problems = problems_of(tmp_path, HEAD + robot("q_init = [0.1, 0.2]\n") + TIP)
    assert_refused(problems, "robots[0].q_init", "joint name")


def test_joint_limits_wider_than_the_urdf(tmp_path):
    extra = "joint_limits = { panda_joint2 = [-2.0, 1.0] }\n"
    problems = problems_of(tmp_path, HEAD + robot(extra) + TIP)
    assert_refused(problems, "robots[0].joint_limits.panda_joint2", "wider", "tighten")


def test_joint_limits_lower_not_below_upper(tmp_path):
    extra = "joint_limits = { panda_joint2 = [0.5, 0.5] }\n"
    problems = problems_of(tmp_path, HEAD + robot(extra) + TIP)
    assert_refused(problems, "robots[0].joint_limits.panda_joint2", "not below")


def test_max_torque_unknown_joint(tmp_path):
    problems = problems_of(tmp_path, HEAD + robot("max_torque = { elbow = 5.0 }\n") + TIP)
    assert_refused(problems, "robots[0].max_torque.elbow", "unknown joint", "panda_joint1")


@pytest.mark.parametrize("value", ["0.0", "-3.0"])
def test_max_torque_not_positive(tmp_path, value):
    extra = f"max_torque = {{ panda_joint1 = {value} }}\n"
    problems = problems_of(tmp_path, HEAD + robot(extra) + TIP)
    assert_refused(problems, "robots[0].max_torque.panda_joint1", "> 0", "N m")


@pytest.mark.parametrize(
    ("line", "key"),
    [
        ("link_radius = 0.01", "link_radius"),
        ("base = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]", "base"),
        ("dh = [[0.0, 0.0, 0.1, 0.0]]", "dh"),
        ("joint_limits = [[-1.0, 1.0]]", "joint_limits"),
    ],
)
def test_arm_keys_on_a_robot_tip_come_from_the_urdf(tmp_path, line, key):
    problems = problems_of(tmp_path, HEAD + ROBOT + TIP + line + "\n")
    assert_refused(problems, f"agents[0].{key}", "robot_tip", "URDF")


def test_unknown_robot_tip_key(tmp_path):
    problems = problems_of(tmp_path, HEAD + ROBOT + TIP + "colour = 'red'\n")
    assert_refused(problems, "agents[0].colour", "unknown key", "tip_link")


def test_unknown_agent_kind(tmp_path):
    text = HEAD + ROBOT + TIP.replace('kind = "robot_tip"', 'kind = "robot_hand"')
    problems = problems_of(tmp_path, text)
    assert_refused(problems, "agents[0].kind", "'robot_hand'", "'spatial_arm'", "'robot_tip'")


def test_missing_agent_kind(tmp_path):
    text = HEAD + ROBOT + TIP.replace('kind = "robot_tip"\n', "")
    problems = problems_of(tmp_path, text)
    assert_refused(problems, "agents[0].kind", "missing", "'robot_tip'")


def test_robots_in_a_planar_scene(tmp_path):
    planar = (ROOT / "examples" / "three-arms-ellipse.toml").read_text()
    problems = problems_of(tmp_path, planar + "\n" + ROBOT)
    assert_refused(problems, "robots", "only spatial scenes (dimension = 3) load robots")


# ------------------------------------------------------------------ the command line


def test_check_on_a_missing_urdf_exits_two_naming_the_key(tmp_path, capsys):
    code = main(["check", str(write(tmp_path, HEAD + ROBOT + TIP, urdf=None))])
    err = capsys.readouterr().err
    assert code == 2
    assert "robots[0].urdf" in err and "no such file" in err
    assert "Traceback" not in err


def test_long_lists_of_allowed_names_are_abbreviated():
    from reconfig.spatial.robot_specs import listing

    assert listing(["a", "b"]) == "a, b"
    names = [f"j{i}" for i in range(30)]
    assert listing(names) == "j0, j1, j2, j3, j4, j5, j6, j7, j8, ..., j29 (30 in all)"


def test_the_robot_examples_load_with_their_robots():
    """examples/hand-*.toml: one Panda carrying three fingertips, the object turned at
    least 60 degrees and carried 0.1 m (hand-sphere-roll: turned 50 degrees in place, the
    arm's joints held within 0.01 rad of the grasp); examples/urdf-arms-*.toml: three
    URDF arms of one fingertip each."""
    import math

    from reconfig.config.loading import load_scene
    from tests.paths import EXAMPLES

    hands = sorted(EXAMPLES.glob("hand-*.toml"))
    arms = sorted(EXAMPLES.glob("urdf-arms-*.toml"))
    assert len(hands) == 4 and len(arms) == 3
    for path in hands + arms:
        scene = load_scene(path)
        assert scene.name == path.stem and all(a.kind == "robot_tip" for a in scene.agents)
        start, goal = scene.object.start, scene.object.goal
        in_hand = path.stem == "hand-sphere-roll"
        assert math.dist(start[:3], goal[:3]) == pytest.approx(0.0 if in_hand else 0.1)
        qw = abs(sum(a * b for a, b in zip(start[3:], goal[3:], strict=True)))
        turn = 2 * math.acos(min(1.0, qw))
        if path in hands:
            (robot,) = scene.robots
            assert robot.tree.joint_names[:7] == tuple(f"panda_joint{i}" for i in range(1, 8))
            assert len(robot.tree.joint_names) == 19 and len(scene.agents) == 3
            assert turn >= math.radians(50 if in_hand else 60) - 1e-9
            if in_hand:
                widths = [upper - lower for lower, upper in robot.joint_limits[:7]]
                assert max(widths) <= 0.02 + 1e-9
        else:
            assert len(scene.robots) == 3 and turn >= math.pi / 2 - 1e-9
