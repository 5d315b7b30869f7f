"""A signal sent to the ``reconfig sweep`` process alone (as ``kill PID`` or a job
scheduler sends it, not a Ctrl-C that reaches its whole process group): the sweep ends
its worker processes, exits with 128 + the signal's number, keeps every recorded run
whole, and a second sweep resumes with nothing lost and nothing run twice.

The processes are read from ``/proc`` (Linux): each one as its pid and start time, so a
pid that the system hands out again is not taken for the same process.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reconfig.io.plan_file import read_plan
from reconfig.sweeps.results import RESULTS
from reconfig.sweeps.sweep_file import load_sweep
from reconfig.sweeps.worker import execute_run
from tests.paths import ROOT
from tests.scenes import disc_scene, toml_text

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads /proc (Linux)"),
]

RUNS = 4
SWEEP = """
name = "signals"
scenes = ["disc.toml"]
seeds = [0, 1]
workers = 2
[settings]
annealer.chains = 32
annealer.iterations = 150
planner.max_replans = 0
[methods]
greedy = { annealer.method = "greedy" }
random = { annealer.method = "random" }
"""


def _sweep_file(folder: Path) -> Path:
    data = disc_scene()
    data["name"] = "signals-disc"
    data["object"]["goal"] = [0.015, 0.305, 0.3]
    (folder / "disc.toml").write_text(toml_text(data))
    path = folder / "sweep.toml"
    path.write_text(SWEEP)
    return path


@pytest.fixture(scope="module", autouse=True)
def _compiled(tmp_path_factory):
    """One run of each of the sweep's methods made here first, as a worker makes it
    (plan and re-check), so the session's compilation cache holds their kernels and the
    sweep's two workers load them instead of compiling the same kernels side by side
    (on two cores, with the other test worker's tests beside them, that took minutes)."""
    path = _sweep_file(tmp_path_factory.mktemp("warm"))
    first = {}
    for run in load_sweep(path).runs:
        first.setdefault(run.method, run)
    for run in first.values():
        result = execute_run({**dataclasses.asdict(run), "run": run.run_id})
        assert result["record"]["status"] != "error", result["record"].get("traceback")


def _identity(pid: int) -> tuple[int, str] | None:
    """(pid, start time in clock ticks) of a live process, None for one gone (or a
    zombie: dead, only not yet reaped by its new parent)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (name) "
    return None if fields[0] in ("Z", "X") else (pid, fields[19])


def _descendants(pid: int) -> dict[tuple[int, str], str]:
    """Every live descendant of ``pid``: its identity -> its command line."""
    found, stack = {}, [pid]
    while stack:
        for task in Path(f"/proc/{stack.pop()}/task").glob("*"):
            try:
                children = (task / "children").read_text().split()
            except OSError:
                continue
            for child in map(int, children):
                identity = _identity(child)
                if identity is not None and identity not in found:
                    try:
                        command = Path(f"/proc/{child}/cmdline").read_bytes()
                    except OSError:
                        continue
                    found[identity] = command.replace(b"\0", b" ").decode(errors="replace")
                    stack.append(child)
    return found


def _alive(identities) -> list[tuple[int, str]]:
    return [i for i in identities if _identity(i[0]) == i]


def _complete_records(results: Path) -> list[dict]:
    """The records of ``results``, checking that every line is whole JSON."""
    data = results.read_bytes()
    assert not data or data.endswith(b"\n"), "a half-written last line"
    return [json.loads(line) for line in data.splitlines()]


@pytest.mark.parametrize(
    "stop", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name
)
def test_a_signal_to_the_sweep_alone_ends_its_workers_and_it_resumes(tmp_path, stop):
    path = _sweep_file(tmp_path)
    out = tmp_path / "out"
    results = out / RESULTS
    command = [sys.executable, "-m", "reconfig", "sweep", str(path), "-o", str(out), "-q"]
    # Its own session: the signal reaches the sweep's process alone, not its workers.
    # Its output goes to files: workers that outlived it would hold pipes open.
    with open(tmp_path / "stdout", "wb") as stdout, open(tmp_path / "stderr", "wb") as stderr:
        process = subprocess.Popen(
            command, cwd=ROOT, start_new_session=True, stdout=stdout, stderr=stderr
        )
    tree, workers = {}, []
    try:
        deadline = time.monotonic() + 480
        while time.monotonic() < deadline and process.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= 1:
                break
            time.sleep(0.02)
        tree = _descendants(process.pid)
        workers = [i for i, line in tree.items() if "spawn_main" in line]
        os.kill(process.pid, stop)
        signalled = time.monotonic()
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
        exited, returncode = time.monotonic(), process.poll()
        alive_at_exit = {tree[i] for i in _alive(workers)}
        while _alive(tree) and time.monotonic() < exited + 10:
            time.sleep(0.1)
        survivors = {tree[i] for i in _alive(tree)}
    finally:  # leave nothing behind, whatever the test finds
        for pid, _ in _alive(tree):
            os.kill(pid, signal.SIGKILL)
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert workers, f"no worker process was running at the signal: {tree}"
    assert not survivors, f"processes of the sweep outlived it by 10 s: {survivors}"
    if stop != signal.SIGKILL:
        # The sweep waited for its workers: none was left running when it exited.
        assert not alive_at_exit, f"workers still running when the sweep exited: {tree}"
        err = (tmp_path / "stderr").read_text()
        assert returncode == 128 + stop, err[-2000:]
        assert f"interrupted by {stop.name}" in (tmp_path / "stdout").read_text()
        assert "Traceback" not in err
        assert exited - signalled < 15
    else:
        assert returncode == -signal.SIGKILL

    # Every recorded run is whole: complete lines, each with its plan; no run folder
    # without its plan and no temporary left.
    before = results.read_bytes()
    records = _complete_records(results)
    assert 1 <= len(records) < RUNS, "the sweep was not stopped mid-sweep"
    plans = set()
    for record in records:
        if record["plan"] is not None:
            assert read_plan(out / record["plan"])["seed"] == record["seed"]
            plans.add(record["plan"])
    if stop != signal.SIGKILL:  # (a kill may cut a run's plan from its record)
        folders = {p.relative_to(out).as_posix() for p in (out / "runs").iterdir()}
        assert folders == {Path(p).parent.as_posix() for p in plans}
        assert not list(out.rglob(".*.tmp"))

    if stop == signal.SIGKILL:
        return  # resuming after a kill: tests/sweeps/test_sweep.py
    # Started again, it runs exactly the runs not recorded.
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    after = results.read_bytes()
    assert after.startswith(before)  # nothing recorded was lost or rewritten
    final = _complete_records(results)
    errors = [r["message"] for r in final if r["status"] == "error"]
    assert again.returncode == (1 if errors else 0), (errors, again.stderr[-2000:])
    assert f"({len(records)} earlier; this time {RUNS - len(records)}:" in again.stdout
    ids = sorted(r["run"] for r in final)
    assert ids == sorted(r.run_id for r in load_sweep(path).runs)  # every run, once
