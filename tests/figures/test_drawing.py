"""The shared drawing helpers and the GIF writer: the force scale (1, 2 or 5 times a
power of ten newtons per centimetre), the output-path checks, the plan reader's world
check, and one palette for every GIF frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from reconfig.errors import ReconfigError
from reconfig.figures.drawing import check_output_path, force_scale, mode_table, nice_ceiling
from reconfig.figures.gif import one_palette, write_animation
from reconfig.figures.plan_path import plan_arrays


@pytest.mark.parametrize(
    ("x", "expected"), [(1.0, 1.0), (1.5, 2.0), (3.0, 5.0), (7.0, 10.0), (0.012, 0.02)]
)
def test_nice_ceiling(x, expected):
    assert nice_ceiling(x) == pytest.approx(expected)


@pytest.mark.parametrize("length", [0.7, 1.5])  # the planar and the spatial arrow length
def test_force_scale_makes_the_largest_arrow_a_readable_length(length):
    size, largest = 0.05, 3.0
    metres_per_newton, label = force_scale(largest, size, length)
    newtons_per_cm = 0.01 / metres_per_newton
    mantissa = newtons_per_cm / 10.0 ** math.floor(math.log10(newtons_per_cm))
    assert any(mantissa == pytest.approx(m) for m in (1.0, 2.0, 5.0))
    assert 0.4 * length * size < largest * metres_per_newton <= length * size + 1e-12
    assert label == f"force on object (1 cm = {newtons_per_cm:g} N)"


@pytest.mark.parametrize("largest", [0.0, float("nan")])
def test_force_scale_of_no_force(largest):
    assert force_scale(largest, 0.05, 0.7) == (0.0, "force on object (all zero)")


def test_output_path_checks(tmp_path):
    assert check_output_path(tmp_path / "a.png") == tmp_path / "a.png"
    with pytest.raises(ReconfigError, match="does not exist"):
        check_output_path(tmp_path / "missing" / "a.png")
    with pytest.raises(ReconfigError, match="the animation .* is a folder"):
        check_output_path(tmp_path, "animation")


def test_mode_table_pads_the_names():
    assert mode_table(["a", "left"], ["roll", "fixed"]) == "a     roll\nleft  fixed"


def test_plan_of_another_world_is_rejected():
    class Scene:
        dimension = 2

    with pytest.raises(ReconfigError, match="got a dimension 3 plan for a dimension 2 scene"):
        plan_arrays(Scene(), {"dimension": 3, "steps": []})


def test_gif_frames_share_one_palette_and_loop(tmp_path):
    rgb = [np.zeros((8, 8, 3), np.uint8) for _ in range(3)]
    for k, frame in enumerate(rgb):
        frame[:, : 2 + 2 * k] = (200, 30 * k, 10)
    frames = one_palette(Image.fromarray(a) for a in rgb)
    assert all(f.mode == "P" and f.getpalette() == frames[0].getpalette() for f in frames)
    target = write_animation(tmp_path / "a.gif", 10, 3, lambda: frames)
    with Image.open(target) as gif:
        assert gif.n_frames == 3 and gif.info["duration"] == 100 and gif.info["loop"] == 0
    with pytest.raises(ReconfigError, match="fps"):
        write_animation(tmp_path / "b.gif", 0, 3, lambda: frames)
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]
