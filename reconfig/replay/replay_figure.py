"""``replay.png``: the replay's errors along the plan, thresholds drawn.

Three panels against the plan step: the object's position error (mm), its rotation
error (rad), and the slip of each fingertip at steps reached by a fixed or rolling
motion (mm); a drop is marked where the replay stopped.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from reconfig.figures.drawing import free_figure, write_png


def _series(document: dict, key: str) -> np.ndarray:
    return np.array([np.nan if s[key] is None else s[key] for s in document["steps"]], float)


def save_replay_figure(path: str | os.PathLike[str], document: dict) -> Path:
    """Draw ``document`` (``replay.json``'s) and write it as a PNG at ``path``, atomically."""
    steps = np.arange(len(document["steps"]))
    position = 1e3 * _series(document, "position_error")
    rotation = _series(document, "rotation_error")
    thresholds = document["thresholds"]
    agents = [c["agent"] for c in document["steps"][0]["contacts"]] if len(steps) else []
    with free_figure(figsize=(8.0, 7.5), layout="constrained") as figure:
        axes = figure.subplots(3, 1, sharex=True)
        panels = (
            (axes[0], position, 1e3 * thresholds["max_position_error"], "position error (mm)"),
            (axes[1], rotation, thresholds["max_rotation_error"], "rotation error (rad)"),
        )
        for ax, values, limit, label in panels:
            ax.plot(steps, values, "o-", ms=3, color="tab:blue", label="replay")
            ax.axhline(limit, color="tab:red", ls="--", lw=1, label=f"threshold {limit:g}")
            ax.set_ylabel(label)
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3)
            ax.legend(loc="upper left", fontsize=8)
        for i, agent in enumerate(agents):
            slip = [s["contacts"][i]["slip"] for s in document["steps"]]
            values = 1e3 * np.array([np.nan if x is None else x for x in slip], float)
            axes[2].plot(steps, values, "o-", ms=3, label=agent)
        axes[2].set_ylabel("slip per step (mm)\nfixed and rolling")
        axes[2].set_xlabel("plan step")
        axes[2].set_ylim(bottom=0)
        axes[2].grid(alpha=0.3)
        if agents:
            axes[2].legend(loc="upper left", fontsize=8, ncol=min(len(agents), 4))
        if document["dropped"]:
            for ax in axes:
                ax.axvline(document["dropped_at"], color="k", ls=":", lw=1.5)
            axes[0].annotate(
                f"dropped at step {document['dropped_at']}",
                (document["dropped_at"], 0),
                xytext=(4, 40),
                textcoords="offset points",
                fontsize=9,
            )
        verdict = "OK" if document["verdict"] == "ok" else "FAIL"
        figure.suptitle(
            f"MuJoCo replay of {document['scene_name'] or 'the plan'}: {verdict} "
            f"(squeeze x{document['settings']['squeeze_scale']:g}"
            + (
                f", mu {document['settings']['mu']:g})"
                if document["settings"]["mu"] is not None
                else ")"
            )
        )
        return write_png(figure, path, dpi=110)
