"""The paper's application: three planar arms reorient and translate a grasped object.

``python experiments/01_application.py [SCENE ...] [-o DIR] [--seed N]`` plans each scene
(default: the three-arm ellipse, a quarter turn and 5 cm, and the same move past a box),
re-checks the plan with ``reconfig verify``, animates it, and writes per scene
``DIR/<scene>/`` (everything ``reconfig plan`` writes, plus ``plan.gif``) and
``DIR/results.json``: status, message, steps, segments, attempts, replans, A*
expansions, timings and the verifier's worst residuals.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from reconfig import pipeline
from reconfig.config.loading import load_scene, override_settings
from reconfig.io.atomic_files import atomic_write_text
from reconfig.io.plan_outputs import write_plan_outputs
from reconfig.planar.animation import save_plan_animation
from reconfig.verify import verify_file

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
DEFAULT_SCENES = ("three-arms-ellipse.toml", "three-arms-ellipse-obstacle.toml")
DEFAULT_OUTPUT = Path(__file__).resolve().parent / "results" / "01_application"


def run(scene_path: Path, folder: Path, seed: int | None) -> dict:
    scene = load_scene(scene_path)
    if seed is not None:
        scene = override_settings(scene, {"annealer.seed": seed})
    result = pipeline.plan(scene)
    folder.mkdir(parents=True, exist_ok=True)
    write_plan_outputs(result, scene, folder)
    save_plan_animation(folder / "plan.gif", scene, result.document)
    report = verify_file(folder / "plan.json")
    stats = result.document["stats"]
    return {
        "scene": scene.name,
        "status": result.status,
        "message": result.message,
        "steps": len(result.document["steps"]),
        "segments": stats["segments"],
        "attempts": len(stats["attempts"]),
        "replans": stats["replans"],
        "astar_expansions": stats["astar_expansions"],
        "timings_s": {k: round(v, 3) for k, v in result.timings.items()},
        "verified": report.ok,
        "worst_residuals": {c.name: c.worst for c in report.checks},
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python experiments/01_application.py")
    parser.add_argument("scenes", nargs="*", default=[str(EXAMPLES / s) for s in DEFAULT_SCENES])
    parser.add_argument("-o", "--output", default=str(DEFAULT_OUTPUT))
    parser.add_argument("--seed", type=int, default=None)
    args = parser.parse_args(argv)
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    rows = []
    for path in args.scenes:
        row = run(Path(path), output / Path(path).stem, args.seed)
        rows.append(row)
        print(
            f"{row['scene']}: {row['status']}, {row['steps']} steps, {row['segments']} segments, "
            f"{row['attempts']} attempts, verified {row['verified']}, "
            f"{row['timings_s']['total_s']:.1f} s {row['message']}"
        )
    atomic_write_text(output / "results.json", json.dumps(rows, indent=1) + "\n")
    return 0 if all(r["status"] == "solved" and r["verified"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
