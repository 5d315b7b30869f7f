"""Spatial scene figure and spatial plan animation: files written and decoded, drawn arm
data against an independent NumPy DH forward kinematics, frame counts, error paths."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from kernels.lie import se3
from reconfig.config.loading import load_scene
from reconfig.errors import ReconfigError
from reconfig.spatial import scene as sp
from reconfig.spatial.animation import save_plan_animation
from reconfig.spatial.plan_path import spatial_plan_arrays
from reconfig.spatial.scene_view import (
    FIGURE_SIZE,
    choose_view,
    draw_spatial_scene,
    save_scene_figure,
)
from tests.paths import ROOT

EXAMPLE = ROOT / "examples" / "spatial-sphere.toml"
STEPS = 6


# ------------------------------------------------------------------ references


def numpy_rotation(quat) -> np.ndarray:
    w, x, y, z = quat
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def numpy_origins(agent, q) -> np.ndarray:
    """(L+1, 3) frame origins by the standard DH product, written independently."""

    def rot_z(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])

    def rot_x(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])

    def shift(x, z):
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T

    T = np.eye(4)
    T[:3, :3] = numpy_rotation(agent.base[3:])
    T[:3, 3] = agent.base[:3]
    origins = [T[:3, 3].copy()]
    for (a, alpha, d, offset), angle in zip(agent.dh, q, strict=True):
        T = T @ rot_z(angle + offset) @ shift(0.0, d) @ shift(a, 0.0) @ rot_x(alpha)
        origins.append(T[:3, 3].copy())
    return np.array(origins)


def synthetic_plan(scene, q, steps: int = STEPS, status: str = "solved") -> dict:
    """A small spatial plan: the object slides from start to goal (se3.interpolate), the
    arms keep ``q``; points are the fingertip spheres' points nearest the object's centre,
    forces squeeze inwards and carry the weight; modes cycle fixed / roll / slide."""
    start = jnp.asarray(scene.object.start, jnp.float64)
    goal = jnp.asarray(scene.object.goal, jnp.float64)
    modes = ("fixed", "roll", "slide")
    plan_steps = []
    for k in range(steps):
        pose = np.asarray(se3.interpolate(start, goal, k / max(steps - 1, 1)))
        contacts = []
        for i, agent in enumerate(scene.agents):
            tip = numpy_origins(agent, q[i])[-1]
            normal = (tip - pose[:3]) / np.linalg.norm(tip - pose[:3])
            force = -2.0 * normal + [0.0, 0.0, 0.5]
            contacts.append(
                {
                    "agent": agent.name,
                    "mode": modes[(i + k) % 3],
                    "q": list(map(float, q[i])),
                    "point": list(tip - agent.tip_radius * normal),
                    "normal": list(normal),
                    "force": list(force),
                }
            )
        plan_steps.append(
            {"object_pose": list(pose), "external_wrench": [0.0] * 6, "contacts": contacts}
        )
    return {
        "format": "reconfig-plan/1",
        "scene": scene.name,
        "dimension": 3,
        "status": status,
        "message": "" if status == "solved" else "segment 1: no feasible contact forces",
        "subgoals": [list(scene.object.start), list(scene.object.goal)],
        "steps": plan_steps,
    }


# --------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def scene():
    return load_scene(EXAMPLE)


@pytest.fixture(scope="module")
def start_q(scene):
    from reconfig.spatial.placement import initial_state

    _, q = initial_state(scene)
    return np.asarray(q)


def per_agent(scene, q) -> np.ndarray:
    """(n, L) the DH arms' joints of the robots' joint vector ``q`` (J,)."""
    return np.asarray(q).reshape(len(scene.agents), -1)


@pytest.fixture(scope="module")
def plan(scene, start_q):
    return synthetic_plan(scene, per_agent(scene, start_q))


def drawn(scene, q, **kw):
    figure = Figure(figsize=FIGURE_SIZE)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot(projection="3d")
    extent = draw_spatial_scene(ax, scene, scene.object.start, q, **kw)
    return figure, ax, extent


def polygon_vertices(collection) -> np.ndarray:
    """(N, 3) world vertices of a Poly3DCollection (matplotlib keeps them in ``_faces``,
    the 3D polygons as given; there is no public getter before projection)."""
    return np.asarray(collection._faces, float).reshape(-1, 3)


def by_gid(ax, gid: str) -> list:
    return [a for a in [*ax.lines, *ax.collections] if a.get_gid() == gid]


# ------------------------------------------------------------------- scene figure


def test_arm_lines_follow_the_dh_kinematics(scene, start_q):
    figure, ax, _ = drawn(scene, start_q)
    for agent, q in zip(scene.agents, per_agent(scene, start_q), strict=True):
        links = by_gid(ax, f"arm-{agent.name}")
        origins = numpy_origins(agent, q)
        # One line per DH link of non-zero length, between consecutive frame origins.
        expected = [
            origins[i : i + 2]
            for i in range(len(agent.dh))
            if np.linalg.norm(origins[i + 1] - origins[i]) > 1e-12
        ]
        assert len(links) == len(expected) == 4
        for line, ends in zip(links, expected, strict=True):
            np.testing.assert_allclose(np.stack(line.get_data_3d(), axis=1), ends, atol=1e-9)
        # The fingertip sphere is centred at the last origin, its radius the tip radius.
        (tip,) = by_gid(ax, f"fingertip-{agent.name}")
        vertices = polygon_vertices(tip)
        distances = np.linalg.norm(vertices - numpy_origins(agent, q)[-1], axis=1)
        np.testing.assert_allclose(distances, agent.tip_radius, rtol=1e-9)
    figure.clear()


def test_object_surface_and_force_arrows_are_where_the_data_says(scene, start_q):
    forces = np.array([[-1.0, 0.0, 0.5], [0.5, -0.8, 0.5], [0.5, 0.8, 0.5]])
    figure, ax, extent = drawn(scene, start_q, forces=forces)
    (surface,) = by_gid(ax, "object")
    vertices = polygon_vertices(surface)
    centre = np.asarray(scene.object.start[:3])
    np.testing.assert_allclose(np.linalg.norm(vertices - centre, axis=1), 0.05, rtol=1e-9)
    (arrows,) = by_gid(ax, "force")
    shafts = np.asarray(arrows._segments3d)[: len(forces)]  # the shafts come first
    # Independent contact points: each fingertip's point nearest the sphere's centre.
    tips = np.stack(
        [
            numpy_origins(a, q)[-1]
            for a, q in zip(scene.agents, per_agent(scene, start_q), strict=True)
        ]
    )
    inward = (centre - tips) / np.linalg.norm(centre - tips, axis=1, keepdims=True)
    points = tips + np.array([[a.tip_radius] for a in scene.agents]) * inward
    labels = [t.get_text() for t in figure.legends[0].get_texts()]
    newtons_per_cm = float(next(t for t in labels if "1 cm" in t).split("= ")[1].split(" N")[0])
    heads = points + (0.01 / newtons_per_cm) * forces
    for shaft, tail, head in zip(shafts, points, heads, strict=True):
        ends = sorted(map(tuple, shaft))
        np.testing.assert_allclose(ends, sorted([tuple(tail), tuple(head)]), atol=1e-9)
    # The largest arrow is a readable fraction of the object (1 cm = 1, 2 or 5 x 10^k N).
    longest = np.max(np.linalg.norm(heads - points, axis=1))
    assert 0.3 * 0.05 < longest <= 1.5 * 0.05 + 1e-12
    assert [a.name for a in scene.agents] == labels[: len(scene.agents)]
    # Equal scale: the box aspect is the data span; the big table is cut, not shown whole.
    np.testing.assert_allclose(
        ax.get_box_aspect() / np.max(ax.get_box_aspect()),
        extent.span / np.max(extent.span),
        rtol=1e-6,
    )
    assert extent.span[0] < 1.0 and extent.low[2] < 0.0
    figure.clear()


def test_the_view_looks_at_the_arms_from_the_side(scene):
    view = choose_view(scene, scene.object.start[:3])
    for agent in scene.agents:
        d = np.asarray(agent.base[:2]) - np.asarray(scene.object.start[:2])
        angle = np.arctan2(d[1], d[0]) - np.radians(view.azimuth)
        assert abs(np.sin(angle)) > 0.45  # no arm along the line of sight


def test_scene_png_is_written_with_the_expected_size_and_is_not_blank(scene, start_q, tmp_path):
    out = save_scene_figure(scene, tmp_path / "start.png", start_q, dpi=60)
    assert out == tmp_path / "start.png"
    with Image.open(out) as image:
        assert image.format == "PNG"
        assert image.size == (round(FIGURE_SIZE[0] * 60), round(FIGURE_SIZE[1] * 60))
        pixels = np.asarray(image.convert("RGB"), float)
    assert pixels.std() > 20.0
    # The arms' colours are present (each agent is drawn).
    colours = {tuple(c) for c in pixels.reshape(-1, 3).astype(int)}
    assert (31, 119, 180) in colours  # tab:blue
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_scene_png_into_a_missing_folder_is_a_clear_error(scene, start_q, tmp_path):
    target = tmp_path / "missing" / "start.png"
    with pytest.raises(ReconfigError, match="does not exist"):
        save_scene_figure(scene, target, start_q)
    assert not target.parent.exists() and list(tmp_path.iterdir()) == []


def test_scene_figure_rejects_wrong_shapes(scene, start_q):
    with pytest.raises(ReconfigError, match=r"allowed: \(3, 3\)"):
        drawn(scene, start_q, forces=np.zeros((2, 3)))
    with pytest.raises(ReconfigError, match="joint values"):
        drawn(scene, start_q[:4])


# ---------------------------------------------------------------------- animation


@pytest.mark.parametrize("max_frames, expected", [(4, 4), (50, STEPS)])
def test_gif_has_one_frame_per_shown_step(scene, plan, tmp_path, max_frames, expected):
    out = save_plan_animation(
        tmp_path / "plan.gif", scene, plan, fps=10, max_frames=max_frames, dpi=40
    )
    with Image.open(out) as image:
        assert image.format == "GIF"
        assert image.n_frames == expected
        assert image.size == (round(FIGURE_SIZE[0] * 40), round(FIGURE_SIZE[1] * 40))
        assert image.info["duration"] == 100
        frames = []
        for k in range(image.n_frames):
            image.seek(k)
            frames.append(np.asarray(image.convert("RGB"), float))
    assert all(frame.std() > 20.0 for frame in frames)
    assert np.abs(frames[0] - frames[-1]).mean() > 0.1  # the object moved


def test_plan_arrays_read_the_plan_in_scene_order(scene, plan):
    data = spatial_plan_arrays(scene, plan)
    assert data.poses.shape == (STEPS, 7) and data.points.shape == (STEPS, 3, 3)
    np.testing.assert_allclose(data.poses[0], scene.object.start, atol=1e-12)
    np.testing.assert_allclose(data.poses[-1], scene.object.goal, atol=1e-9)
    assert data.modes[1, 0] == plan["steps"][1]["contacts"][0]["mode"]


@pytest.mark.parametrize("fps", [0, -5])
def test_bad_fps_is_rejected_before_drawing(scene, plan, tmp_path, fps):
    with pytest.raises(ReconfigError, match="fps"):
        save_plan_animation(tmp_path / "plan.gif", scene, plan, fps=fps)
    assert list(tmp_path.iterdir()) == []


def test_bad_max_frames_and_paths_are_rejected(scene, plan, tmp_path):
    with pytest.raises(ReconfigError, match="max_frames"):
        save_plan_animation(tmp_path / "plan.gif", scene, plan, max_frames=0)
    with pytest.raises(ReconfigError, match="does not exist"):
        save_plan_animation(tmp_path / "nope" / "plan.gif", scene, plan)
    with pytest.raises(ReconfigError, match="is a folder"):
        save_plan_animation(tmp_path, scene, plan)
    assert list(tmp_path.iterdir()) == []


def test_plans_that_do_not_match_the_scene_are_rejected(scene, plan):
    planar = dict(plan, dimension=2)
    with pytest.raises(ReconfigError, match="dimension 3"):
        spatial_plan_arrays(scene, planar)
    wrong = dict(plan, steps=[dict(plan["steps"][0], contacts=plan["steps"][0]["contacts"][:2])])
    with pytest.raises(ReconfigError, match="one contact per scene agent"):
        spatial_plan_arrays(scene, wrong)
    with pytest.raises(ReconfigError, match="no steps"):
        spatial_plan_arrays(scene, dict(plan, steps=[]))


@pytest.mark.parametrize(
    "shape",
    [sp.Ellipsoid((0.06, 0.04, 0.03)), sp.Cylinder(0.03, 0.08)],
    ids=["ellipsoid", "cylinder"],
)
def test_other_object_shapes_are_drawn_on_their_surface(scene, start_q, shape):
    other = dataclasses.replace(scene, object=dataclasses.replace(scene.object, shape=shape))
    figure, ax, _ = drawn(other, start_q)
    start = np.asarray(scene.object.start)
    R = numpy_rotation(start[3:])
    local = np.concatenate([polygon_vertices(c) for c in by_gid(ax, "object")])
    local = (local - start[:3]) @ R  # into the object frame
    if isinstance(shape, sp.Ellipsoid):
        np.testing.assert_allclose(np.sum((local / shape.semi_axes) ** 2, axis=1), 1.0)
    else:
        radial = np.hypot(local[:, 0], local[:, 1])
        on_side = np.isclose(radial, shape.radius)
        on_cap = np.isclose(np.abs(local[:, 2]), shape.length / 2) & (radial <= shape.radius)
        assert np.all(on_side | on_cap) and on_side.any() and on_cap.any()
        assert np.all(np.abs(local[:, 2]) <= shape.length / 2 + 1e-12)
    figure.clear()
