"""``reconfig view`` end to end in a real headless browser (Debian's Chromium): a planar
plan (the committed three-arms-ellipse-obstacle plan), a short spatial plan of three DH
arms past a mesh pillar above a table, and a short hand plan (a URDF robot): the two
short ones committed in ``tests/viewer/plans`` (``python -m tests.viewer.make_plans``;
checked here to still pass ``reconfig verify``), each page written by the command line
and loaded from its file.

Each page must load without JavaScript errors and hold the scene's bodies; moving the
slider (a click on its rail) and the step keys must draw the object at the plan's pose
of the chosen step, computed here from the plan file (quaternion to rotation in NumPy),
and the contacts where ``reconfig animate`` draws them; the screenshot must not be
blank. Skips, saying so, only where no browser is installed.
"""

from __future__ import annotations

import io
import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
import tomllib
from PIL import Image

from reconfig.app.cli import main
from reconfig.config.loading import load_scene
from reconfig.figures.plan_path import plan_arrays
from reconfig.spatial.scene_view import MODE_COLOURS
from tests.paths import ROOT
from tests.viewer import browser

# Drives a browser (software WebGL): run by .ci/run's slow pass.
pytestmark = pytest.mark.slow

PLANAR = ROOT / "experiments/results/01_application/three-arms-ellipse-obstacle"
# Short plans of spatial-sphere (DH arms, a mesh pillar) and hand-sphere (the Panda's
# hand), written by ``python -m tests.viewer.make_plans``: drawn, not planned, here.
PLANS = Path(__file__).resolve().parent / "plans"
EXAMPLES = ("planar", "spatial", "hand")
LIMIT = 10_000_000  # bytes
BODY_KINDS = ("object", "goal", "obstacle", "robot", "fingertip")


@pytest.fixture(scope="module")
def chrome():
    driver = browser.start_browser()
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """``make(example)``: (plan path, scene path, page path), viewed once."""
    folder = tmp_path_factory.mktemp("viewer")
    done: dict[str, tuple[Path, Path, Path]] = {}

    def make(example: str):
        if example not in done:
            plans = PLANAR if example == "planar" else PLANS / example
            plan, scene = plans / "plan.json", plans / "scene.toml"
            page = folder / f"{example}.html"
            assert main(["view", str(plan), "-o", str(page)]) == 0
            done[example] = (plan, scene, page)
        return done[example]

    return make


# ------------------------------------------------------------- independent geometry


def _rotation(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), from its definition."""
    w, x, y, z = q
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def _xyz(trace: dict) -> np.ndarray:
    values = [[np.nan if v is None else v for v in trace[c]] for c in "xyz"]
    return np.array(values, float).T


def _one(drawn: list[dict], kind: str) -> dict:
    (trace,) = [t for t in drawn if t["kind"] == kind]
    return trace


def _check_object(top: dict, pose, drawn: list[dict]) -> None:
    """The drawn object lies on the scene's shape at the plan's ``pose``, and its frame's
    axes point along the pose's rotation."""
    shape = top["object"]
    pose = np.asarray(pose, float)
    axes = _xyz(_one(drawn, "object-axes"))
    pieces = [axes[k : k + 2] for k in range(0, len(axes), 3)]  # NaN rows between
    if top["dimension"] == 2:
        c, s = np.cos(pose[2]), np.sin(pose[2])
        R = np.array([[c, -s], [s, c]])
        rim = _xyz(_one(drawn, "object-outline"))[:, :2]
        local = (rim - pose[:2]) @ R
        a, b = shape["semi_axes"]
        np.testing.assert_allclose((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2, 1.0, atol=1e-4)
        for k, piece in enumerate(pieces):
            np.testing.assert_allclose(piece[0, :2], pose[:2], atol=1e-6)
            direction = piece[1, :2] - piece[0, :2]
            np.testing.assert_allclose(direction / np.linalg.norm(direction), R[:, k], atol=1e-5)
        return
    R = _rotation(pose[3:])
    local = (_xyz(_one(drawn, "object")) - pose[:3]) @ R
    assert shape["shape"] == "sphere"
    np.testing.assert_allclose(np.linalg.norm(local, axis=1), shape["radius"], atol=1e-5)
    assert len(pieces) == 3
    for k, piece in enumerate(pieces):
        np.testing.assert_allclose(piece[0], pose[:3], atol=1e-6)
        direction = piece[1] - piece[0]
        np.testing.assert_allclose(direction / np.linalg.norm(direction), R[:, k], atol=1e-5)


def _check_contacts(plan: dict, scene, step: int, drawn: list[dict]) -> None:
    """Contact points where ``reconfig animate`` draws them (the plan's arrays), in the
    mode colours, and each fingertip a tip radius out along the plan's normal."""
    arrays = plan_arrays(scene, plan)  # what the GIFs draw (spatial_plan_arrays adds joints)
    d = scene.dimension
    contacts = _one(drawn, "contacts")
    np.testing.assert_allclose(_xyz(contacts)[:, :d], arrays.points[step], atol=1e-6)
    colours = [MODE_COLOURS[m] for m in arrays.modes[step]]
    assert [c.lower() for c in contacts["colours"]] == [c.lower() for c in colours]
    by_name = {c["agent"]: c for c in plan["steps"][step]["contacts"]}
    for agent in scene.agents:
        (tip,) = [t for t in drawn if t["name"] == f"fingertip {agent.name}"]
        contact = by_name[agent.name]
        expected = np.asarray(contact["point"]) + agent.tip_radius * np.asarray(contact["normal"])
        if d == 2:
            centre = _xyz(tip)[0, :2]  # a disc's fan: its centre first
        else:
            centre = _xyz(tip).mean(axis=0)  # a latitude-longitude sphere's mean
        np.testing.assert_allclose(centre, expected, atol=3e-4)


def _shown(steps: int, frames: int) -> np.ndarray:
    """The steps a page (or a GIF) of at most ``frames`` frames shows, from their rule:
    evenly spaced, the first and the last included."""
    return np.unique(np.round(np.linspace(0, steps - 1, min(frames, steps))).astype(int))


def _expected_bodies(top: dict) -> dict[str, int]:
    agents = top["agents"]
    own = sum(1 for a in agents if a["kind"] != "robot_tip")
    return {
        "object": 1,
        "goal": 1,
        "obstacle": len(top.get("environment", {}).get("obstacles", [])),
        "robot": len(top.get("robots", [])) + own,
        "fingertip": len(agents),
    }


def _not_blank(png: bytes) -> None:
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), float)
    height, width, _ = image.shape
    middle = image[height // 5 : 4 * height // 5, width // 10 : 7 * width // 10]
    drawn = np.any(np.abs(middle - 255.0) > 30.0, axis=-1).mean()
    colours = len(np.unique(middle.reshape(-1, 3).astype(int), axis=0))
    assert drawn > 0.05 and colours > 50, (drawn, colours)


# ---------------------------------------------------------------------------- tests


@pytest.mark.parametrize("example", EXAMPLES)
def test_the_page_loads_without_errors_with_every_body_and_draws(example, made, chrome, tmp_path):
    plan_path, scene_path, page = made(example)
    assert page.stat().st_size < LIMIT
    browser.open_page(chrome, page)
    assert browser.errors(chrome) == []
    drawn = browser.traces(chrome)
    top = tomllib.loads(Path(scene_path).read_text())
    counts = {kind: sum(t["kind"] == kind for t in drawn) for kind in BODY_KINDS}
    assert counts == _expected_bodies(top)
    assert sum(t["kind"] == "friction-cones" and t["visible"] == "legendonly" for t in drawn) == 1
    png = chrome.get_screenshot_as_png()
    (tmp_path / f"{example}.png").write_bytes(png)
    _not_blank(png)


@pytest.mark.parametrize("example", EXAMPLES)
def test_the_slider_and_the_step_keys_draw_the_plans_pose_and_contacts(example, made, chrome):
    from selenium.webdriver.common.keys import Keys

    plan_path, scene_path, page = made(example)
    plan = json.loads(Path(plan_path).read_text())
    top = tomllib.loads(Path(scene_path).read_text())
    scene = load_scene(scene_path)
    shown = _shown(len(plan["steps"]), 120)
    browser.open_page(chrome, page)
    assert browser.page_data(chrome)["frames"][0]["step"] == 0
    assert browser.active_frame(chrome) == 0

    frame = browser.click_slider(chrome, 0.6)
    assert 0 < frame < len(shown) - 1
    browser.settle(chrome, frame)
    for key, expected in ((None, frame), (Keys.ARROW_RIGHT, frame + 1), (Keys.ARROW_LEFT, frame)):
        if key is not None:
            browser.press(chrome, key)
            browser.settle(chrome, expected)
        drawn = browser.traces(chrome)
        step = int(shown[expected])
        _check_object(top, plan["steps"][step]["object_pose"], drawn)
        _check_contacts(plan, scene, step, drawn)
        data = browser.page_data(chrome)["frames"][expected]
        assert data["step"] == step
    # The drawn pose moved with the slider: the plan's pose differs between the steps.
    first = np.asarray(plan["steps"][0]["object_pose"])
    moved = np.asarray(plan["steps"][int(shown[frame])]["object_pose"])
    assert np.linalg.norm(first - moved) > 1e-4
    assert browser.errors(chrome) == []


@pytest.mark.parametrize("example", EXAMPLES)
def test_a_viewer_frame_and_an_animate_frame_of_a_step_agree(example, made, tmp_path):
    """The page's data of a 5-frame page against ``reconfig animate``'s 5-frame GIF:
    the same steps, and at each the object pose and contact points the GIF draws."""
    plan_path, scene_path, _ = made(example)
    page = tmp_path / "five.html"
    assert main(["view", str(plan_path), "-o", str(page), "--max-frames", "5"]) == 0
    text = page.read_text()
    found = re.search(
        r'<script id="reconfig-plan-data" type="application/json">(.*?)</script>', text
    )
    data = json.loads(found.group(1))
    plan = json.loads(Path(plan_path).read_text())
    scene = load_scene(scene_path)
    _, shown = _animation(scene, plan)
    arrays = plan_arrays(scene, plan)
    assert [f["step"] for f in data["frames"]] == [int(k) for k in shown]
    assert len(shown) == 5
    for frame, k in zip(data["frames"], shown, strict=True):
        np.testing.assert_allclose(frame["object_pose"], arrays.poses[k], atol=1e-12)
        np.testing.assert_allclose(frame["object_pose"], plan["steps"][k]["object_pose"])
        np.testing.assert_allclose(frame["contacts"], arrays.points[k], atol=1e-12)


def _animation(scene, plan):
    """``reconfig animate``'s frames of the scene's world, 5 at most (80 dpi)."""
    if scene.dimension == 3:
        from reconfig.spatial.animation import render_plan_frames
    else:
        from reconfig.planar.animation import render_plan_frames
    return render_plan_frames(scene, plan, max_frames=5)


def _wait_for_frame_after(chrome, frame: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while browser.active_frame(chrome) <= frame:
        assert time.monotonic() < deadline, f"the plan did not play past frame {frame}"
        time.sleep(0.1)


def _stays(chrome) -> int:
    """The frame shown, once it has stopped changing (a pause took effect)."""
    time.sleep(1.0)
    frame = browser.active_frame(chrome)
    time.sleep(1.5)
    assert browser.active_frame(chrome) == frame, "the plan did not pause"
    return frame


def test_space_plays_the_plan_and_pauses_it(made, chrome):
    from selenium.webdriver.common.keys import Keys

    _, _, page = made("planar")
    browser.open_page(chrome, page)
    last = len(browser.page_data(chrome)["frames"]) - 1
    browser.press(chrome, Keys.SPACE)
    _wait_for_frame_after(chrome, 0)
    browser.press(chrome, Keys.SPACE)
    paused = _stays(chrome)
    assert 0 < paused < last
    browser.press(chrome, Keys.HOME)
    browser.settle(chrome, 0)
    play, pause = browser.buttons(chrome)  # plotly's own buttons do the same
    play.click()  # from the first frame: 15 frames a second, the last is seconds away
    _wait_for_frame_after(chrome, 0)
    pause.click()
    assert 0 < _stays(chrome) < last
    assert browser.errors(chrome) == []


@pytest.mark.parametrize("example", ["spatial", "hand"])
def test_the_committed_plans_still_verify(example, capsys):
    """The plans the pages are drawn from meet the model and format as the code has them
    (else: ``python -m tests.viewer.make_plans``)."""
    assert main(["verify", str(PLANS / example / "plan.json")]) == 0, capsys.readouterr().out
