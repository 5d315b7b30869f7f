"""A whole plan's energy convergence: every local-planner attempt one after another.

Each attempt (a segment, or half of one after a split) is drawn over its own run of
iterations on a shared axis: the spread of its chains (10-90 percentile band and the
median) and its best energy so far; accepted attempts in blue, failed ones in red, with
a label above each.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reconfig.figures.drawing import free_figure, write_png


def draw_plan_convergence(ax, attempts, title: str = "") -> None:
    """``attempts``: a sequence of ``(label, traces (iterations, chains), accepted)``."""
    offset = 0
    values = np.concatenate([np.ravel(t) for _, t, _ in attempts]) if attempts else np.ones(1)
    positive = values[np.isfinite(values) & (values > 0)]
    floor = float(positive.min() * 0.5) if positive.size else 1e-12
    for label, traces, accepted in attempts:
        traces = np.asarray(traces, np.float64)
        traces = np.where(np.isfinite(traces), traces, np.nan)
        x = offset + np.arange(1, traces.shape[0] + 1)
        color = "tab:blue" if accepted else "tab:red"
        low, median, high = np.nanpercentile(traces, [10, 50, 90], axis=1)
        ax.fill_between(x, np.maximum(low, floor), np.maximum(high, floor), color=color, alpha=0.15)
        ax.plot(x, np.maximum(median, floor), color=color, linewidth=0.8, alpha=0.7)
        best = np.fmin.accumulate(np.nanmin(traces, axis=1))
        ax.plot(x, np.maximum(best, floor), color=color, linewidth=1.8)
        ax.axvline(offset, color="0.7", linewidth=0.6)
        ax.annotate(
            label,
            (offset + traces.shape[0] / 2, 1.0),
            xycoords=("data", "axes fraction"),
            ha="center",
            va="bottom",
            fontsize=7,
            rotation=90 if len(attempts) > 6 else 0,
        )
        offset += traces.shape[0]
    ax.plot([], [], color="tab:blue", linewidth=1.8, label="best energy, accepted segment")
    ax.plot([], [], color="tab:red", linewidth=1.8, label="best energy, failed attempt")
    ax.fill_between([], [], [], color="0.5", alpha=0.2, label="chains: 10-90 percentile, median")
    if not attempts:  # the global planner failed: nothing was annealed
        ax.set_xlim(0.0, 1.0)
        ax.set_ylim(0.1, 1.0)
        ax.text(
            0.5,
            0.5,
            "no local-planner attempt (see the plan's message)",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="0.3",
        )
    ax.set_yscale("log")
    ax.set_xlabel("iteration (attempts one after another)")
    ax.set_ylabel("energy")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title, pad=28)


def save_plan_convergence_figure(path, attempts, title: str = "", dpi: int = 150) -> Path:
    """Draw the figure and write it to ``path`` (PNG) atomically."""
    with free_figure(figsize=(9, 4.8)) as figure:
        draw_plan_convergence(figure.add_subplot(1, 1, 1), attempts, title)
        figure.tight_layout()
        return write_png(figure, path, dpi)
