"""A sweep's figures (``reconfig report``).

- ``chains.png``: success rate and median wall time of a run (quartiles as error bars)
  against annealing chains, one line per scene, method and other varying settings;
- ``energy.png``: per scene, the first segment's best energy so far against iteration,
  median across seeds with the 25-75 percentile band, one colour per method and setting.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from reconfig.atomic_files import atomic_path

FLOOR = 1e-12
"""Energies below this are drawn at it (log axis)."""


def _series_label(group, drop: str = "") -> str:
    settings = ", ".join(
        s for s in group.settings.split(", ") if s and not s.startswith(drop + "=")
    )
    return f"{group.scene} / {group.method}" + (f" ({settings})" if settings else "")


def _save(figure: Figure, path: Path, dpi: int = 150) -> Path:
    FigureCanvasAgg(figure)
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=dpi, format="png")
    return path


def save_chains_figure(path, groups: dict, title: str) -> Path:
    """Success rate and wall time against the runs' chain count."""
    series = defaultdict(lambda: defaultdict(list))
    for group, records in groups.items():
        for r in records:
            series[_series_label(group, drop="chains")][int(r.get("chains") or 0)].append(r)
    figure = Figure(figsize=(11, 4.5), layout="constrained")
    success, wall = figure.subplots(1, 2)
    for label, by_chains in sorted(series.items()):
        chains = np.array(sorted(by_chains))
        rate = [np.mean([r["status"] == "solved" for r in by_chains[c]]) for c in chains]
        times = [np.array([r["wall_s"] for r in by_chains[c]], np.float64) for c in chains]
        median = np.array([np.median(t) for t in times])
        low = median - np.array([np.percentile(t, 25) for t in times])
        high = np.array([np.percentile(t, 75) for t in times]) - median
        (line,) = success.plot(chains, 100 * np.array(rate), marker="o", label=label)
        wall.errorbar(
            chains, median, yerr=[low, high], marker="o", capsize=3, color=line.get_color()
        )
    for ax in (success, wall):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("annealing chains")
        ax.grid(True, which="both", alpha=0.3)
    success.set_ylabel("success rate (%)")
    success.set_ylim(-5, 105)
    wall.set_ylabel("wall time of a run (s): median, quartiles")
    wall.set_yscale("log")
    success.legend(fontsize=7, loc="best")
    figure.suptitle(f"{title}: success and wall time against chains")
    return _save(figure, Path(path))


def save_energy_figure(path, groups: dict, title: str) -> Path:
    """Best energy of the first segment against iteration, spread across seeds."""
    scenes = sorted({g.scene for g in groups})
    figure = Figure(
        figsize=(6 * min(len(scenes), 3), 4.5 * -(-len(scenes) // 3)), layout="constrained"
    )
    axes = np.atleast_1d(figure.subplots(-(-len(scenes) // 3), min(len(scenes), 3))).ravel()
    for ax, scene in zip(axes, scenes, strict=False):
        for group, records in groups.items():
            if group.scene != scene:
                continue
            traces = [r["first_segment"] for r in records if r.get("first_segment")]
            if not traces:
                continue
            last = max(t["iterations"][-1] for t in traces)
            x = np.unique(np.linspace(1, last, 200).astype(int))
            # A run that stopped early keeps its last best energy (np.interp holds the end).
            curves = np.array(
                [
                    np.interp(x, t["iterations"], np.maximum(_floats(t["best_energy"]), FLOOR))
                    for t in traces
                ]
            )
            low, median, high = np.percentile(curves, [25, 50, 75], axis=0)
            label = _series_label(group).split(" / ", 1)[1] + f", {len(traces)} seeds"
            (line,) = ax.plot(x, median, label=label, linewidth=1.6)
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2)
        ax.set_yscale("log")
        ax.set_title(scene)
        ax.set_xlabel("iteration of the first segment")
        ax.set_ylabel("best energy so far")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes[len(scenes) :]:
        ax.set_visible(False)
    figure.suptitle(f"{title}: first segment's best energy (median, 25-75% across seeds)")
    return _save(figure, Path(path))


def _floats(values) -> np.ndarray:
    """JSON null (an infinite energy) as inf."""
    return np.array([np.inf if v is None else v for v in values], np.float64)
