"""A small valid plan to test plan readers on: the object held still for a few steps.

:func:`static_plan` writes a scene whose goal is its start (the ellipse of
``tests.scenes``, on a table) and a solved plan that holds the object there: every
contact fixed, the arms at their initial configuration, the at-rest holding forces of
``reconfig check``. Readers (``verify``, figures, animation) get a plan that follows
FORMATS.md without running the planner; tests of real plans use ``reconfig plan``.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from reconfig.config.loading import load_scene
from reconfig.io.plan_file import write_plan
from reconfig.planar.document import plan_document, plan_external_wrenches
from reconfig.planar.grasp_check import check_grasp
from tests.scenes import ellipse_scene, toml_text


def static_plan(folder: Path, steps: int = 3, scene_data: dict | None = None):
    """Write ``scene.toml`` and ``plan.json`` into ``folder``; return (plan path, scene
    path, plan document)."""
    data = copy.deepcopy(scene_data if scene_data is not None else ellipse_scene())
    data["object"]["goal"] = list(data["object"]["start"])
    scene_path = Path(folder) / "scene.toml"
    scene_path.write_text(toml_text(data))
    scene = load_scene(scene_path)
    report = check_grasp(scene)
    assert report.valid, report.problems
    holding = report.holding[0].solution
    n = len(scene.agents)
    poses = np.repeat(np.asarray(scene.object.start, np.float64)[None], steps, axis=0)
    u = np.repeat(np.array([a.contact for a in scene.agents])[None], steps, axis=0)
    q = np.repeat(np.stack([p.q for p in report.placements])[None], steps, axis=0)
    document = plan_document(
        scene,
        poses=poses,
        u=u,
        q=q,
        modes=np.zeros((steps, n), int),
        forces=np.repeat(np.asarray(holding.forces)[None], steps, axis=0),
        external_wrenches=plan_external_wrenches(poses, scene),
        status="solved",
        message="",
        seed=0,
        subgoals=poses[[0, -1]],
        stats={},
        scene_file="scene.toml",
    )
    plan_path = Path(folder) / "plan.json"
    write_plan(plan_path, document)
    return plan_path, scene_path, document
