"""The plan-forces figure: per agent, the contact force along the plan in the contact
frame, its friction-cone margin, and the contact mode.

One panel per agent (rows, sharing the step axis): the normal force magnitude
``-f_n`` (N, positive when the agent pushes), the tangential force ``f_t`` (N), and the
friction-cone margin ``mu (-f_n) - |f_t|`` (N; >= 0 inside the cone, zero on its edge, so
zero for a sliding contact by construction), against the step index. With ``force`` the
plan's world force on the object and ``n`` the outward normal, ``f_n = force . n`` and
``f_t = force . t`` with ``t = (-n_y, n_x)`` (counter-clockwise); ``mu`` is the agent's
``friction``. The background is shaded by the contact's mode over ``[k, k + 1]``, the
motion from step ``k`` to the next (fixed / roll / slide). Steps outside the cone (a
margin below minus a millionth of the largest force, so that solver round-off is not
marked) get a red cross. Lines carry ``gid`` ``"normal:<agent>"``,
``"tangential:<agent>"``, ``"margin:<agent>"`` and ``"outside:<agent>"``, the bands
``"mode:<mode>"``.

A last panel shows the holding margin along the plan (MODEL.md §4): each holding
(fixed or rolling) contact's friction usage ``|f_t| / (mu |f_n|)`` (gid
``"usage:<agent>"``; gaps where the contact slides), the step's largest one (gid
``"largest usage"``; 1 minus it is the step's ``min_margin``) and the usage that
``forces.target_margin`` aims at, ``1 - target`` (gid ``"target usage"``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from reconfig.config import scene as sc
from reconfig.figures.drawing import check_output_path, free_figure, write_png
from reconfig.figures.plan_path import plan_arrays, plan_title
from reconfig.forces.holding_margin import world_friction_usages

__all__ = ["contact_frame_forces", "draw_plan_forces", "save_plan_forces_figure"]

MODE_COLOURS = {"fixed": "#f2f2f2", "roll": "#cfe2f3", "slide": "#fbd3bd"}
NORMAL_COLOUR, TANGENTIAL_COLOUR, MARGIN_COLOUR = "#1f4e9a", "#e07b00", "#2e7d32"
OUTSIDE_COLOUR = "#d32f2f"
MARGIN_TOLERANCE = 1e-6  # of the largest force: a margin below -this is outside the cone


def contact_frame_forces(forces: np.ndarray, normals: np.ndarray):
    """``(f_n, f_t)``, each of ``forces.shape[:-1]``: the world forces (..., 2) along the
    outward normals (..., 2) and along the tangents ``(-n_y, n_x)``, N. Spatial forces
    (..., 3): ``f_t`` is the tangential part's magnitude (>= 0)."""
    forces = np.asarray(forces, float)
    normals = np.asarray(normals, float)
    f_n = np.sum(forces * normals, axis=-1)
    if forces.shape[-1] == 3:
        return f_n, np.linalg.norm(forces - f_n[..., None] * normals, axis=-1)
    f_t = forces[..., 1] * normals[..., 0] - forces[..., 0] * normals[..., 1]
    return f_n, f_t


def _mode_bands(ax: Axes, modes: np.ndarray) -> None:
    """Shade ``[k, k + 1]`` by ``modes[k]`` for every step but the last (the last step's
    mode has no motion after it); runs of one mode are one band."""
    k = 0
    while k < len(modes) - 1:
        end = k + 1
        while end < len(modes) - 1 and modes[end] == modes[k]:
            end += 1
        ax.axvspan(
            k,
            end,
            facecolor=MODE_COLOURS.get(modes[k], "white"),
            edgecolor="none",
            zorder=0.0,
            gid=f"mode:{modes[k]}",
        )
        k = end


def draw_plan_forces(figure: Figure, scene: sc.Scene, plan: Mapping) -> list[Axes]:
    """Draw the forces figure of ``plan`` (a FORMATS.md plan document for ``scene``) on
    ``figure``: one panel per agent, in scene order. Returns the panels."""
    data = plan_arrays(scene, plan)
    f_n, f_t = contact_frame_forces(data.forces, data.normals)
    steps = np.arange(data.steps)
    agents = scene.agents
    ratios = [1.0] * len(agents) + [USAGE_PANEL_RATIO]
    panels = figure.subplots(len(agents) + 1, 1, sharex=True, squeeze=False, height_ratios=ratios)[
        :, 0
    ].tolist()
    axes, usage_axes = panels[:-1], panels[-1]
    low = min(0.0, float(np.min([-f_n, f_t])))
    largest = float(np.max(np.linalg.norm(data.forces, axis=-1)))
    tolerance = max(MARGIN_TOLERANCE * largest, 1e-12)  # the force solver's round-off
    outside_any = False
    for i, (ax, agent) in enumerate(zip(axes, agents, strict=True)):
        mu = float(agent.friction)
        normal = -f_n[:, i]
        tangential = f_t[:, i]
        margin = mu * normal - np.abs(tangential)
        _mode_bands(ax, data.modes[:, i])
        ax.axhline(0.0, color="0.35", linewidth=0.7, zorder=1.0)
        marker = "o" if data.steps <= 40 else None
        style = dict(marker=marker, markersize=3.0, zorder=3.0)
        ax.plot(
            steps, normal, color=NORMAL_COLOUR, linewidth=1.6, gid=f"normal:{agent.name}", **style
        )
        ax.plot(
            steps,
            tangential,
            color=TANGENTIAL_COLOUR,
            linewidth=1.4,
            linestyle="--",
            gid=f"tangential:{agent.name}",
            **style,
        )
        ax.plot(
            steps,
            margin,
            color=MARGIN_COLOUR,
            linewidth=1.4,
            linestyle="-.",
            gid=f"margin:{agent.name}",
            **style,
        )
        outside = margin < -tolerance
        if outside.any():
            outside_any = True
            ax.plot(
                steps[outside],
                margin[outside],
                linestyle="none",
                marker="x",
                markersize=6.0,
                color=OUTSIDE_COLOUR,
                zorder=4.0,
                gid=f"outside:{agent.name}",
            )
        ax.set_title(f"{agent.name} (μ = {mu:g})", loc="left", fontsize="medium")
        ax.set_ylabel("force (N)")
        ax.grid(True, color="0.8", linewidth=0.5, zorder=0.5)
        ax.set_axisbelow(True)
        ax.margins(x=0.0)
    high = max(float(np.max(-f_n)), float(np.max(np.abs(f_t))), 0.0)
    span = max(high - low, 1e-6)
    for ax in axes:
        ax.set_ylim(low - 0.08 * span, high + 0.08 * span)
    _draw_usage(usage_axes, scene, data, steps)
    if data.steps == 1:
        usage_axes.set_xlim(-0.5, 0.5)
    else:
        usage_axes.set_xlim(0, data.steps - 1)
    usage_axes.set_xlabel("step")
    usage_axes.xaxis.get_major_locator().set_params(integer=True)

    handles = [
        Line2D([], [], color=NORMAL_COLOUR, linewidth=1.6, label="normal force −f_n"),
        Line2D(
            [],
            [],
            color=TANGENTIAL_COLOUR,
            linewidth=1.4,
            linestyle="--",
            label="tangential force f_t",
        ),
        Line2D(
            [],
            [],
            color=MARGIN_COLOUR,
            linewidth=1.4,
            linestyle="-.",
            label="cone margin μ(−f_n) − |f_t|",
        ),
    ]
    if outside_any:
        handles.append(
            Line2D(
                [], [], linestyle="none", marker="x", color=OUTSIDE_COLOUR, label="outside the cone"
            )
        )
    handles += [
        Patch(facecolor=colour, edgecolor="0.6", label=mode)
        for mode, colour in MODE_COLOURS.items()
    ]
    figure.legend(
        handles=handles,
        loc="outside lower center",
        ncol=4,
        fontsize="small",
        frameon=False,
    )
    figure.suptitle(plan_title(scene, plan, data.steps, width=100), fontsize="medium")
    return panels


USAGE_PANEL_RATIO = 1.2
USAGE_COLOURS = ("#1f4e9a", "#e07b00", "#2e7d32", "#6a1b9a", "#00838f", "#ad1457")


def _draw_usage(ax: Axes, scene: sc.Scene, data, steps: np.ndarray) -> None:
    """The holding contacts' friction usage per step, the largest, and the target's."""
    mu = [agent.friction for agent in scene.agents]
    usage = world_friction_usages(data.forces, data.normals, mu)
    holding = data.modes != "slide"
    shown = np.where(holding & np.isfinite(usage), usage, np.nan)
    for i, agent in enumerate(scene.agents):
        colour = USAGE_COLOURS[i % len(USAGE_COLOURS)]
        ax.plot(steps, shown[:, i], color=colour, linewidth=1.0, label=agent.name,
                gid=f"usage:{agent.name}")  # fmt: skip
    largest = np.nanmax(np.where(holding, usage, np.nan), axis=1, initial=0.0)
    ax.plot(steps, largest, color="black", linewidth=1.8, label="largest (1 − min margin)",
            gid="largest usage")  # fmt: skip
    target = 1.0 - scene.forces.target_margin
    ax.axhline(target, color=OUTSIDE_COLOUR, linewidth=1.0, linestyle=":", gid="target usage",
               label=f"target 1 − {scene.forces.target_margin:g}")  # fmt: skip
    ax.axhline(1.0, color="0.35", linewidth=0.7)
    smallest = 1.0 - float(np.max(largest))
    ax.set_title(
        f"friction usage |f_t| / (μ|f_n|) of holding contacts (smallest margin {smallest:.2f})",
        loc="left",
        fontsize="medium",
    )
    ax.set_ylabel("usage")
    ax.set_ylim(0.0, 1.08)
    ax.grid(True, color="0.8", linewidth=0.5, zorder=0.5)
    ax.legend(loc="lower right", fontsize="x-small", ncol=3, framealpha=0.8)
    ax.margins(x=0.0)


PANEL_HEIGHT = 1.9  # in, per agent
FIGURE_WIDTH = 8.0  # in


def save_plan_forces_figure(
    path: str | os.PathLike[str], scene: sc.Scene, plan: Mapping, dpi: int = 150
) -> Path:
    """Draw :func:`draw_plan_forces` and write it as a PNG at ``path``, atomically.
    :class:`ReconfigError` before drawing if ``path`` cannot be written. Returns ``path``."""
    target = check_output_path(path)
    height = 1.6 + PANEL_HEIGHT * (len(scene.agents) + USAGE_PANEL_RATIO)
    with free_figure(figsize=(FIGURE_WIDTH, height), layout="constrained") as figure:
        draw_plan_forces(figure, scene, plan)
        return write_png(figure, target, dpi)
