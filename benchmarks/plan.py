"""Whole plans: ``plan.<scene>.wall_s`` (cold) and ``plan.<scene>.warm_s`` per example.

Each scene is planned in a fresh Python process, so nothing is compiled yet:

- ``wall_s``: the first ``reconfig.pipeline.plan`` in the process, compilation included, with
  JAX's persistent compilation cache off (a first run on a new machine);
- ``warm_s``: a second ``plan`` of the same scene in the same process;
- ``cached_s``: the first plan of another fresh process whose persistent cache holds
  the first process's executables (what ``reconfig plan`` gives from its second run on,
  since the command keeps that cache).

Import time (``import reconfig``, JAX) is reported apart as ``plan.import_s``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENES = ("three-arms-ellipse", "three-arms-ellipse-obstacle", "disc-vertical", "rounded-polygon")


def _one(scene_name: str, repeats: int) -> dict:
    """Run in a child process: plan the scene ``repeats + 1`` times."""
    t0 = time.perf_counter()
    from reconfig.config.loading import load_scene
    from reconfig.pipeline import plan

    import_s = time.perf_counter() - t0
    scene = load_scene(EXAMPLES / f"{scene_name}.toml")  # either world: one pipeline
    times, statuses, compile_s = [], [], 0.0
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        result = plan(scene)
        times.append(time.perf_counter() - t0)
        statuses.append(result.status)
        compile_s = compile_s or result.timings["compile_s"]
    return dict(
        import_s=import_s,
        first_s=times[0],
        warm_s=min(times[1:]) if repeats else float("nan"),
        compile_s=compile_s,
        statuses=statuses,
        steps=len(result.document["steps"]),
        attempts=len(result.attempts),
    )


def _child(scene_name: str, repeats: int, cache: str) -> dict:
    env = {"RECONFIG_CACHE_DIR": cache}
    code = (
        "import json, sys\n"
        "from reconfig.app.runtime import enable_compilation_cache\n"
        "enable_compilation_cache()\n"
        "from benchmarks.plan import _one\n"
        f"print('RESULT ' + json.dumps(_one({scene_name!r}, {repeats})))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, **env},
        cwd=Path(__file__).resolve().parent.parent,
        check=True,
    )
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def measure(scenes=SCENES, repeats: int = 1, cached=("three-arms-ellipse",)) -> list[tuple]:
    """Rows ``(name, value, unit, notes)``; ``cached_s`` only for the scenes in
    ``cached`` (two more fresh processes each)."""
    rows = []
    for name in scenes:
        cold = _child(name, repeats, "off")
        solved = all(s == "solved" for s in cold["statuses"])
        notes = (
            f"{cold['steps']} steps, {cold['attempts']} local attempts, "
            f"{'solved' if solved else 'NOT solved: ' + ','.join(cold['statuses'])}; "
            f"compile {cold['compile_s']:.1f} s of the cold run"
        )
        rows += [
            (f"plan.{name}.wall_s", cold["first_s"], "s", "fresh process, no disk cache; " + notes),
            (f"plan.{name}.warm_s", cold["warm_s"], "s", f"best of {repeats} in-process repeats"),
        ]
        if name in cached:
            with tempfile.TemporaryDirectory() as cache:
                _child(name, 0, cache)  # fill the persistent cache
                again = _child(name, 0, cache)
            rows.append(
                (f"plan.{name}.cached_s", again["first_s"], "s", "fresh process, disk cache filled")
            )
        rows.append(("plan.import_s", cold["import_s"], "s", "import reconfig.pipeline"))
    # One import row is enough.
    seen, unique = set(), []
    for row in rows:
        if row[0] not in seen:
            seen.add(row[0])
            unique.append(row)
    return unique


if __name__ == "__main__":
    for row in measure(sys.argv[1:] or SCENES):
        print(row)
