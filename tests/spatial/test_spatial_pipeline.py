"""The spatial pipeline end to end through the CLI, and the spatial rollout's contact
kinematics judged by the independent checker (``reconfig.spatial.plan_checks``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from kernels.modes import FIXED, ROLL, SLIDE
from kernels.spatial import rollout as spatial_rollout
from reconfig.app.cli import main
from reconfig.config.loading import load_scene
from reconfig.spatial import model as sg
from reconfig.spatial.document import plan_document
from reconfig.spatial.placement import initial_state
from reconfig.verify import verify_plan
from tests.paths import ROOT
from tests.short_scenes import short_scene as short_scene_file

# End to end through the CLI, compiling the spatial kernels: run by .ci/run's slow pass.
pytestmark = pytest.mark.slow

EXAMPLES = ROOT / "examples"
SPHERE = EXAMPLES / "spatial-sphere.toml"
SHORT_GOAL = "goal = [-0.04, 0.0, 0.30, 0.9950041652780258, 0.09983341664682815, 0.0, 0.0]"


@pytest.fixture(scope="module")
def short_scene(tmp_path_factory) -> Path:
    """The sphere example with a goal one segment away (0.01 m and 0.2 rad)."""
    folder = tmp_path_factory.mktemp("scene")
    return short_scene_file("spatial-sphere", SHORT_GOAL, folder, "short", ["meshes/pillar.stl"])


def test_plan_verify_animate_check_and_show_a_spatial_scene(short_scene, tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", str(short_scene), "-o", str(out), "-q"]) == 0
    plan = json.loads((out / "plan.json").read_text())
    assert plan["dimension"] == 3 and plan["status"] == "solved", plan["message"]
    assert len(plan["steps"][0]["object_pose"]) == 7
    assert len(plan["steps"][0]["external_wrench"]) == 6
    contact = plan["steps"][0]["contacts"][0]
    assert len(contact["force"]) == 3 and len(contact["point"]) == 3 and len(contact["q"]) == 6
    assert (out / "meshes" / "pillar.stl").is_file()  # the folder is self-contained
    for name in ("path.png", "forces.png", "convergence.png"):
        assert Image.open(out / name).size[0] > 400
    capsys.readouterr()
    assert main(["verify", str(out / "plan.json")]) == 0
    report = capsys.readouterr().out
    assert "rolling kinematics" in report and "OK: all" in report
    gif = tmp_path / "plan.gif"
    assert main(["animate", str(out / "plan.json"), "-o", str(gif), "--max-frames", "3"]) == 0
    assert Image.open(gif).n_frames == 3
    assert main(["check", str(short_scene)]) == 0
    assert "force closure" in capsys.readouterr().out
    figure = tmp_path / "scene.png"
    assert main(["show", str(short_scene), "-o", str(figure)]) == 0
    assert np.asarray(Image.open(figure).convert("L"), float).std() > 10


def test_an_unreachable_goal_fails_with_its_reason_and_keeps_the_start(short_scene, tmp_path):
    text = short_scene.read_text().replace(
        SHORT_GOAL, "goal = [0.9, 0.0, 0.30, 1.0, 0.0, 0.0, 0.0]"
    )
    text = text.replace("max_expansions = 50000", "")
    path = short_scene.parent / "far.toml"
    path.write_text(text + "\n")
    out = tmp_path / "far"
    assert (
        main(["plan", str(path), "-o", str(out), "-q", "--set", "planner.max_expansions=200"]) == 1
    )
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "failed" and plan["message"].startswith("global planner")
    assert len(plan["steps"]) == 1  # the start, which it did reach


def _document(scene, segment, rollout, modes):
    n = len(scene.agents)
    steps = segment.poses.shape[0]
    modes_at = np.concatenate([np.asarray(modes), np.full((n, 1), FIXED)], axis=1).T
    return plan_document(
        scene,
        poses=np.asarray(segment.poses),
        contacts=jax.tree_util.tree_map(np.asarray, rollout.contacts),
        q=np.asarray(rollout.q),
        modes=modes_at,
        forces=np.zeros((steps, n, 3)),
        status="failed",
        message="kinematics only",
        seed=0,
        subgoals=np.asarray(segment.poses)[[0, -1]],
        stats={},
    )


def test_rolled_out_rolling_and_sliding_satisfy_the_independent_kinematics_checks():
    """Rolling and sliding rollouts (Montana's equations, re-projection, IK) pass the
    checker's rolling, spin and sliding checks, and fail them when mislabelled."""
    scene = load_scene(SPHERE)
    contacts, q = initial_state(scene)
    K, n = 6, len(scene.agents)
    start = np.asarray(scene.object.start)
    target = start.copy()
    target[0] += 0.006
    segment = sg.segment(scene, sg.segment_poses(start, target, K))
    rng = np.random.default_rng(3)
    turn = rng.normal(0.0, 0.04, (n, 1, 2)) * np.ones((1, K, 1))  # rad per step
    slide = rng.normal(0.0, 0.002, (n, 1, 2)) * np.ones((1, K, 1))  # m per step
    run = jax.jit(spatial_rollout.rollout, static_argnames=("ik_iterations", "substeps"))
    for X, mode, check, other in (
        (turn, ROLL, ("rolling kinematics", "rolling spin"), SLIDE),
        (slide, SLIDE, ("sliding kinematics",), ROLL),
    ):
        modes = jnp.full((n, K), mode, jnp.int32)
        rollout = run(segment, contacts, jnp.asarray(q), jnp.asarray(X), modes, ik_iterations=12)
        assert float(np.max(rollout.position_error)) < 1e-6
        checks = {
            c.name: c for c in verify_plan(_document(scene, segment, rollout, modes), scene).checks
        }
        for name in (*check, "fingertip on contact", "contact on object", "contact normal"):
            assert checks[name].ok, (name, checks[name])
        assert checks["sliding kinematics" if mode == ROLL else "rolling kinematics"].worst == 0
        mislabelled = jnp.full((n, K), other, jnp.int32)
        wrong = {
            c.name: c
            for c in verify_plan(_document(scene, segment, rollout, mislabelled), scene).checks
        }
        name = "sliding kinematics" if other == SLIDE else "rolling kinematics"
        assert not wrong[name].ok, (name, wrong[name])
        assert math.isfinite(wrong[name].worst)
