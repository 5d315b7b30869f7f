"""Write the viewer tests' spatial plans: ``python -m tests.viewer.make_plans``.

Two short scenes (``tests/short_scenes.py``: ``spatial-sphere`` with its pillar mesh
and ``hand-sphere`` on the Panda's hand, each with a goal one segment away) are planned
with ``reconfig plan`` and their ``plan.json``, ``scene.toml`` and the files the scene
names are kept in ``tests/viewer/plans/<spatial|hand>/``. The browser tests draw these
plans rather than planning them (minutes of compiling); ``test_browser.py`` checks that
each still passes ``reconfig verify``, so a change to the plan format or the model
that they no longer meet fails there, and this script writes them anew."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from reconfig.app.cli import main as cli
from tests.short_scenes import short_scene

PLANS = Path(__file__).resolve().parent / "plans"
SPHERE_GOAL = "goal = [-0.04, 0.0, 0.30, 0.9950041652780258, 0.09983341664682815, 0.0, 0.0]"
HAND_GOAL = "goal = [0.46, 0.0, 0.3, 0.9950041652780258, 0.09983341664682815, 0.0, 0.0]"
SCENES = {
    "spatial": ("spatial-sphere", SPHERE_GOAL, "short", ["meshes/pillar.stl"]),
    "hand": ("hand-sphere", HAND_GOAL, "short-hand", ["robots/panda-hand.urdf"]),
}


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        for example, (name, goal, short, files) in SCENES.items():
            scene = short_scene(name, goal, Path(tmp), short, files)
            out = Path(tmp) / example
            if cli(["plan", str(scene), "-o", str(out), "-q"]) != 0:
                raise SystemExit(f"{example}: the short scene did not plan")
            target = PLANS / example
            shutil.rmtree(target, ignore_errors=True)
            target.mkdir(parents=True)
            for relative in ["plan.json", "scene.toml", *files]:
                source = out / relative if (out / relative).exists() else Path(tmp) / relative
                (target / relative).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source, target / relative)
            print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
