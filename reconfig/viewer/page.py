"""The viewer's page: a :class:`~reconfig.viewer.plan_view.PlanView` as one
self-contained HTML file that opens offline (plotly.js embedded, no server, no network).

plotly draws the scene with WebGL and a depth buffer and gives orbit, pan and zoom,
animation frames, a slider and play/pause buttons; this module adds step keys (left and
right arrows, Home and End, space for play/pause) in a short script, and embeds the
page's data for checks as JSON in ``<script id="reconfig-plan-data"
type="application/json">``. The plot's div is ``reconfig-viewer``; ``window.
reconfigViewer`` has ``show(j)`` (go to frame ``j``), ``frame()`` and ``frames``.
"""

from __future__ import annotations

import html as markup
import json
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import plotly.io as pio

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.io.atomic_files import atomic_write_text
from reconfig.viewer.plan_view import PlanView, plan_view

__all__ = ["DIV_ID", "DATA_ID", "page_figure", "page_html", "write_plan_page"]

DIV_ID = "reconfig-viewer"
DATA_ID = "reconfig-plan-data"
FRAME_MS = 1000 // 15  # the GIF's 15 frames per second
FIELD_OF_VIEW = np.radians(45.0)  # plotly's vertical field of view
FILL = 1.0  # of the view's half height the focus sphere's radius takes at first

_KEYS = """
var gd = document.getElementById('{plot_id}');
var count = %(count)d, playing = false, current = 0;
var still = {mode: 'immediate', frame: {duration: 0, redraw: true}, transition: {duration: 0}};
// The frame shown: every frame drawn is named by its index.
gd.on('plotly_animatingframe', function (e) { current = +e.name; });
function now() { return current; }
// Plotly binds the slider to the frames, but now and then (a step just after a click on
// the slider) leaves it one frame behind: once an animation ends, move it to the frame.
function follow() {
  if (gd._fullLayout.sliders[0].active !== current) {
    Plotly.relayout(gd, {'sliders[0].active': current});
  }
}
gd.on('plotly_animated', function () { playing = false; follow(); });
gd.on('plotly_animationinterrupted', function () { playing = false; });
function animate(names, options) {
  // An animation stopped by the next one (a pause, a step) rejects its promise: expected.
  return Plotly.animate(gd, names, options).catch(function () {});
}
function show(j) {
  playing = false;
  return animate([String(Math.max(0, Math.min(count - 1, j)))], still);
}
function play() {
  var first = now() >= count - 1 ? 0 : now();
  var names = [];
  for (var j = first; j < count; j++) { names.push(String(j)); }
  playing = true;
  return animate(names, {mode: 'immediate', transition: {duration: 0},
    frame: {duration: %(frame_ms)d, redraw: true}});
}
function pause() { playing = false; return animate([null], still); }
gd.on('plotly_buttonclicked', function (e) {
  if (e.button.label === 'Play') { play(); } else if (e.button.label === 'Pause') { pause(); }
});
document.addEventListener('keydown', function (e) {
  var t = e.target && e.target.tagName;
  if (t === 'INPUT' || t === 'TEXTAREA') { return; }
  if (e.key === 'ArrowRight') { show(now() + 1); }
  else if (e.key === 'ArrowLeft') { show(now() - 1); }
  else if (e.key === 'Home') { show(0); }
  else if (e.key === 'End') { show(count - 1); }
  else if (e.key === ' ') { if (playing) { pause(); } else { play(); } }
  else { return; }
  e.preventDefault();
});
window.reconfigViewer = {show: show, play: play, pause: pause,
  frame: now, frames: count};
"""


def _camera(view: PlanView) -> dict:
    """plotly's camera (normalised scene coordinates: the box is centred at 0 and its
    longest side is 1) looking at the view's focus along its eye direction."""
    span = float(np.max(view.high - view.low))
    middle = 0.5 * (view.low + view.high)
    centre = (view.focus - middle) / span
    distance = (view.focus_radius / span) / (FILL * np.tan(0.5 * FIELD_OF_VIEW))
    eye = centre + distance * np.asarray(view.eye_direction, float)
    as_dict = lambda v: {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}  # noqa: E731
    return {"center": as_dict(centre), "eye": as_dict(eye), "up": {"x": 0, "y": 0, "z": 1}}


def page_figure(view: PlanView) -> dict:
    """The plotly figure (a dictionary: data, layout, frames) of ``view``."""
    span = view.high - view.low
    ratio = span / float(np.max(span))
    axis = lambda k, label: {  # noqa: E731
        "range": [float(view.low[k]), float(view.high[k])],
        "title": {"text": label},
        "backgroundcolor": "#f7f7f7",
        "showbackground": True,
    }
    frames = [
        {
            "name": str(j),
            "data": list(changes.values()),
            "traces": list(changes.keys()),
            "layout": {"title": {"text": f"{view.title}<br>{view.captions[j]}"}},
        }
        for j, changes in enumerate(view.frames)
    ]
    still = {
        "mode": "immediate",
        "frame": {"duration": 0, "redraw": True},
        "transition": {"duration": 0},
    }
    slider = {
        "active": 0,
        "currentvalue": {"prefix": "plan step ", "font": {"size": 13}},
        "pad": {"t": 10, "b": 10},
        "len": 0.85,
        "x": 0.1,
        "y": 0,
        "yanchor": "top",
        "steps": [
            {"method": "animate", "label": str(int(k)), "args": [[str(j)], still]}
            for j, k in enumerate(view.steps)
        ],
    }
    buttons = {
        "type": "buttons",
        "direction": "left",
        "x": 0.1,
        "xanchor": "right",
        "y": 0,
        "yanchor": "top",
        "pad": {"t": 40, "r": 10},
        "showactive": False,
        # "skip": the page's script plays and pauses (plotly's own animate buttons leave
        # the promise of a paused animation rejected and unhandled, a console error).
        "buttons": [
            {"label": "Play", "method": "skip", "args": [None]},
            {"label": "Pause", "method": "skip", "args": [None]},
        ],
    }
    layout = {
        "title": {"text": f"{view.title}<br>{view.captions[0]}", "font": {"size": 14}},
        "scene": {
            "xaxis": axis(0, "x (m)"),
            "yaxis": axis(1, "y (m)"),
            "zaxis": axis(2, "z (m)"),
            "aspectmode": "manual",
            "aspectratio": {"x": float(ratio[0]), "y": float(ratio[1]), "z": float(ratio[2])},
            "camera": _camera(view),
            "dragmode": "orbit",
            "domain": {"x": [0.0, 0.8], "y": [0.0, 1.0]},
        },
        "legend": {"x": 0.81, "xanchor": "left", "y": 1.0, "yanchor": "top"},
        "margin": {"l": 10, "r": 10, "t": 70, "b": 110},
        "paper_bgcolor": "white",
        "sliders": [slider],
        "updatemenus": [buttons],
        "uirevision": "keep",
        "annotations": [
            {
                "text": "drag: orbit, right-drag: pan, scroll: zoom; keys: \u2190 \u2192 step, "
                "Home / End, space: play / pause; legend: show or hide (friction cones)",
                "showarrow": False,
                "xref": "paper",
                "yref": "paper",
                "x": 0.0,
                "y": 1.0,
                "xanchor": "left",
                "yanchor": "bottom",
                "font": {"size": 11, "color": "#555"},
            }
        ],
    }
    return {"data": view.traces, "layout": layout, "frames": frames}


def page_html(view: PlanView) -> str:
    """The page of ``view``: one HTML document, plotly.js inside it."""
    html = pio.to_html(
        page_figure(view),
        validate=False,
        include_plotlyjs=True,
        full_html=True,
        auto_play=False,
        div_id=DIV_ID,
        default_width="100%",
        default_height="100vh",
        config={"responsive": True, "displaylogo": False, "scrollZoom": True},
        post_script=_KEYS % {"count": len(view.frames), "frame_ms": FRAME_MS},
    )
    data = json.dumps(view.data, separators=(",", ":")).replace("</", "<\\/")
    script = f'<script id="{DATA_ID}" type="application/json">{data}</script>'
    head = f"<title>{markup.escape(str(view.data.get('scene', 'plan')))}: reconfig viewer</title>"
    style = "<style>html, body {margin: 0; height: 100%; overflow: hidden;}</style>"
    html = html.replace("<head>", f'<head><meta charset="utf-8">{head}{style}', 1)
    return html.replace("</body>", f"{script}\n</body>", 1)


def write_plan_page(
    path: str | os.PathLike[str], scene: sc.Scene, plan: Mapping, max_frames: int = 120
) -> Path:
    """Write the viewer page of ``plan`` (a FORMATS.md document of ``scene``) to
    ``path`` (an ``.html`` file in an existing folder), atomically. Returns the path."""
    target = Path(path)
    if target.suffix.lower() not in (".html", ".htm"):
        raise ReconfigError(f"output {str(path)!r} must be an .html file")
    if not target.parent.is_dir():
        raise ReconfigError(f"output folder {str(target.parent)!r} does not exist; create it first")
    atomic_write_text(target, page_html(plan_view(scene, plan, max_frames)))
    return target
