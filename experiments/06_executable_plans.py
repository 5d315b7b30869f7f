"""Executable plans: the friction margin and the MuJoCo replay on the shipped examples.

``python -m experiments.06_executable_plans [--scenes NAME ...] [-o DIR] [--keep]`` writes
``results.json`` and ``report.md`` to ``DIR`` (default
``experiments/results/06_executable_plans/``).

Each example is planned with its own settings (``forces.target_margin`` 0.3 unless the
scene says otherwise) and checked by ``reconfig verify``. Reported per plan: the
friction usage ``|f_t| / (mu |f_n|)`` of its holding (fixed and rolling) contacts over
every contact-step (median, worst, the share above 0.95), the smallest step margin, and
the steps where the grasp allowed less than the target, the fewest contacts holding in
any motion (``planner.min_holding_contacts``). Then the plan is replayed in
MuJoCo (``reconfig.replay``, default settings: squeeze 1x, 5 mm and 0.05 rad
thresholds): worst and final position and rotation errors, whether the object was
dropped, the verdict.

"Edge" is the same plan (the same segments, the same motion) with its forces refined
again at ``target_margin`` 0: the minimum-norm forces on the cones' edges that every
plan had before the margin. It is replayed the same way, so the two rows of an example
differ only in their forces.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from experiments import scene_rows
from reconfig.config.loading import load_scene
from reconfig.pipeline import plan, plan_stats
from reconfig.replay.replay import replay_plan
from reconfig.replay.replay_report import verdict
from reconfig.replay.replay_settings import ReplaySettings
from reconfig.verify import verify_plan
from reconfig.world import world_for

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENES = (
    "three-arms-ellipse",
    "three-arms-ellipse-obstacle",
    "disc-vertical",
    "rounded-polygon",
    "spatial-sphere",
    "spatial-ellipsoid",
    "spatial-cylinder",
)
OUT = Path(__file__).resolve().parent / "results" / "06_executable_plans"


def holding_usages(document: dict) -> np.ndarray:
    """Every holding contact-step's friction usage, from the plan file's fields."""
    return np.array(
        [
            c["friction_usage"]
            for s in document["steps"]
            for c in s["contacts"]
            if c["mode"] != "slide" and c["friction_usage"] is not None
        ]
    )


def usage_row(document: dict) -> dict:
    usage = holding_usages(document)
    return {
        "contact_steps": int(usage.size),
        "median_usage": float(np.median(usage)),
        "worst_usage": float(np.max(usage)),
        "share_above_0.95": float(np.mean(usage > 0.95)),
        "smallest_step_margin": float(min(s["min_margin"] for s in document["steps"])),
        "fewest_holding": fewest_holding(document),
    }


def fewest_holding(document: dict) -> int:
    """The fewest contacts fixed or rolling in any motion of the plan (a step's modes
    are those of the motion from it; the last step is at rest)."""
    return min(sum(c["mode"] != "slide" for c in s["contacts"]) for s in document["steps"][:-1])


def replay_row(document: dict, scene) -> dict:
    settings = ReplaySettings()
    result = replay_plan(document, scene, settings)
    judged = verdict(result, settings)
    position, rotation = result.position_error, result.rotation_error
    return {
        "worst_position_error_m": float(np.nanmax(position)),
        "worst_rotation_error_rad": float(np.nanmax(rotation)),
        "final_position_error_m": float(position[-1]),
        "final_rotation_error_rad": float(rotation[-1]),
        "dropped_at": result.dropped_at,
        "passed": judged.passed,
        "reasons": list(judged.reasons),
        "replay_wall_s": result.wall_time,
    }


def at_the_edge(scene, result) -> dict:
    """The plan's segments again, their forces refined at ``target_margin`` 0."""
    edge_scene = dataclasses.replace(
        scene, forces=dataclasses.replace(scene.forces, target_margin=0.0)
    )
    accepted = [a.result for a in result.attempts if a.accepted]
    steps = world_for(scene).join(edge_scene, accepted)
    return steps.document(
        status=result.status,
        message="",
        seed=scene.annealer.seed,
        subgoals=result.document["subgoals"],
        stats=plan_stats(result.searches, result.attempts, accepted, steps.forces, 0.0),
    )


def run(name: str) -> dict:
    scene = load_scene(EXAMPLES / f"{name}.toml")
    t0 = time.perf_counter()
    result = plan(scene)
    seconds = time.perf_counter() - t0
    row = {"scene": name, "status": result.status, "message": result.message, "plan_s": seconds}
    if not result.solved:
        return row
    report = verify_plan(result.document, scene)
    margin = result.document["stats"]["friction_margin"]
    row["margin"] = {**usage_row(result.document), **margin, "verify_ok": report.ok}
    row["margin"]["replay"] = replay_row(result.document, scene)
    edge = at_the_edge(scene, result)
    row["edge"] = {**usage_row(edge), "verify_ok": verify_plan(edge, scene).ok}
    row["edge"]["replay"] = replay_row(edge, scene)
    return row


def report(rows: list[dict]) -> str:
    lines = [
        "# Executable plans: friction margin and MuJoCo replay",
        "",
        "Holding contacts: fixed and rolling contact-steps. Edge: the same plan's forces "
        "refined at target_margin 0 (minimum norm, on the cones' edges).",
        "",
        "| scene | forces | median usage | worst usage | >0.95 | smallest margin "
        "| fewest holding | verify | replay worst (mm, rad) | final (mm, rad) | replay |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        if row["status"] != "solved":
            lines.append(f"| {row['scene']} | plan failed: {row['message']} |")
            continue
        for kind in ("edge", "margin"):
            r = row[kind]
            p = r["replay"]
            dropped = f"dropped at {p['dropped_at']}" if p["dropped_at"] is not None else ""
            lines.append(
                f"| {row['scene']} | {kind} | {r['median_usage']:.3f} | {r['worst_usage']:.3f} "
                f"| {100 * r['share_above_0.95']:.0f}% | {r['smallest_step_margin']:.3f} "
                f"| {r.get('fewest_holding', '-')} | {'ok' if r['verify_ok'] else 'FAIL'} "
                f"| {1e3 * p['worst_position_error_m']:.2f}, {p['worst_rotation_error_rad']:.3f} "
                f"| {1e3 * p['final_position_error_m']:.2f}, {p['final_rotation_error_rad']:.3f} "
                f"| {'pass' if p['passed'] else 'FAIL'} {dropped} |"
            )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    return scene_rows.main(
        "python -m experiments.06_executable_plans", SCENES, OUT, run, report, argv
    )


if __name__ == "__main__":
    raise SystemExit(main())
