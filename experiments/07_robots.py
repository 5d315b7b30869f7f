"""Robots from URDF: the hand on the Panda and the URDF arms, planned, verified, replayed.

``python -m experiments.07_robots [--scenes NAME ...] [-o DIR] [--keep]`` writes
``results.json`` and ``report.md`` to ``DIR`` (default ``experiments/results/07_robots/``).

Each example (``examples/hand-*.toml``: a Franka Panda carrying a three-fingered hand,
``examples/urdf-arms-*.toml``: the spatial examples' three arms as URDF robots) is
planned with its own settings, checked by ``reconfig verify`` and replayed in MuJoCo
(``reconfig.replay``, default settings, as experiment 06). Reported per plan: the plan's
seconds, steps and status; how many contact-steps (the motions from each step but the
last) roll, slide or stay fixed; for a robot carrying several fingertips (a hand) the
object's rotation relative to its palm, the link the fingertips' chains share (the
angle of ``R_palm^T R_object`` against the start's: at the end and the largest along
the plan, rad), the share of it that the fingers' contacts account for.
"""

from __future__ import annotations

import importlib
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from experiments import scene_rows
from kernels.lie import se3
from kernels.spatial import robots as kr
from reconfig.config.loading import load_scene
from reconfig.pipeline import plan
from reconfig.spatial.robot_model import joint_vectors, scene_robots
from reconfig.verify import verify_plan

executable = importlib.import_module("experiments.06_executable_plans")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENES = (
    "hand-sphere-roll",
    "hand-sphere",
    "hand-ellipsoid",
    "hand-cylinder",
    "urdf-arms-sphere",
    "urdf-arms-ellipsoid",
    "urdf-arms-cylinder",
)
OUT = Path(__file__).resolve().parent / "results" / "07_robots"


def mode_shares(document: dict) -> dict:
    """Contact-steps of the motions (every step but the last) by mode."""
    modes = [c["mode"] for s in document["steps"][:-1] for c in s["contacts"]]
    total = max(len(modes), 1)
    return {m: modes.count(m) / total for m in ("fixed", "roll", "slide")} | {
        "contact_steps": len(modes)
    }


def palm_link(robots, agents: list[int]) -> int:
    """The link nearest the tips that every one of ``agents``' fingertip chains passes
    (their deepest common ancestor): a hand's palm."""
    parents = robots.kernel.layout.structure.parents

    def chain(link):
        out = [link]
        while parents[out[-1]] >= 0:
            out.append(parents[out[-1]])
        return out

    chains = [chain(robots.kernel.layout.tip_links[i]) for i in agents]
    shared = set(chains[0]).intersection(*chains[1:])
    return next(link for link in chains[0] if link in shared)


def palm_rotation(scene, document: dict) -> dict | None:
    """The object's rotation relative to the palm of the robot carrying the most
    fingertips (None when every robot carries one): at the end and the largest, rad."""
    robots = scene_robots(scene)
    counts = np.bincount(robots.agent_robot)
    r = int(np.argmax(counts))
    if counts[r] < 2:
        return None
    agents = [i for i, a in enumerate(robots.agent_robot) if a == r]
    palm = palm_link(robots, agents)
    q = joint_vectors(robots, scene, document)
    poses = np.array([s["object_pose"] for s in document["steps"]])
    angles = []
    for k in range(len(q)):
        R_palm = np.asarray(kr.link_poses(robots.kernel, jnp.asarray(q[k]))[palm, :3, :3])
        R_object = np.asarray(se3.quat_to_matrix(jnp.asarray(poses[k, 3:])))
        relative = R_palm.T @ R_object
        if k == 0:
            start = relative
        change = relative @ start.T
        angles.append(float(np.arccos(np.clip((np.trace(change) - 1) / 2, -1.0, 1.0))))
    world = float(se3.rotation_angle(jnp.asarray(poses[0, 3:]), jnp.asarray(poses[-1, 3:])))
    return {
        "palm_link": robots.robots[r].tree.links[palm - robots.robots[r].link_offset],
        "relative_final_rad": angles[-1],
        "relative_largest_rad": max(angles),
        "object_turn_rad": world,
    }


def run(name: str) -> dict:
    scene = load_scene(EXAMPLES / f"{name}.toml")
    t0 = time.perf_counter()
    result = plan(scene)
    seconds = time.perf_counter() - t0
    document = result.document
    row = {
        "scene": name,
        "status": result.status,
        "message": result.message,
        "plan_s": seconds,
        "compile_s": result.timings.get("compile_s"),
        "steps": len(document["steps"]),
    }
    if not result.solved:
        return row
    row["modes"] = mode_shares(document)
    row["palm"] = palm_rotation(scene, document)
    row["verify_ok"] = verify_plan(document, scene).ok
    row["usage"] = executable.usage_row(document)
    row["replay"] = executable.replay_row(document, scene)
    return row


def report(rows: list[dict]) -> str:
    lines = [
        "# Robots from URDF: plans, verify, MuJoCo replay",
        "",
        "Modes: the contact-steps of every motion. Palm: the object's rotation relative to "
        "the hand's palm (end / largest), against its turn in the world.",
        "",
        "| scene | plan s | steps | fixed / roll / slide | palm: relative end, largest / "
        "world (rad) | smallest margin | verify | replay worst (mm, rad) | replay |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        if row["status"] != "solved":
            lines.append(
                f"| {row['scene']} | {row['plan_s']:.0f} | {row['steps']} | plan failed: "
                f"{row['message']} |"
            )
            continue
        m, p, palm = row["modes"], row["replay"], row["palm"]
        turned = (
            f"{palm['relative_final_rad']:.3f}, {palm['relative_largest_rad']:.3f} / "
            f"{palm['object_turn_rad']:.3f}"
            if palm
            else "-"
        )
        dropped = f" dropped at {p['dropped_at']}" if p["dropped_at"] is not None else ""
        lines.append(
            f"| {row['scene']} | {row['plan_s']:.0f} | {row['steps']} "
            f"| {100 * m['fixed']:.0f}% / {100 * m['roll']:.0f}% / {100 * m['slide']:.0f}% "
            f"| {turned} | {row['usage']['smallest_step_margin']:.3f} "
            f"| {'ok' if row['verify_ok'] else 'FAIL'} "
            f"| {1e3 * p['worst_position_error_m']:.2f}, {p['worst_rotation_error_rad']:.3f} "
            f"| {'pass' if p['passed'] else 'FAIL'}{dropped} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    return scene_rows.main("python -m experiments.07_robots", SCENES, OUT, run, report, argv)


if __name__ == "__main__":
    raise SystemExit(main())
