"""Drawing helpers both worlds' figures use: colours per agent, force arrows and their
scale, legends, equal-aspect limits and figure sizing (planar), step captions,
free-standing figures and atomic PNG writing, output-path checks.

Units: world metres for coordinates, newtons for forces, inches for figure sizes. No
global matplotlib backend is touched: figures are free-standing ``Figure`` objects
rendered through ``FigureCanvasAgg``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerPatch
from matplotlib.patches import FancyArrowPatch, Polygon

from reconfig.errors import ReconfigError
from reconfig.io.atomic_files import atomic_path

__all__ = [
    "ARM_COLOURS",
    "ArrowLegendHandler",
    "add_polygon",
    "arm_colour",
    "arrow",
    "check_output_path",
    "figure_size",
    "force_arrow",
    "force_scale",
    "free_figure",
    "legend_beside",
    "legend_outside",
    "mode_table",
    "nice_ceiling",
    "plot_faint_path",
    "plot_markers",
    "plot_subgoal_marks",
    "set_limits",
    "step_heading",
    "write_png",
]

# ------------------------------------------------------------------------ colours

ARM_COLOURS = (
    "tab:blue",
    "tab:orange",
    "tab:purple",
    "tab:brown",
    "tab:olive",
    "tab:cyan",
    "tab:pink",
    "tab:gray",
)
"""One colour per agent, in scene order (cycled)."""
OBSTACLE_FACE, OBSTACLE_EDGE = "#a6a6a6", "#5f5f5f"
OBJECT_FACE, OBJECT_EDGE = "#fbe5a6", "#9a6f12"
FORCE_COLOUR = "#c2185b"
PATH_COLOUR = "#37474f"  # the object centre's path and the subgoals
FAILED_COLOUR = "#d32f2f"  # where a failed plan stopped

HALO = [patheffects.withStroke(linewidth=3.5, foreground="white")]  # legible on any fill
ARROW_STYLE = dict(arrowstyle="-|>", shrinkA=0.0, shrinkB=0.0)


def arm_colour(k: int) -> str:
    """The colour of the ``k``-th agent in scene order."""
    return ARM_COLOURS[k % len(ARM_COLOURS)]


# ------------------------------------------------------------------ force scale


def nice_ceiling(x: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is >= ``x > 0``."""
    exponent = math.floor(math.log10(x))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        value = mantissa * 10.0**exponent
        if value >= x * (1.0 - 1e-12):
            return value
    return 10.0 ** (exponent + 1)  # pragma: no cover


def force_scale(largest: float, size: float, length: float) -> tuple[float, str]:
    """(m per N, legend label) for arrows of forces up to ``largest`` N on an object of
    ``size`` m: the largest arrow is about ``length * size`` m long, the scale rounded to
    1, 2 or 5 times a power of ten newtons per centimetre ("1 cm = 2 N")."""
    if not largest > 0.0:
        return 0.0, "force on object (all zero)"
    newtons_per_cm = nice_ceiling(largest / (100.0 * length * size))
    return 0.01 / newtons_per_cm, f"force on object (1 cm = {newtons_per_cm:g} N)"


# ------------------------------------------------------------- planar artists


def arrow(tail, head, colour, width: float, head_size: float, zorder: float, **kw):
    """A 2D arrow ``tail -> head`` (data coordinates, m), line ``width`` pt, head
    ``head_size`` pt."""
    return FancyArrowPatch(
        tuple(tail),
        tuple(head),
        color=colour,
        linewidth=width,
        mutation_scale=head_size,
        zorder=zorder,
        **ARROW_STYLE,
        **kw,
    )


def force_arrow(tail, head, label: str) -> FancyArrowPatch:
    """The arrow of a force on the object, from its contact point ``tail`` to ``head``
    (m, the force times the figure's scale)."""
    return arrow(
        tail, head, FORCE_COLOUR, 2.0, 12.0, 8.0, gid="force", label=label, path_effects=HALO
    )


def add_polygon(ax: Axes, vertices, **style) -> Polygon:
    """The closed polygon of ``vertices`` (N, 2) m, added to ``ax`` with ``style``."""
    patch = Polygon(vertices, closed=True, **style)
    ax.add_patch(patch)
    return patch


class ArrowLegendHandler(HandlerPatch):
    """Draws a :class:`FancyArrowPatch` legend handle as a short horizontal arrow."""

    def create_artists(
        self, legend, orig_handle, xdescent, ydescent, width, height, fontsize, trans
    ):
        y = 0.5 * height - ydescent
        arrow = FancyArrowPatch(
            (-xdescent, y),
            (-xdescent + width, y),
            color=orig_handle.get_edgecolor(),
            linewidth=orig_handle.get_linewidth(),
            mutation_scale=0.8 * fontsize,
            transform=trans,
            **ARROW_STYLE,
        )
        return [arrow]


def plot_faint_path(ax: Axes, points, zorder: float):
    """The whole path of the object's centre, ``points`` (N, 2 or 3) m, as a faint
    dotted line (an animation's still backdrop)."""
    return ax.plot(
        *np.asarray(points).T,
        color=PATH_COLOUR,
        linewidth=1.0,
        linestyle=":",
        alpha=0.6,
        zorder=zorder,
        gid="plan-path",
    )


def plot_markers(
    ax: Axes, points, marker: str, size: float, face, edge, edge_width, zorder: float, **kw
):
    """Markers without a line at ``points`` (N, 2 or 3) m, or at one point (2,): face
    and edge colours, ``size`` and ``edge_width`` in pt (``edge_width`` None: the
    default)."""
    if edge_width is not None:
        kw["markeredgewidth"] = edge_width
    return ax.plot(
        *np.asarray(points).T,
        linestyle="none",
        marker=marker,
        markersize=size,
        markerfacecolor=face,
        markeredgecolor=edge,
        zorder=zorder,
        **kw,
    )


def plot_subgoal_marks(ax: Axes, points, zorder: float):
    """Small white diamonds at the subgoals' centres ``points`` (M, 2 or 3) m."""
    return plot_markers(ax, points, "D", 4.0, "white", PATH_COLOUR, None, zorder, gid="subgoal")


# ------------------------------------------------------------------------ legends


def legend_beside(ax: Axes, handles: list) -> None:
    """``handles`` as ``ax``'s legend, outside the axes on the right (arrows drawn as
    arrows)."""
    ax.legend(
        handles=handles,
        labels=[h.get_label() for h in handles],
        handler_map={FancyArrowPatch: ArrowLegendHandler()},
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0.0,
        fontsize="small",
        frameon=False,
    )


def legend_outside(figure: Figure, handles: list) -> None:
    """``handles`` as the figure's legend, outside the axes, upper right (3D figures)."""
    figure.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)


# --------------------------------------------------------------- planar layout

MARGIN = 0.06  # of the larger span of a planar drawing, on every side
AXES_WIDTH = 6.0  # in, for a landscape drawing
AXES_MIN, AXES_MAX = 3.5, 7.5  # in, either side of the axes
LEGEND_WIDTH = 2.4  # in


def set_limits(ax: Axes, points: Sequence[np.ndarray], min_span: float = 1e-3) -> None:
    """Equal-aspect limits covering ``points`` (each (..., 2) m) with a :data:`MARGIN`
    of their larger span (at least ``min_span`` m), axis labels and a light grid."""
    points = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in points])
    low, high = points.min(axis=0), points.max(axis=0)
    margin = MARGIN * max(float(np.max(high - low)), min_span)
    ax.set_xlim(low[0] - margin, high[0] + margin)
    ax.set_ylim(low[1] - margin, high[1] + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, color="#e6e6e6", linewidth=0.6, zorder=0.0)
    ax.set_axisbelow(True)


def figure_size(ax: Axes, legend_width: float = LEGEND_WIDTH) -> tuple[float, float]:
    """Figure size (in) for ``ax``'s equal-aspect limits, with ``legend_width`` in for
    the legend on the right."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    aspect = (y1 - y0) / (x1 - x0)
    height = min(max(AXES_WIDTH * aspect, AXES_MIN), AXES_MAX)
    width = min(max(height / aspect, AXES_MIN), AXES_MAX)
    return width + legend_width + 0.8, height + 0.9


# ---------------------------------------------------------------- step captions


def step_heading(k: int, last: int, failed: bool) -> str:
    """``"step k / last"``, marked where a failed plan stopped."""
    status = "  (last reached)" if failed and k == last else ""
    return f"step {k} / {last}{status}"


def mode_table(names: Sequence[str], modes: Sequence[str]) -> str:
    """One line per agent: its name, padded, and its contact mode."""
    width = max(len(name) for name in names)
    return "\n".join(f"{name:<{width}}  {mode}" for name, mode in zip(names, modes, strict=True))


# ------------------------------------------------------------------------ outputs


def check_output_path(path: str | os.PathLike[str], what: str = "figure") -> Path:
    """``path`` as a Path if a file can be written there (its folder exists and is a
    writable folder; the path is not a folder), else :class:`ReconfigError`. Called
    before drawing, so a bad path fails fast."""
    target = Path(path)
    folder = target.parent
    if not folder.is_dir():
        raise ReconfigError(
            f"cannot write the {what} {target}: the folder {folder} does not exist; "
            "allowed: a file in an existing folder"
        )
    if target.is_dir():
        raise ReconfigError(f"cannot write the {what} {target}: it is a folder; allowed: a file")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ReconfigError(f"cannot write the {what} {target}: the folder is not writable")
    return target


@contextmanager
def free_figure(**kwargs) -> Iterator[Figure]:
    """A free-standing ``Figure(**kwargs)`` on an Agg canvas (``figure.canvas``),
    cleared on leaving (there is no pyplot state to close)."""
    figure = Figure(**kwargs)
    FigureCanvasAgg(figure)
    try:
        yield figure
    finally:
        figure.clear()


def write_png(figure: Figure, path: str | os.PathLike[str], dpi: int) -> Path:
    """Write ``figure`` as a PNG at ``path``, atomically (a temporary file beside it,
    then a rename), at ``dpi`` dots per inch. Returns ``path`` as a Path."""
    with atomic_path(path) as temporary:
        figure.savefig(temporary, format="png", dpi=dpi)
    return Path(path)
