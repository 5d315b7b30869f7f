"""The energy-convergence figure: every chain's energy against iteration (log scale),
the best chain highlighted, with the random-selection and greedy baselines on the
same axes at equal evaluation counts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reconfig.errors import ReconfigError
from reconfig.figures.drawing import free_figure, write_png


def draw_convergence(ax, traces, random_energies=None, greedy_trace=None, title=""):
    """Draw on ``ax``.

    ``traces`` (C, I): energy of each of C chains after each of I iterations.
    ``random_energies`` (N,): energies of random-selection draws in draw order; drawn as
    the running best against ``draws / C`` so that, at any x, it has used as many
    evaluations as all the chains together. ``greedy_trace`` (I,) or (G, I): greedy
    descent (T = 0) chains.
    """
    traces = np.asarray(traces, dtype=float)
    if traces.ndim != 2 or traces.shape[1] == 0:
        raise ReconfigError(f"traces must be (chains, iterations), got shape {traces.shape}")
    chains, iterations = traces.shape
    x = np.arange(1, iterations + 1)
    floor = _positive_floor(traces, random_energies, greedy_trace)
    for trace in traces:
        ax.plot(x, np.maximum(trace, floor), color="0.6", linewidth=0.6, alpha=0.5, zorder=1)
    best = int(np.argmin(traces.min(axis=1)))
    ax.plot([], [], color="0.6", linewidth=0.8, label=f"annealing chains ({chains})")
    ax.plot(
        x,
        np.maximum(traces[best], floor),
        color="tab:blue",
        linewidth=1.8,
        zorder=3,
        label=f"best chain (final best {traces[best].min():.3g})",
    )
    if greedy_trace is not None:
        greedy = np.atleast_2d(np.asarray(greedy_trace, dtype=float))
        for g, trace in enumerate(greedy):
            ax.plot(
                np.arange(1, trace.shape[0] + 1),
                np.maximum(trace, floor),
                color="tab:green",
                linewidth=1.2,
                zorder=2,
                label="greedy descent (T = 0)" if g == 0 else None,
            )
    if random_energies is not None:
        energies = np.asarray(random_energies, dtype=float)
        running = np.minimum.accumulate(np.where(np.isfinite(energies), energies, np.inf))
        x_random = np.arange(1, energies.shape[0] + 1) / chains
        ax.plot(
            x_random,
            np.maximum(running, floor),
            color="tab:red",
            linewidth=1.5,
            linestyle="--",
            zorder=2,
            label=f"random selection (best of {energies.shape[0]}: {running[-1]:.3g})",
        )
    ax.set_yscale("log")
    ax.set_xscale("log")
    ax.set_xlabel(f"iteration (random selection: draws / {chains} chains)")
    ax.set_ylabel("energy")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    if title:
        ax.set_title(title)


def _positive_floor(*arrays) -> float:
    """A small positive value under which energies are drawn (log axis)."""
    values = np.concatenate([np.ravel(np.asarray(a, float)) for a in arrays if a is not None])
    positive = values[np.isfinite(values) & (values > 0)]
    return float(positive.min() * 0.5) if positive.size else 1e-12


def save_convergence_figure(
    path, traces, random_energies=None, greedy_trace=None, title="", dpi=150
) -> Path:
    """Draw the figure and write it to ``path`` (PNG) atomically."""
    with free_figure(figsize=(7.5, 4.8)) as figure:
        ax = figure.add_subplot(1, 1, 1)
        draw_convergence(ax, traces, random_energies, greedy_trace, title)
        figure.tight_layout()
        return write_png(figure, path, dpi)
