"""Plan figures and animation: the path figure, the forces figure and the GIF are written
(atomically, of the expected size and frame count), fail before drawing on a bad output
folder, draw failed plans, and plot what the plan holds (the centre path is the plan's
poses; the margin is mu (-f_n) - |f_t| recomputed here from the plan's world forces)."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from reconfig.config.loading import load_scene
from reconfig.errors import ReconfigError
from reconfig.figures.gif import frame_duration_ms
from reconfig.figures.plan_forces import draw_plan_forces, save_plan_forces_figure
from reconfig.figures.plan_path import evenly_spaced
from reconfig.planar.animation import save_plan_animation
from reconfig.planar.placement import place_agents
from reconfig.planar.plan_path import draw_plan_path, save_plan_path_figure
from tests.plan_fixtures import static_plan
from tests.scenes import obstacle_scene

MOTION = np.array([0.03, 0.03, 0.6])  # m, m, rad: start to goal of the synthetic plan


def moving_plan(folder: Path, steps: int = 12):
    """A synthetic plan that moves: the static plan of :func:`static_plan` (obstacle
    scene) with the object carried along a straight line and turned by ``MOTION``, the
    arms re-placed at their scene contacts at every step, the holding forces turned with
    the object and varied, and modes that change (agent 0 rolls in the middle third;
    agent 1 slides, on its friction cone, in the last third). Not physically valid; for
    drawing. Returns (scene with the goal at the last pose, plan document)."""
    _, scene_path, plan = static_plan(folder, steps=steps, scene_data=obstacle_scene())
    scene = load_scene(scene_path)
    start = np.asarray(scene.object.start, float)
    plan = copy.deepcopy(plan)
    for k, step in enumerate(plan["steps"]):
        s = k / max(steps - 1, 1)
        pose = start + s * MOTION
        step["object_pose"] = pose.tolist()
        c, si = math.cos(pose[2]), math.sin(pose[2])
        rotation = np.array([[c, -si], [si, c]])
        for i, (contact, placement) in enumerate(
            zip(step["contacts"], place_agents(scene, pose), strict=True)
        ):
            force = (1.0 + 0.4 * math.sin(3.0 * s + i)) * rotation @ np.asarray(contact["force"])
            mode = "fixed"
            if i == 0 and steps / 3 <= k < 2 * steps / 3:
                mode = "roll"
            if i == 1 and k >= 2 * steps / 3 and k < steps - 1:
                mode = "slide"
                n = np.asarray(placement.normal)
                t = np.array([-n[1], n[0]])
                push = -float(force @ n)
                force = -push * n + 0.6 * push * t  # on the cone: |f_t| = mu (-f_n)
            contact.update(
                mode=mode,
                q=placement.q.tolist(),
                point=placement.contact_point.tolist(),
                normal=placement.normal.tolist(),
                force=force.tolist(),
            )
    plan["subgoals"] = [start.tolist(), (start + 0.5 * MOTION).tolist(), (start + MOTION).tolist()]
    obj = dataclasses.replace(scene.object, goal=tuple((start + MOTION).tolist()))
    return dataclasses.replace(scene, object=obj), plan


@pytest.fixture(scope="module")
def moving_once(tmp_path_factory):
    return moving_plan(tmp_path_factory.mktemp("moving"), steps=12)


@pytest.fixture
def moving(moving_once):
    """(scene, a fresh copy of the 12-step moving plan)."""
    scene, plan = moving_once
    return scene, copy.deepcopy(plan)


def failed(plan: dict, reached: int) -> dict:
    plan = copy.deepcopy(plan)
    plan["steps"] = plan["steps"][:reached]
    plan["status"] = "failed"
    plan["message"] = "segment 2 (subgoal 1 -> 2): no relative velocity matrix holds the object"
    return plan


def png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as image:
        assert image.format == "PNG"
        return image.size


# ---------------------------------------------------------------------- path figure


def test_path_figure_is_written_and_scales_with_dpi(tmp_path, moving):
    scene, plan = moving
    low = save_plan_path_figure(tmp_path / "path.png", scene, plan, dpi=50)
    assert low == tmp_path / "path.png"
    high = save_plan_path_figure(tmp_path / "path-high.png", scene, plan, dpi=100)
    (w0, h0), (w1, h1) = png_size(low), png_size(high)
    assert w0 > 200 and h0 > 150 and w0 > h0  # the legend sits on the right
    assert abs(w1 - 2 * w0) <= 2 and abs(h1 - 2 * h0) <= 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["path-high.png", "path.png"]


def test_path_figure_draws_the_plan(moving):
    scene, plan = moving
    figure = Figure()
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    drawn = draw_plan_path(ax, scene, plan, instants=4)
    poses = np.array([s["object_pose"] for s in plan["steps"]])
    (path,) = [line for line in ax.lines if line.get_gid() == "centre-path"]
    np.testing.assert_allclose(path.get_xydata(), poses[:, :2])
    np.testing.assert_array_equal(drawn, [0, 4, 7, 11])
    tips = [p for p in ax.patches if p.get_gid() == "fingertip"]
    assert len(tips) == 4 * len(scene.agents)
    # Each fingertip is drawn where the plan's q puts it: tip_radius off its contact point.
    for j, tip in enumerate(tips):
        contact = plan["steps"][drawn[j // 3]]["contacts"][j % 3]
        expected = np.add(contact["point"], 0.012 * np.asarray(contact["normal"]))
        np.testing.assert_allclose(tip.center, expected, atol=1e-6)
    points = [line for line in ax.lines if line.get_gid() == "contact-point"]
    np.testing.assert_allclose(
        points[-1].get_xydata(), [c["point"] for c in plan["steps"][-1]["contacts"]]
    )
    (subgoals,) = [line for line in ax.lines if line.get_gid() == "subgoal"]
    np.testing.assert_allclose(subgoals.get_xydata(), np.array(plan["subgoals"])[:, :2])
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"object (start)", "object (goal)", "centre path", "arms at step 11"} <= set(labels)
    assert ax.get_title().startswith(f"{scene.name}: solved")
    assert ax.get_aspect() == 1.0


def test_path_figure_of_a_failed_plan(tmp_path, moving):
    scene, plan = moving
    plan = failed(plan, reached=7)
    save_plan_path_figure(tmp_path / "failed.png", scene, plan, dpi=40)
    assert png_size(tmp_path / "failed.png")[0] > 100
    figure = Figure()
    ax = figure.add_subplot()
    draw_plan_path(ax, scene, plan)
    assert "failed" in ax.get_title() and "segment 2" in ax.get_title()
    assert [p.get_gid() for p in ax.patches].count("object-last") == 1


def test_evenly_spaced_steps():
    assert evenly_spaced(1, 5).tolist() == [0]
    assert evenly_spaced(3, 5).tolist() == [0, 1, 2]
    assert evenly_spaced(101, 5).tolist() == [0, 25, 50, 75, 100]
    assert len(evenly_spaced(1000, 120)) == 120


# -------------------------------------------------------------------- forces figure


def test_forces_figure_plots_the_plan_forces(tmp_path, moving):
    scene, plan = moving
    figure = Figure()
    FigureCanvasAgg(figure)
    panels = draw_plan_forces(figure, scene, plan)
    assert len(panels) == len(scene.agents) + 1  # one per agent, then the usage panel
    axes = panels[:-1]
    for i, (ax, agent) in enumerate(zip(axes, scene.agents, strict=True)):
        force = np.array([s["contacts"][i]["force"] for s in plan["steps"]])
        n = np.array([s["contacts"][i]["normal"] for s in plan["steps"]])
        f_n = np.einsum("kj,kj->k", force, n)
        f_t = force[:, 1] * n[:, 0] - force[:, 0] * n[:, 1]  # tangent (-n_y, n_x)
        lines = {line.get_gid(): line for line in ax.lines}
        np.testing.assert_allclose(lines[f"normal:{agent.name}"].get_ydata(), -f_n)
        np.testing.assert_allclose(lines[f"tangential:{agent.name}"].get_ydata(), f_t)
        margin = lines[f"margin:{agent.name}"]
        np.testing.assert_allclose(margin.get_ydata(), agent.friction * (-f_n) - np.abs(f_t))
        np.testing.assert_array_equal(margin.get_xdata(), np.arange(len(plan["steps"])))
    # Agent 1 slides on its cone in the last third: margin zero there, shaded "slide".
    slide = [p for p in axes[1].patches if p.get_gid() == "mode:slide"]
    assert slide
    sliding = [k for k, s in enumerate(plan["steps"]) if s["contacts"][1]["mode"] == "slide"]
    margin = {line.get_gid(): line for line in axes[1].lines}[f"margin:{scene.agents[1].name}"]
    np.testing.assert_allclose(margin.get_ydata()[sliding], 0.0, atol=1e-12)
    assert [p for p in axes[0].patches if p.get_gid() == "mode:roll"]
    # The usage panel: |f_t| / (mu |f_n|) of each holding contact, gaps where it slides.
    usage_lines = {line.get_gid(): line for line in panels[-1].lines}
    largest = np.zeros(len(plan["steps"]))
    for i, agent in enumerate(scene.agents):
        force = np.array([s["contacts"][i]["force"] for s in plan["steps"]])
        n = np.array([s["contacts"][i]["normal"] for s in plan["steps"]])
        f_n = np.einsum("kj,kj->k", force, n)
        f_t = force[:, 1] * n[:, 0] - force[:, 0] * n[:, 1]
        usage = np.abs(f_t) / (agent.friction * np.abs(f_n))
        holding = np.array([s["contacts"][i]["mode"] != "slide" for s in plan["steps"]])
        holding[-1] = True  # the last step is at rest
        drawn = usage_lines[f"usage:{agent.name}"].get_ydata()
        np.testing.assert_allclose(drawn[holding], usage[holding], rtol=1e-9, atol=1e-12)
        assert np.all(np.isnan(drawn[~holding]))
        largest = np.maximum(largest, np.where(holding, usage, 0.0))
    np.testing.assert_allclose(
        usage_lines["largest usage"].get_ydata(), largest, rtol=1e-9, atol=1e-12
    )
    target_line = usage_lines["target usage"].get_ydata()
    np.testing.assert_allclose(target_line, 1.0 - scene.forces.target_margin)
    target = save_plan_forces_figure(tmp_path / "forces.png", scene, plan, dpi=50)
    width, height = png_size(target)
    assert width > 200 and height > 200


def test_forces_outside_the_cone_are_marked(moving):
    scene, plan = moving
    contact = plan["steps"][5]["contacts"][2]
    n = np.asarray(contact["normal"])
    contact["force"] = (-1.0 * n + 0.9 * np.array([-n[1], n[0]])).tolist()  # |f_t| > 0.6
    figure = Figure()
    axes = draw_plan_forces(figure, scene, plan)
    marks = {
        line.get_gid(): line for ax in axes for line in ax.lines if "outside" in str(line.get_gid())
    }
    assert list(marks) == [f"outside:{scene.agents[2].name}"]
    (mark,) = marks.values()
    np.testing.assert_allclose(mark.get_xydata(), [[5, 0.6 - 0.9]])


def test_forces_figure_of_a_failed_plan(tmp_path, moving):
    scene, plan = moving
    save_plan_forces_figure(tmp_path / "f.png", scene, failed(plan, reached=1), dpi=40)
    assert png_size(tmp_path / "f.png")[1] > 100


# ------------------------------------------------------------------------ animation


@pytest.mark.parametrize(("steps", "max_frames"), [(12, 120), (12, 5), (7, 7)])
def test_animation_frames(tmp_path, steps, max_frames, moving):
    scene, plan = moving
    plan["steps"] = plan["steps"][:steps]
    target = save_plan_animation(tmp_path / "plan.gif", scene, plan, fps=10, max_frames=max_frames)
    assert target == tmp_path / "plan.gif"
    with Image.open(target) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == min(steps, max_frames)
        assert gif.size[0] > 300 and gif.size[1] > 200
        assert gif.info.get("duration") == 100
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
        assert first.shape == last.shape and np.any(first != last)  # the object moved
    assert [p.name for p in tmp_path.iterdir()] == ["plan.gif"]


def test_animation_of_a_failed_plan(tmp_path, moving):
    scene, plan = moving
    save_plan_animation(tmp_path / "f.gif", scene, failed(plan, reached=4), max_frames=10)
    with Image.open(tmp_path / "f.gif") as gif:
        assert gif.n_frames == 4


# ---------------------------------------------------------------------- bad outputs


def test_single_step_plan_draws(tmp_path, moving):
    scene, plan = moving
    plan["steps"] = plan["steps"][:1]
    save_plan_path_figure(tmp_path / "p.png", scene, plan, dpi=30)
    save_plan_forces_figure(tmp_path / "f.png", scene, plan, dpi=30)
    save_plan_animation(tmp_path / "a.gif", scene, plan)
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == 1


def test_frame_duration():
    assert frame_duration_ms(10) == 100
    assert frame_duration_ms(15) == 70
    assert frame_duration_ms(1000) == 20


@pytest.mark.parametrize(
    "save",
    [save_plan_path_figure, save_plan_forces_figure, save_plan_animation],
    ids=["path", "forces", "animation"],
)
def test_bad_output_folder_fails_before_drawing(tmp_path, save, monkeypatch, moving):
    scene, plan = moving
    import reconfig.figures.plan_forces
    import reconfig.figures.plan_path
    import reconfig.planar.animation
    import reconfig.planar.plan_path

    def no_drawing(*args, **kwargs):
        raise AssertionError("drew before checking the output path")

    for module in (
        reconfig.figures.plan_path,
        reconfig.figures.plan_forces,
        reconfig.planar.animation,
        reconfig.planar.plan_path,
    ):
        monkeypatch.setattr(module, "plan_arrays", no_drawing, raising=False)
    with pytest.raises(ReconfigError, match="does not exist"):
        save(tmp_path / "missing" / "out.png", scene, plan)
    (tmp_path / "folder.png").mkdir()
    with pytest.raises(ReconfigError, match="is a folder"):
        save(tmp_path / "folder.png", scene, plan)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.png"]


def test_plan_for_another_scene_is_rejected(moving):
    scene, plan = moving
    plan["steps"][3]["contacts"][0]["agent"] = "nobody"
    figure = Figure()
    with pytest.raises(ReconfigError, match="one contact per scene agent"):
        draw_plan_path(figure.add_subplot(), scene, plan)
