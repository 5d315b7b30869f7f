"""A hand on an arm end to end through the CLI (issue 15): ``examples/hand-sphere.toml``
with a goal one segment away is planned, verified, replayed, animated, checked and
shown. The plan's joints are checked here against the URDF apart from the planner:
each step's ``robots`` entry lists the URDF's movable joints in file order, and the
fingertip centres that yourdfpy's own forward kinematics puts at those joints are the
plan's contact points pushed out by the tip radius along the normals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from reconfig.app.cli import main
from tests.paths import ROOT
from tests.short_scenes import short_scene

# Compiles the spatial kernels over a 19-joint tree: run by .ci/run's slow pass.
pytestmark = pytest.mark.slow

EXAMPLES = ROOT / "examples"
SHORT_GOAL = "goal = [0.46, 0.0, 0.3, 0.9950041652780258, 0.09983341664682815, 0.0, 0.0]"


@pytest.fixture(scope="module")
def short_hand(tmp_path_factory) -> Path:
    """The hand example with a goal one segment away (0.01 m and 0.2 rad)."""
    folder = tmp_path_factory.mktemp("hand")
    return short_scene("hand-sphere", SHORT_GOAL, folder, "short-hand", ["robots/panda-hand.urdf"])


def test_a_hand_plans_verifies_replays_and_draws(short_hand, tmp_path, capsys):
    import yourdfpy

    out = tmp_path / "plan"
    assert main(["plan", str(short_hand), "-o", str(out), "-q"]) == 0
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "solved", plan["message"]
    assert (out / "robots" / "panda-hand.urdf").is_file()  # the folder is self-contained
    urdf = yourdfpy.URDF.load(str(EXAMPLES / "robots" / "panda-hand.urdf"))
    movable = [j.name for j in urdf.robot.joints if j.type != "fixed" and j.mimic is None]
    for step in plan["steps"]:
        assert all("q" not in c for c in step["contacts"])  # robot_tip: no q of its own
        (robot,) = step["robots"]
        assert robot["name"] == "panda" and robot["joints"] == movable
        urdf.update_cfg(dict(zip(robot["joints"], robot["q"], strict=True)))
        for contact in step["contacts"]:
            tip = urdf.get_transform(f"{contact['agent']}_tip")[:3, 3]
            expected = np.asarray(contact["point"]) + 0.012 * np.asarray(contact["normal"])
            np.testing.assert_allclose(tip, expected, atol=1e-4)  # the planner's reach
    capsys.readouterr()
    assert main(["verify", str(out / "plan.json")]) == 0
    assert "OK: all" in capsys.readouterr().out
    assert main(["simulate", str(out / "plan.json"), "-o", str(tmp_path / "sim")]) == 0
    gif = tmp_path / "plan.gif"
    assert main(["animate", str(out / "plan.json"), "-o", str(gif), "--max-frames", "3"]) == 0
    assert Image.open(gif).n_frames == 3
    assert main(["check", str(short_hand)]) == 0
    assert "robot 'panda' (19 joints" in capsys.readouterr().out
    figure = tmp_path / "scene.png"
    assert main(["show", str(short_hand), "-o", str(figure)]) == 0
    assert np.asarray(Image.open(figure).convert("L"), float).std() > 10
