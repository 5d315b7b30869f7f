"""Success rows of a segment experiment (``02_annealing_vs_baselines``,
``09_schedule_ablation``): per scene and method (or variant), the runs, the successes
(status ``"admissible"``), the median final energy (``None``, no finite energy, counts as
infinite) and the median search wall time in seconds."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np


def success_rows(
    runs: list[dict],
    scenes: Sequence[str],
    key: str,
    names: Sequence[str],
    extra: Callable[[list[dict]], dict] | None = None,
) -> list[dict]:
    """One row per scene and value ``names`` of ``run[key]`` that has runs, in that
    order, with ``extra(runs)``'s columns added."""
    rows = []
    for scene in scenes:
        for name in names:
            mine = [r for r in runs if r["scene"] == scene and r[key] == name]
            if not mine:
                continue
            energies = [math.inf if r["energy"] is None else r["energy"] for r in mine]
            successes = sum(r["status"] == "admissible" for r in mine)
            rows.append(
                {
                    "scene": scene,
                    key: name,
                    "runs": len(mine),
                    "successes": successes,
                    "success_rate": successes / len(mine),
                    "median_energy": float(np.median(energies)),
                    "median_wall_s": float(np.median([r["wall_s"] for r in mine])),
                    **(extra(mine) if extra else {}),
                }
            )
    return rows
