"""Time of the global planner's A* search (``reconfig.planar.lattice.PlanarLattice.search``).

The problem: ``examples/three-arms-ellipse-obstacle.toml`` with its own ``[planner]``
settings (1 cm, pi/16 lattice), where the straight start-goal motion sweeps through the box
so the search has to go around it. The first search of the process compiles the validity
kernels (cheap tests at two batch sizes, the exact shape-polygon distance, the screw
interpolation) and the lattice builds the scene's arrays; ``astar.compile_s`` is that first
search's time (with the lattice's construction) minus a warm one's. Warm searches of the
same lattice are timed ``repeats`` times (median); the expansion rate is expansions over
the median warm time, for A* and for the same search as Dijkstra (heuristic weight 0:
thousands of expansions, mostly interior nodes).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from reconfig.config.loading import load_scene
from reconfig.planar.lattice import PlanarLattice

NAME = "three-arms-ellipse-obstacle"
SCENE = Path(__file__).parent.parent / "examples" / f"{NAME}.toml"


def _timed(lattice: PlanarLattice, repeats: int, **kwargs):
    """``(median seconds, last result)`` of ``repeats`` searches."""
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = lattice.search(**kwargs)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), result


def measure(repeats: int = 3):
    """Rows ``(name, value, unit, notes)``."""
    scene = load_scene(SCENE)
    t0 = time.perf_counter()
    lattice = PlanarLattice(scene)
    first = lattice.search()
    cold = time.perf_counter() - t0
    seconds, result = _timed(lattice, repeats)
    dijkstra_seconds, dijkstra = _timed(lattice, repeats, heuristic_weight=0.0)
    where = f"{NAME} ({result.status}, cost {result.cost:.4g} m, {len(result.poses)} poses)"
    return [
        (
            "astar.compile_s",
            cold - seconds,
            "s",
            f"first search of the process minus a warm one on {NAME}: compiling the validity "
            f"kernels and building the scene's arrays (first search {cold:.3g} s, "
            f"{first.expansions} expansions)",
        ),
        (
            f"astar.{NAME}.search_s",
            seconds,
            "s",
            f"warm A* search on {where}, {result.expansions} expansions; median of {repeats}",
        ),
        (
            "astar.expansions_per_s",
            result.expansions / seconds,
            "1/s",
            f"A* expansions per second of warm search on {where}; median of {repeats} "
            "(compile excluded)",
        ),
        (
            "astar.dijkstra.expansions_per_s",
            dijkstra.expansions / dijkstra_seconds,
            "1/s",
            f"the same search with heuristic weight 0 (Dijkstra): {dijkstra.expansions} "
            f"expansions in {dijkstra_seconds:.3g} s, same cost {dijkstra.cost:.4g} m; median "
            f"of {repeats}",
        ),
    ]


if __name__ == "__main__":
    for row in measure():
        print(f"{row[0]:<40} {row[1]:>12.4g} {row[2]:<4} {row[3]}")
