"""End to end: ``reconfig plan`` on a small scene, then ``verify`` and ``animate`` on it.

The plan is made once per module (a disc in a vertical plane, moved 1.5 cm and turned
0.3 rad, with a small annealer) and every test reads its outputs.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from reconfig.app.cli import main
from reconfig.config.loading import parse_scene
from reconfig.io.plan_file import read_plan
from reconfig.planar.placement import place_agents
from reconfig.verify import verify_file
from tests.scenes import disc_scene, toml_text

# Whole plans through the CLI, end to end: run by .ci/run's slow pass.
pytestmark = pytest.mark.slow

SMALL = ["--chains", "32", "--iterations", "150"]


def _small_disc() -> dict:
    data = disc_scene()
    data["name"] = "e2e-disc"
    data["object"]["goal"] = [0.015, 0.305, 0.3]
    return data


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plan")
    scene_path = folder / "disc.toml"
    scene_path.write_text(toml_text(_small_disc()))
    code = main(["plan", str(scene_path), "-o", str(folder / "out"), "-q", *SMALL])
    return code, folder / "out", scene_path


def test_plan_solves_and_writes_every_output(planned, capsys):
    code, out, _ = planned
    assert code == 0
    for name in ("plan.json", "traces.npz", "path.png", "convergence.png", "forces.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "scene.toml").read_bytes() == planned[2].read_bytes()
    assert not list(out.glob(".*.tmp"))  # no temporary left behind


def test_plan_file_follows_the_format_and_reaches_the_goal(planned):
    _, out, scene_path = planned
    plan = read_plan(out / "plan.json")
    data = _small_disc()
    assert plan["status"] == "solved" and plan["message"] == ""
    assert np.allclose(plan["steps"][0]["object_pose"], data["object"]["start"], atol=1e-12)
    assert np.allclose(plan["steps"][-1]["object_pose"], data["object"]["goal"], atol=1e-12)
    poses = np.array([s["object_pose"] for s in plan["steps"]])
    assert np.max(np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)) <= 0.005 + 1e-9
    assert np.max(np.abs(np.diff(poses[:, 2]))) <= 0.05 + 1e-9
    import hashlib

    assert plan["scene_sha256"] == hashlib.sha256(scene_path.read_bytes()).hexdigest()
    with np.load(out / "traces.npz") as traces:
        assert traces["attempt0_traces"].shape[1] == 32
        assert traces["accepted"].any()


def test_verify_passes_on_the_plan(planned, capsys):
    _, out, _ = planned
    assert main(["verify", str(out / "plan.json")]) == 0
    text = capsys.readouterr().out
    assert "equilibrium" in text and "FAIL" not in text


def _tampered(out: Path, tmp_path: Path, change) -> Path:
    folder = tmp_path / "tampered"
    folder.mkdir()
    shutil.copy(out / "scene.toml", folder / "scene.toml")
    plan = json.loads((out / "plan.json").read_text())
    change(plan)
    (folder / "plan.json").write_text(json.dumps(plan))
    return folder / "plan.json"


@pytest.mark.parametrize(
    "what, change, check",
    [
        (
            "force",
            lambda p: p["steps"][3]["contacts"][1]["force"].__setitem__(0, 0.0),
            "equilibrium",
        ),
        (
            "joint",
            lambda p: _bump(p["steps"][4]["contacts"][0]["q"], 0, 0.01),
            "fingertip on contact",
        ),
        ("pose", lambda p: _bump(p["steps"][5]["object_pose"], 1, 0.001), "contact on object"),
    ],
)
def test_verify_rejects_a_tampered_plan(planned, tmp_path, capsys, what, change, check):
    _, out, _ = planned
    path = _tampered(out, tmp_path, change)
    assert main(["verify", str(path)]) == 1, what
    report = verify_file(path)
    assert not report.check(check).ok, (what, check)


def _bump(values, index, amount):
    values[index] += amount


def test_animate_writes_a_gif_of_the_plan(planned, tmp_path):
    _, out, _ = planned
    gif = tmp_path / "plan.gif"
    assert main(["animate", str(out / "plan.json"), "-o", str(gif)]) == 0
    steps = len(read_plan(out / "plan.json")["steps"])
    with Image.open(gif) as image:
        assert image.n_frames == min(steps, 120)


def test_invalid_scene_writes_nothing(tmp_path, capsys):
    data = _small_disc()
    data["object"]["mass"] = -1.0
    scene_path = tmp_path / "bad.toml"
    scene_path.write_text(toml_text(data))
    out = tmp_path / "out"
    assert main(["plan", str(scene_path), "-o", str(out), "-q"]) == 2
    assert "object.mass" in capsys.readouterr().err
    assert not out.exists()


def test_unsolvable_scene_writes_a_failed_plan_naming_segment_and_constraint(tmp_path, capsys):
    """Joint limits 0.02 rad around the start configuration: the start is a valid grasp,
    but no motion can carry the disc 1.5 cm."""
    data = _small_disc()
    data["planner"] = {"max_replans": 0}
    placements = place_agents(parse_scene(copy.deepcopy(data)))
    for agent, placement in zip(data["agents"], placements, strict=True):
        agent["joint_limits"] = [[float(q) - 0.02, float(q) + 0.02] for q in placement.q]
    scene_path = tmp_path / "stuck.toml"
    scene_path.write_text(toml_text(data))
    out = tmp_path / "out"
    code = main(
        ["plan", str(scene_path), "-o", str(out), "-q", "--chains", "16", "--iterations", "50"]
    )
    assert code == 1
    plan = read_plan(out / "plan.json")
    assert plan["status"] == "failed"
    assert "segment 1" in plan["message"] and "joint limit" in plan["message"]
    assert plan["steps"][0]["object_pose"] == data["object"]["start"]
    # What it reached is consistent with its scene, even though the goal was not reached.
    assert verify_file(out / "plan.json").ok
    assert "why:" in capsys.readouterr().out
    assert math.isfinite(json.loads((out / "timings.json").read_text())["total_s"])


def test_the_same_seed_gives_a_byte_identical_plan_file(planned, tmp_path):
    _, out, scene_path = planned
    again = tmp_path / "again"
    assert main(["plan", str(scene_path), "-o", str(again), "-q", *SMALL]) == 0
    assert (again / "plan.json").read_bytes() == (out / "plan.json").read_bytes()
    other = tmp_path / "other"
    assert main(["plan", str(scene_path), "-o", str(other), "-q", *SMALL, "--seed", "9"]) == 0
    assert (other / "plan.json").read_bytes() != (out / "plan.json").read_bytes()


def test_an_interrupt_while_writing_leaves_no_partial_file(planned, tmp_path, monkeypatch):
    """Ctrl-C in the middle of writing the outputs: the command exits 130, no plan.json
    (it is written last), no temporary file, and every file there is complete."""
    from reconfig.io import plan_outputs

    _, _, scene_path = planned

    def interrupted(path, *args, **kwargs):
        with plan_outputs.atomic_path(path) as temporary:
            temporary.write_bytes(b"\x89PNG half a figure")
            raise KeyboardInterrupt

    monkeypatch.setattr(plan_outputs, "save_plan_forces_figure", interrupted)
    out = tmp_path / "out"
    assert main(["plan", str(scene_path), "-o", str(out), "-q", *SMALL]) == 130
    names = sorted(p.name for p in out.iterdir())
    assert "plan.json" not in names and "forces.png" not in names
    assert not [n for n in names if n.endswith(".tmp")]
    with np.load(out / "traces.npz") as traces:  # what was written is whole
        assert traces["energy"].shape == traces["accepted"].shape == traces["depth"].shape
    for name in ("path.png", "convergence.png"):
        with Image.open(out / name) as image:
            image.verify()


@pytest.mark.xfail(
    strict=False,
    reason="known bug, open: in the slow pass on 2 cores the SIGINT is lost (the plan "
    "runs on, exit 0 or no exit in 60 s) twice in two runs after the schedule change; "
    "alone and beside CPU-bound jobs it passes in 5-13 s",
)
def test_ctrl_c_during_planning_writes_nothing(tmp_path):
    """A real SIGINT to ``reconfig plan`` while it plans: exit 130, no output. The signal
    is sent once the process shows it has begun the local planner (its progress bar on a
    terminal), not after a fixed sleep that a loaded machine can outrun."""
    import fcntl
    import os
    import pty
    import select
    import signal
    import struct
    import subprocess
    import sys
    import termios
    import time

    scene_path = tmp_path / "disc.toml"
    # A search that cannot end early and would take many minutes: the plan must still be
    # running when the signal lands, however late a loaded machine lets this test read
    # the progress bar (with early stops, the whole plan took 34 s under the slow pass).
    data = _small_disc()
    data["annealer"] = {**data.get("annealer", {}), "iterations": 200_000, "stop_energy": 0.0}
    data["annealer"]["patience_blocks"] = 0
    scene_path.write_text(toml_text(data))
    out = tmp_path / "out"
    terminal, stderr = pty.openpty()  # progress is drawn only on a terminal, with a width
    fcntl.ioctl(stderr, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    process = subprocess.Popen(
        [sys.executable, "-m", "reconfig", "plan", str(scene_path), "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=stderr,
        env={**os.environ, "RECONFIG_CACHE_DIR": "off"},  # it compiles: still busy then
    )
    os.close(stderr)

    def read(until: bytes | None, seconds: float) -> bytes:
        seen, deadline = b"", time.monotonic() + seconds
        while time.monotonic() < deadline and (until is None or until not in seen):
            if select.select([terminal], [], [], 0.5)[0]:
                try:
                    chunk = os.read(terminal, 4096)
                except OSError:  # the process closed its end
                    break
                if not chunk:
                    break
                seen += chunk
            elif process.poll() is not None:
                break
        return seen

    try:
        started = read(b"segment 1/", 300)  # compiling the annealer now
        assert b"segment 1/" in started, started[-2000:]
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
        err = (started + read(None, 5)).decode(errors="replace")
    finally:
        process.kill()
        os.close(terminal)
    assert process.returncode == 130, err[-2000:]
    assert "interrupted" in err and "Traceback" not in err
    assert not out.exists() or not list(out.iterdir())
