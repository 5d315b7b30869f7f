"""What the viewer shows of a plan, in either world (:class:`PlanView`): the data each
world's ``plan_view`` module builds and the page draws.

Frames are the steps ``reconfig animate`` shows (:func:`reconfig.figures.plan_path.
evenly_spaced` with the same ``max_frames``), so frame ``j`` of the viewer and frame
``j`` of the GIF are the same plan step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from reconfig.figures.drawing import step_heading

__all__ = ["Timeline", "PlanView", "mode_line", "page_data", "timeline"]


@dataclass(frozen=True)
class PlanView:
    """A plan ready for the page (world frame, metres)."""

    title: str
    """The plan's title (scene, status, steps; a failed plan's message)."""
    traces: list[dict]
    """plotly trace dictionaries at frame 0, each with ``meta = {"kind", "name"}``."""
    frames: list[dict[int, dict]]
    """Per frame, the changed data of each moving trace (by index into ``traces``)."""
    captions: list[str]
    """Per frame, the step heading and each contact's mode."""
    steps: np.ndarray
    """(F,) the plan step each frame shows."""
    low: np.ndarray
    """(3,) the low corner of the box shown, m."""
    high: np.ndarray
    """(3,) the high corner, m."""
    focus: np.ndarray
    """(3,) where the camera looks at first: the object and its contacts, m."""
    focus_radius: float
    """m, the radius about ``focus`` the first view should hold."""
    eye_direction: np.ndarray
    """(3,) unit world vector from ``focus`` towards the first camera."""
    data: dict = field(default_factory=dict)
    """What the page embeds for checks (``<script id="reconfig-plan-data">``): per frame
    the step, the plan's object pose, the contact points and modes and the fingertip
    centres drawn; the trace indices by kind; the force scale."""


def mode_line(names, modes) -> str:
    """``"a: fixed, b: roll"``: each agent's contact mode."""
    return ", ".join(f"{n}: {m}" for n, m in zip(names, modes, strict=True))


@dataclass(frozen=True)
class Timeline:
    """A world's traces put in page order: the still ones, then the moving ones."""

    traces: list[dict]
    """Every trace at frame 0."""
    frames: list[dict[int, dict]]
    """Per frame, each moving trace's changed data, by index into ``traces``."""
    captions: list[str]
    """Per frame, the step heading and each contact's mode."""
    kinds: dict[str, list[int]]
    """The trace indices of each ``meta["kind"]``."""


def timeline(
    still: list[dict],
    moving: Sequence[tuple[dict, Callable[[int], dict]]],
    shown: np.ndarray,
    names: Sequence[str],
    modes: Sequence[Sequence[str]],
    failed: bool,
) -> Timeline:
    """The page's traces, frames and captions from the ``still`` traces and the ``moving``
    ones (each with the function giving its data at frame ``j``); ``shown`` (F,) the plan
    steps the frames show, ``modes`` each step's contact modes (S, n), ``failed`` whether
    the plan failed."""
    traces = still + [trace for trace, _ in moving]
    first = len(still)
    frames = [
        {first + t: change(j) for t, (_, change) in enumerate(moving)} for j in range(len(shown))
    ]
    last = len(modes) - 1
    captions = [
        f"{step_heading(int(k), last, failed)}: {mode_line(names, modes[k])}" for k in shown
    ]
    kinds: dict[str, list[int]] = {}
    for index, trace in enumerate(traces):
        kinds.setdefault(trace["meta"]["kind"], []).append(index)
    return Timeline(traces, frames, captions, kinds)


def page_data(
    scene,
    plan,
    data,
    shown: np.ndarray,
    kinds: dict[str, list[int]],
    points: np.ndarray,
    fingertips: np.ndarray,
    forces: np.ndarray,
    metres_per_newton: float,
    tip_radii: Sequence[float],
) -> dict:
    """What the page embeds for checks (``PlanView.data``), the same in both worlds:
    ``data`` the plan's arrays (``reconfig.figures.plan_path.PlanArrays``), ``shown``
    (F,) the steps of the frames, ``kinds`` the trace indices by kind, and per frame the
    drawn contact ``points``, ``fingertips`` centres and ``forces`` (F, n, d), m and N."""
    return {
        "format": "reconfig-viewer/1",
        "scene": scene.name,
        "dimension": scene.dimension,
        "status": plan.get("status"),
        "plan_steps": data.steps,
        "metres_per_newton": metres_per_newton,
        "traces": kinds,
        "frames": [
            {
                "step": int(k),
                "object_pose": data.poses[k].tolist(),
                "contacts": points[j].tolist(),
                "modes": list(data.modes[k]),
                "fingertips": fingertips[j].tolist(),
                "forces": forces[j].tolist(),
            }
            for j, k in enumerate(shown)
        ],
        "agents": [agent.name for agent in scene.agents],
        "tip_radii": [float(r) for r in tip_radii],
    }
