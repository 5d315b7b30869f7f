"""The one GIF writer of both worlds' animations: checks (output path, ``fps``,
``max_frames``) before any drawing, frames read from an Agg canvas and quantised to one
palette (so colours do not flicker), a looping GIF written atomically.

Times: ``fps`` frames a second; a GIF stores frame durations in centiseconds
(:func:`frame_duration_ms`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from reconfig.errors import ReconfigError
from reconfig.figures.drawing import check_output_path
from reconfig.io.atomic_files import atomic_path

__all__ = [
    "canvas_image",
    "freeze_layout",
    "frame_duration_ms",
    "one_palette",
    "plan_animation_saver",
    "write_animation",
]


def freeze_layout(figure: Figure) -> None:
    """Lay ``figure`` out once (drawing it), then keep that layout for every frame."""
    figure.canvas.draw()
    figure.set_layout_engine("none")


def canvas_image(canvas: FigureCanvasAgg) -> Image.Image:
    """What the Agg ``canvas`` holds now, as an RGB image."""
    return Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba()).convert("RGB")


def one_palette(images: Iterable[Image.Image]) -> list[Image.Image]:
    """``images`` (RGB) as palette images sharing the first one's palette (255 colours,
    median cut; no dithering), so colours do not flicker from frame to frame."""
    frames: list[Image.Image] = []
    palette = None
    for rgb in images:
        if palette is None:
            palette = rgb.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    return frames


def frame_duration_ms(fps: float) -> int:
    """A frame's duration for ``fps``, ms: a GIF stores centiseconds, and viewers slow
    frames under 20 ms down, so it is rounded to 10 ms and at least 20 ms (``fps`` over
    50 plays at 50)."""
    return max(20, 10 * round(100.0 / fps))


def write_animation(
    path: str | os.PathLike[str],
    fps: float,
    max_frames: int,
    render: Callable[[], list[Image.Image]],
) -> Path:
    """Check ``path``, ``fps`` and ``max_frames`` (:class:`ReconfigError` before any
    drawing), then write the frames ``render()`` returns as a looping GIF at ``path``,
    atomically, ``fps`` frames a second (:func:`frame_duration_ms`). Returns ``path``."""
    target = check_output_path(path, "animation")
    if not fps > 0:
        raise ReconfigError(f"fps: {fps}; allowed: a number > 0")
    if max_frames < 1:
        raise ReconfigError(f"max_frames: {max_frames}; allowed: an integer >= 1")
    frames = render()
    with atomic_path(target) as temporary:
        frames[0].save(
            temporary,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=frame_duration_ms(fps),
            loop=0,
        )
    return target


def plan_animation_saver(
    render_frames: Callable[..., tuple[list[Image.Image], object]], default_dpi: int
) -> Callable[..., Path]:
    """A world's ``save_plan_animation(path, scene, plan, fps=15, max_frames=120,
    dpi=default_dpi)``, whose frames ``render_frames(scene, plan, max_frames, dpi)``
    draws (it returns the frames and the steps they show)."""

    def save_plan_animation(
        path: str | os.PathLike[str],
        scene,
        plan: Mapping,
        fps: float = 15,
        max_frames: int = 120,
        dpi: int = default_dpi,
    ) -> Path:
        """Write the plan's animation as a looping GIF at ``path``, atomically: one
        frame per step, or ``max_frames`` evenly spaced steps when the plan has more,
        ``fps`` frames a second (rounded: :func:`frame_duration_ms`).
        :class:`ReconfigError` before drawing if ``path`` cannot be written or ``fps`` /
        ``max_frames`` are not positive. Returns ``path``."""
        return write_animation(
            path, fps, max_frames, lambda: render_frames(scene, plan, max_frames, dpi)[0]
        )

    return save_plan_animation
