"""The scene figure: a valid, non-blank PNG per shipped example, written atomically; the
drawn artists match the scene (one capsule per link, one fingertip per agent, every
agent in the legend, the start outline on the object's boundary)."""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib.image
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from kernels.lie import se2
from kernels.planar import shapes as planar_shapes
from reconfig.config.loading import load_scene
from reconfig.errors import ReconfigError
from reconfig.planar import model as geometry
from reconfig.planar.placement import place_agents
from reconfig.planar.scene_view import draw_scene, save_scene_figure
from tests.paths import example_scenes

EXAMPLES = example_scenes(2)  # the planar scenes


@cache
def scene_and_placements(path: Path):
    scene = load_scene(path)
    return scene, place_agents(scene)


def drawn_axes(path: Path, forces=None):
    scene, placements = scene_and_placements(path)
    figure = Figure()
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    draw_scene(ax, scene, placements, forces=forces)
    return scene, placements, ax


def patches_with(ax, gid: str):
    return [p for p in ax.patches if p.get_gid() == gid]


def test_examples_exist():
    assert len(EXAMPLES) >= 1


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_png_is_valid_and_not_blank(path, tmp_path):
    scene, placements = scene_and_placements(path)
    target = tmp_path / "scene.png"
    dpi = 60
    written = save_scene_figure(scene, target, placements=placements, dpi=dpi)
    assert written == target
    image = matplotlib.image.imread(target)
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    assert image.shape[0] > 100 and image.shape[1] > 100
    assert image.shape[1] > image.shape[0]  # room for the legend on the right
    colours = np.unique((image[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 20
    # Atomic write: nothing but the target is left in the directory.
    assert [p.name for p in tmp_path.iterdir()] == ["scene.png"]


def test_png_size_follows_dpi(tmp_path):
    scene, placements = scene_and_placements(EXAMPLES[0])
    low = matplotlib.image.imread(
        save_scene_figure(scene, tmp_path / "a.png", placements=placements, dpi=50)
    )
    high = matplotlib.image.imread(
        save_scene_figure(scene, tmp_path / "b.png", placements=placements, dpi=100)
    )
    assert abs(high.shape[0] - 2 * low.shape[0]) <= 2
    assert abs(high.shape[1] - 2 * low.shape[1]) <= 2


def test_overwrites_atomically(tmp_path):
    scene, placements = scene_and_placements(EXAMPLES[0])
    target = tmp_path / "scene.png"
    target.write_bytes(b"old")
    save_scene_figure(scene, target, placements=placements, dpi=40)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.png"]


def test_failed_write_leaves_no_temporary(tmp_path):
    scene, placements = scene_and_placements(EXAMPLES[0])
    target = tmp_path / "taken"
    target.mkdir()  # os.replace cannot put a file over a directory
    (target / "inside").write_text("x")
    with pytest.raises(OSError):
        save_scene_figure(scene, target, placements=placements, dpi=40)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_artists_match_scene(path):
    scene, placements, ax = drawn_axes(path)
    assert len(patches_with(ax, "capsule")) == sum(len(a.links) for a in scene.agents)
    tips = patches_with(ax, "fingertip")
    assert len(tips) == len(scene.agents)
    for tip, agent, placement in zip(tips, scene.agents, placements, strict=True):
        assert tip.get_radius() == pytest.approx(agent.tip_radius)
        np.testing.assert_allclose(tip.center, placement.joints[-1])
    assert len(patches_with(ax, "friction-cone")) == len(scene.agents)
    assert len(patches_with(ax, "normal")) == len(scene.agents)
    assert len(patches_with(ax, "obstacle")) == len(scene.environment.obstacles)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    for agent in scene.agents:
        assert agent.name in labels
    for required in ("object (start)", "object (goal)", "contact normal", "friction cone"):
        assert any(label.startswith(required) for label in labels)
    assert ax.get_title() == scene.name
    assert ax.get_aspect() == 1.0


def test_capsules_are_to_scale():
    scene, placements, ax = drawn_axes(EXAMPLES[0])
    capsules = iter(patches_with(ax, "capsule"))
    for agent, placement in zip(scene.agents, placements, strict=True):
        for i, length in enumerate(agent.links):
            xy = next(capsules).get_xy()
            a, b = placement.joints[i], placement.joints[i + 1]
            d = (b - a) / np.linalg.norm(b - a)
            along = (xy - a) @ d
            across = (xy - a) @ np.array([-d[1], d[0]])
            assert along.max() - along.min() == pytest.approx(length + 2 * agent.link_radius)
            assert across.max() - across.min() == pytest.approx(2 * agent.link_radius)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_start_outline_lies_on_the_boundary(path):
    scene, _, ax = drawn_axes(path)
    (outline,) = patches_with(ax, "object-start")
    points = outline.get_xy()  # data coordinates
    assert len(points) >= 400
    shape = geometry.object_shape(scene.object.shape)
    T = jnp.asarray(scene.object.start, jnp.float64)
    distances = jax.vmap(
        lambda p: planar_shapes.signed_distance(shape, se2.inverse_transform_point(T, p))
    )(jnp.asarray(points))
    assert float(jnp.max(jnp.abs(distances))) < 1e-6


def test_limits_cover_the_drawing():
    scene, placements, ax = drawn_axes(EXAMPLES[0])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    points = [p.joints for p in placements]
    points += [np.asarray(o.vertices) for o in scene.environment.obstacles]
    for patch_gid in ("object-start", "object-goal"):
        points += [p.get_xy() for p in patches_with(ax, patch_gid)]
    points = np.concatenate(points)
    assert np.all((points[:, 0] > x0) & (points[:, 0] < x1))
    assert np.all((points[:, 1] > y0) & (points[:, 1] < y1))


def test_forces_are_drawn_with_a_scale():
    forces = [np.array([0.0, -2.0]), np.array([1.0, 1.2]), np.array([-1.0, 1.0])]
    path = next(p for p in EXAMPLES if p.stem == "three-arms-ellipse")
    scene, placements, ax = drawn_axes(path, forces=forces)
    arrows = patches_with(ax, "force")
    assert len(arrows) == len(scene.agents)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    (label,) = [t for t in labels if t.startswith("force")]
    assert "N" in label and "1 cm" in label


def test_wrong_forces_are_rejected():
    scene, placements = scene_and_placements(EXAMPLES[0])
    figure = Figure()
    ax = figure.add_subplot()
    with pytest.raises(ReconfigError, match="one \\(2,\\) world force"):
        draw_scene(ax, scene, placements, forces=[np.zeros(2)])


def test_unreachable_agent_is_marked():
    scene, placements = scene_and_placements(EXAMPLES[0])
    missed = dataclasses.replace(placements[0], reach_error=0.1)
    figure = Figure()
    ax = figure.add_subplot()
    draw_scene(ax, scene, [missed, *placements[1:]])
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"{scene.agents[0].name} (unreachable)" in labels
    first = patches_with(ax, "capsule")[0]
    assert first.get_edgecolor()[:3] == pytest.approx((1.0, 0.0, 0.0))
    assert first.get_linestyle() == "--"


def test_frictionless_contact_still_shows_its_cone():
    scene, placements = scene_and_placements(EXAMPLES[0])
    agents = tuple(dataclasses.replace(a, friction=0.0) for a in scene.agents)
    figure = Figure()
    ax = figure.add_subplot()
    draw_scene(ax, dataclasses.replace(scene, agents=agents), placements)
    assert len(patches_with(ax, "friction-cone")) == len(agents)
    rays = [line for line in ax.lines if line.get_gid() == "friction-ray"]
    assert len(rays) == len(agents)
