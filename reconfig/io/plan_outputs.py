"""What ``reconfig plan`` leaves in its output folder, each file written atomically.

- ``scene.toml``: a byte copy of the scene (the plan's ``scene_file``), with the mesh
  and URDF files it names at the same relative paths, so the folder is self-contained
  for ``reconfig verify`` and ``reconfig animate`` (a scene whose files lie outside its
  folder, or whose URDF names mesh files of its own, is named where it is instead);
- ``traces.npz``: every local-planner attempt's energy traces and temperatures;
- ``convergence.png``, ``path.png``, ``forces.png``: the figures;
- ``timings.json``: wall times (kept out of ``plan.json``, so the same seed gives the
  same plan file);
- ``plan.json``: written last, so a folder with a plan has everything else too.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from reconfig.config import scene as sc
from reconfig.figures.plan_convergence import save_plan_convergence_figure
from reconfig.figures.plan_forces import save_plan_forces_figure
from reconfig.io.atomic_files import atomic_path, atomic_write_text
from reconfig.io.plan_file import write_plan
from reconfig.pipeline import PlanResult
from reconfig.world import world_for

SCENE_COPY = "scene.toml"


def write_plan_outputs(result: PlanResult, scene: sc.Scene, folder: str | Path) -> list[Path]:
    """Write every output of ``result`` into ``folder`` (created if missing; its parent
    must exist). Returns the paths written, ``plan.json`` last."""
    folder = Path(folder)
    folder.mkdir(exist_ok=True)
    written = []
    copy = folder / SCENE_COPY
    document = dict(result.document)
    document["scene_file"] = SCENE_COPY
    files = _scene_files(scene)
    if files is None:  # a mesh outside the scene's folder: refer to the scene where it is
        document["scene_file"] = str(Path(scene.source).resolve())
    elif scene.source is not None and Path(scene.source).resolve() != copy.resolve():
        with atomic_path(copy) as temporary:
            shutil.copyfile(scene.source, temporary)
        written.append(copy)
        for source, relative in files:
            target = folder / relative
            target.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(target) as temporary:
                shutil.copyfile(source, temporary)
            written.append(target)
    written.append(_write_traces(folder / "traces.npz", result))
    labels = [_label(i, a) for i, a in enumerate(result.attempts)]
    attempts = [
        (label, a.result.traces, a.accepted)
        for label, a in zip(labels, result.attempts, strict=True)
    ]
    title = f"{scene.name}: energy of every local-planner attempt ({result.status})"
    written.append(save_plan_convergence_figure(folder / "convergence.png", attempts, title))
    world = world_for(scene)
    written.append(world.save_plan_path_figure(folder / "path.png", scene, document))
    written.append(save_plan_forces_figure(folder / "forces.png", scene, document))
    timings = {k: round(float(v), 4) for k, v in result.timings.items()}
    atomic_write_text(folder / "timings.json", json.dumps(timings, indent=1) + "\n")
    written.append(folder / "timings.json")
    write_plan(folder / "plan.json", document)
    written.append(folder / "plan.json")
    return written


def _scene_files(scene: sc.Scene) -> list[tuple[Path, Path]] | None:
    """The files a scene refers to (mesh obstacles, robots' URDFs) as ``(source, path
    relative to the scene)``, to copy beside the scene's copy; None when one lies outside
    the scene's folder (an absolute path or one through ``..``) or a URDF names meshes
    (files of its own, found relative to it), so that a copy cannot hold them."""
    named = [
        (getattr(obstacle, "path", None), getattr(obstacle, "resolved", None))
        for obstacle in getattr(scene.environment, "obstacles", ())
    ]
    for robot in getattr(scene, "robots", ()):
        if robot.tree.approximated:
            return None
        named.append((robot.urdf, robot.resolved))
    files = []
    for relative, source in named:
        if not isinstance(relative, str):
            continue
        relative = Path(relative)
        if relative.is_absolute() or ".." in relative.parts:
            return None
        files.append((source, relative))
    return files


def _label(index: int, attempt) -> str:
    half = "/2" * attempt.depth
    return f"{index + 1}{half}"


def _write_traces(path: Path, result: PlanResult) -> Path:
    arrays = {}
    for i, a in enumerate(result.attempts):
        arrays[f"attempt{i}_traces"] = np.asarray(a.result.traces, np.float32)
        arrays[f"attempt{i}_temperatures"] = np.asarray(a.result.temperatures, np.float64)
    if result.attempts:
        arrays["start"] = np.stack([a.start for a in result.attempts])
        arrays["target"] = np.stack([a.target for a in result.attempts])
        arrays["accepted"] = np.array([a.accepted for a in result.attempts])
        arrays["depth"] = np.array([a.depth for a in result.attempts])
        arrays["energy"] = np.array([a.result.energy for a in result.attempts])
    with atomic_path(path) as temporary, open(temporary, "wb") as handle:
        np.savez_compressed(handle, **arrays)
    return path
