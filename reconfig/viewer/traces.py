"""plotly trace dictionaries for the viewer, with their arrays packed as plotly.js typed
arrays (``{"dtype": "f4", "bdata": <base64>}``: 4 bytes a coordinate, about 5.3
characters of page, against 8 to 20 as decimal text), world frame, metres.

Every trace carries ``meta = {"kind": ..., "name": ...}``: the kinds name what a trace
draws (``"object"``, ``"obstacle"``, ``"robot"``, ``"fingertip"``, ``"goal"``,
``"contacts"``, ``"forces"``, ...), so the page's tests and users can find the bodies.
"""

from __future__ import annotations

import base64

import numpy as np
from matplotlib.colors import to_hex

from reconfig.viewer.meshes import Mesh

__all__ = ["legend_marker", "lines", "markers", "mesh", "mesh_vertices", "packed", "segments"]

COORDINATE_DTYPE = np.float32


def css(colour):
    """A matplotlib colour (``"tab:blue"``, ``"#fbe5a6"``), or a list of them, as CSS
    hex colours (plotly.js does not know matplotlib's names)."""
    if isinstance(colour, str):
        return to_hex(colour)
    return [to_hex(c) for c in colour]


def packed(values, dtype: str = "f4") -> dict:
    """``values`` as a plotly.js typed array: ``"f4"`` float32, ``"u4"`` uint32."""
    array = np.ascontiguousarray(np.asarray(values).reshape(-1), {"f4": "<f4", "u4": "<u4"}[dtype])
    return {"dtype": dtype, "bdata": base64.b64encode(array.tobytes()).decode("ascii")}


def _xyz(points: np.ndarray) -> dict:
    points = np.asarray(points, float).reshape(-1, 3)
    return {"x": packed(points[:, 0]), "y": packed(points[:, 1]), "z": packed(points[:, 2])}


def mesh_vertices(vertices: np.ndarray) -> dict:
    """The moving part of a ``mesh3d`` trace: its vertices (V, 3)."""
    return _xyz(vertices)


def mesh(
    shape: Mesh,
    colour: str,
    kind: str,
    name: str,
    opacity: float = 1.0,
    facecolor=None,
    legend: bool = True,
    visible=True,
    group: str | None = None,
    lit: bool = True,
) -> dict:
    """A ``mesh3d`` trace of one (unbatched) mesh in one colour or per face; ``lit``:
    shaded by a light above the scene (else flat colour, for the floor's layers)."""
    trace = {
        "type": "mesh3d",
        **_xyz(shape.vertices),
        "i": packed(shape.faces[:, 0], "u4"),
        "j": packed(shape.faces[:, 1], "u4"),
        "k": packed(shape.faces[:, 2], "u4"),
        "opacity": opacity,
        "flatshading": True,
        "lighting": {
            "ambient": 0.55 if lit else 1.0,
            "diffuse": 0.6 if lit else 0.0,
            "specular": 0.1 if lit else 0.0,
            "roughness": 0.8,
            "facenormalsepsilon": 0,  # millimetre faces keep their normals
            "vertexnormalsepsilon": 0,
        },
        "lightposition": {"x": 1e5, "y": -1e5, "z": 2e5},
        "hoverinfo": "name",
        "name": name,
        "showlegend": legend,
        "visible": visible,
        "meta": {"kind": kind, "name": name},
    }
    if facecolor is not None:
        trace["facecolor"] = css(list(facecolor))
    else:
        trace["color"] = css(colour)
    if group is not None:
        trace["legendgroup"] = group
    return trace


def segments(pieces: list[np.ndarray]) -> np.ndarray:
    """Polylines (each (K, 3)) joined into one (M, 3) array, NaN rows between them (a
    plotly line breaks at a gap)."""
    out = []
    for piece in pieces:
        if out:
            out.append(np.full((1, 3), np.nan))
        out.append(np.asarray(piece, float).reshape(-1, 3))
    return np.concatenate(out) if out else np.empty((0, 3))


def lines(
    points: np.ndarray, colour, width: float, kind: str, name: str, legend: bool = True, **kw
) -> dict:
    """A ``scatter3d`` polyline through ``points`` (M, 3) (NaN rows break it); ``colour``
    one colour, or one per point."""
    return {
        "type": "scatter3d",
        "mode": "lines",
        **_xyz(points),
        "line": {"color": css(colour), "width": width},
        "connectgaps": False,
        "hoverinfo": "name",
        "name": name,
        "showlegend": legend,
        "meta": {"kind": kind, "name": name},
        **kw,
    }


def markers(
    points: np.ndarray,
    colour,
    size: float,
    kind: str,
    name: str,
    symbol: str = "circle",
    legend: bool = True,
    **kw,
) -> dict:
    """A ``scatter3d`` of markers at ``points`` (M, 3); ``colour`` one or one per point."""
    return {
        "type": "scatter3d",
        "mode": "markers",
        **_xyz(points),
        "marker": {
            "color": css(colour),
            "size": size,
            "symbol": symbol,
            "line": {"color": "black", "width": 1},
        },
        "hoverinfo": "name+text",
        "name": name,
        "showlegend": legend,
        "meta": {"kind": kind, "name": name},
        **kw,
    }


def legend_marker(colour: str, name: str, kind: str = "legend") -> dict:
    """A legend entry without data (for example a contact mode's colour)."""
    return {
        "type": "scatter3d",
        "mode": "markers",
        "x": [None],
        "y": [None],
        "z": [None],
        "marker": {"color": css(colour), "size": 6, "line": {"color": "black", "width": 1}},
        "name": name,
        "hoverinfo": "skip",
        "meta": {"kind": kind, "name": name},
    }
