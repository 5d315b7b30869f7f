"""``reconfig simulate PLAN``: read, replay, judge, write; checked before anything is
written.

The plan's scene is found as ``reconfig verify`` finds it (``--scene``, else the plan's
``scene_file``) and must be the plan's (``reconfig.verify.scene_identity``: a mismatch
is bad input). Outputs go into a folder (default: the plan's own folder):
``replay.json`` (:mod:`reconfig.replay.replay_report`) and ``replay.png``
(:mod:`reconfig.replay.replay_figure`), each written atomically.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from reconfig.errors import ReconfigError
from reconfig.io.atomic_files import atomic_write_text
from reconfig.io.plan_file import read_plan
from reconfig.replay.replay import replay_plan
from reconfig.replay.replay_figure import save_replay_figure
from reconfig.replay.replay_report import replay_document, summary_line
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.verify import scene_identity, scene_path_for_plan


@dataclass(frozen=True)
class SimulateOutcome:
    passed: bool
    summary: str
    written: tuple[Path, ...]
    document: dict


def output_folder(plan_path: str | os.PathLike[str], output: str | None) -> Path:
    """The output folder: ``output``, else the plan's folder; its parent must exist."""
    folder = Path(output) if output is not None else Path(plan_path).parent
    if folder.exists() and not folder.is_dir():
        raise ReconfigError(f"output {str(folder)!r} exists and is not a folder")
    if not folder.parent.is_dir():
        raise ReconfigError(f"output folder's parent {str(folder.parent)!r} does not exist")
    return folder


def simulate(
    plan_path: str | os.PathLike[str],
    scene_path: str | os.PathLike[str] | None,
    output: str | None,
    settings: ReplaySettings,
) -> SimulateOutcome:
    """Replay the plan file ``plan_path`` and write its outputs; :class:`ReconfigError`
    (nothing written) for an unreadable plan, a missing or mismatched scene, or a bad
    output folder."""
    from reconfig.config import loading

    folder = output_folder(plan_path, output)
    plan = read_plan(plan_path)
    path = scene_path_for_plan(plan_path, plan, scene_path)
    scene = loading.load_scene(path)
    identity, _ = scene_identity(plan, scene)
    if not identity.ok:
        raise ReconfigError(
            f"plan {str(plan_path)!r} is not of scene {str(path)!r}: {identity.where}"
        )
    result = replay_plan(plan, scene, settings)
    agents = [a.name for a in scene.agents]
    document = replay_document(
        result,
        settings,
        agents,
        plan_path=str(plan_path),
        scene_path=str(path),
        scene_name=scene.name,
        dimension=scene.dimension,
    )
    folder.mkdir(exist_ok=True)
    json_path = folder / "replay.json"
    atomic_write_text(json_path, json.dumps(document, indent=1) + "\n")
    figure_path = save_replay_figure(folder / "replay.png", document)
    written = (json_path, figure_path)
    line = summary_line(document) + "; wrote " + ", ".join(str(p) for p in written)
    return SimulateOutcome(document["verdict"] == "ok", line, written, document)
