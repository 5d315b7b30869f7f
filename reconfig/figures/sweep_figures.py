"""A sweep's figures (``reconfig report``).

- ``chains.png``: success rate and median wall time of a run (quartiles as error bars)
  against annealing chains, one line per scene, method and other varying settings;
- ``energy.png``: per scene, the first segment's best energy so far against iteration,
  median across seeds with the 25-75 percentile band.

A method keeps its colour in both (experiment 02's colours), a scene its marker, a
setting its line style.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from reconfig.figures.drawing import write_png

FLOOR = 1e-12
"""Energies below this are drawn at it (log axis)."""


METHOD_COLORS = {
    "annealing": "tab:blue",
    "tempering": "tab:purple",
    "greedy": "tab:green",
    "random": "tab:red",
}
OTHER_COLORS = ("tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
LINESTYLES = ("-", "--", ":", "-.")


def _style(groups) -> dict:
    """A colour per method (experiment 02's where it has one), a marker per scene and a
    line style per setting, so that every series can be told apart."""
    methods = sorted({g.method for g in groups})
    others = iter(OTHER_COLORS * len(methods))
    colors = {m: METHOD_COLORS.get(m) or next(others) for m in methods}
    scenes = {s: MARKERS[i % len(MARKERS)] for i, s in enumerate(sorted({g.scene for g in groups}))}
    return {"color": colors, "marker": scenes}


def _series_label(group, drop: str = "") -> str:
    settings = ", ".join(
        s for s in group.settings.split(", ") if s and not s.startswith(drop + "=")
    )
    return f"{group.scene} / {group.method}" + (f" ({settings})" if settings else "")


def _save(figure: Figure, path: Path, dpi: int = 150) -> Path:
    FigureCanvasAgg(figure)
    return write_png(figure, path, dpi)


def save_chains_figure(path, groups: dict, title: str) -> Path:
    """Success rate and wall time against the runs' chain count."""
    style = _style(groups)
    series = defaultdict(lambda: defaultdict(list))
    keys = {}
    for group, records in groups.items():
        label = _series_label(group, drop="chains")
        keys[label] = group
        for r in records:
            series[label][int(r.get("chains") or 0)].append(r)
    settings = sorted({_series_label(g, "chains").partition(" (")[2] for g in keys.values()})
    dashes = {s: LINESTYLES[i % len(LINESTYLES)] for i, s in enumerate(settings)}
    figure = Figure(figsize=(11, 5.5), layout="constrained")
    success, wall = figure.subplots(1, 2)
    for label, by_chains in sorted(series.items()):
        group = keys[label]
        look = dict(
            color=style["color"][group.method],
            marker=style["marker"][group.scene],
            linestyle=dashes[label.partition(" (")[2]],
        )
        chains = np.array(sorted(by_chains))
        rate = [np.mean([r["status"] == "solved" for r in by_chains[c]]) for c in chains]
        times = [np.array([r["wall_s"] for r in by_chains[c]], np.float64) for c in chains]
        median = np.array([np.median(t) for t in times])
        low = median - np.array([np.percentile(t, 25) for t in times])
        high = np.array([np.percentile(t, 75) for t in times]) - median
        success.plot(chains, 100 * np.array(rate), label=label, alpha=0.85, **look)
        wall.errorbar(chains, median, yerr=[low, high], capsize=3, alpha=0.85, **look)
    for ax in (success, wall):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("annealing chains")
        ax.grid(True, which="both", alpha=0.3)
    success.set_ylabel("success rate (%)")
    success.set_ylim(-5, 105)
    wall.set_ylabel("wall time of a run (s): median, quartiles")
    wall.set_yscale("log")
    figure.legend(
        *success.get_legend_handles_labels(),
        loc="outside lower center",
        ncol=min(4, max(1, len(series))),
        fontsize=7,
    )
    figure.suptitle(f"{title}: success and wall time against chains")
    return _save(figure, Path(path))


def save_energy_figure(path, groups: dict, title: str) -> Path:
    """Best energy of the first segment against iteration, spread across seeds."""
    scenes = sorted({g.scene for g in groups})
    style, dashes = _style(groups), {}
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
            color = style["color"][group.method]
            dash = dashes.setdefault(group.settings, LINESTYLES[len(dashes) % len(LINESTYLES)])
            ax.plot(x, median, label=label, linewidth=1.6, color=color, linestyle=dash)
            ax.plot(x[-1], median[-1], marker="o", color=color, markersize=4)  # where it stops
            ax.fill_between(x, low, high, color=color, alpha=0.15)
        ax.set_yscale("log")
        ax.set_title(scene)
        ax.set_xlabel("iteration of the first segment")
        ax.set_ylabel("best energy so far")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes[len(scenes) :]:
        ax.set_visible(False)
    figure.suptitle(
        f"{title}: first segment's best energy (median, 25-75% across seeds; a dot where "
        "the search stopped)"
    )
    return _save(figure, Path(path))


def _floats(values) -> np.ndarray:
    """JSON null (an infinite energy) as inf."""
    return np.array([np.inf if v is None else v for v in values], np.float64)
