"""``reconfig sweep`` and ``reconfig report``: validation, results file, resumption, Ray.

The end-to-end tests plan the small disc of ``tests.planar.test_plan_pipeline`` with its
annealer budget. Worker processes load what is compiled from the test session's JAX
compilation cache (``tests/conftest.py``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reconfig import pipeline
from reconfig.app.cli import main
from reconfig.config.loading import load_scene, override_settings
from reconfig.errors import ReconfigError
from reconfig.io.plan_file import dumps, read_plan
from reconfig.sweeps.report import write_report
from reconfig.sweeps.results import RESULTS, ResultsFile, read_results
from reconfig.sweeps.runner import run_sweep
from reconfig.sweeps.sweep_file import SweepError, load_sweep, parse_sweep
from reconfig.verify import verify_file
from tests.paths import ROOT
from tests.scenes import disc_scene, toml_text


def _disc_file(folder: Path) -> Path:
    data = disc_scene()
    data["name"] = "sweep-disc"
    data["object"]["goal"] = [0.015, 0.305, 0.3]
    path = folder / "disc.toml"
    path.write_text(toml_text(data))
    return path


def _sweep_file(folder: Path, body: str) -> Path:
    _disc_file(folder)
    path = folder / "sweep.toml"
    path.write_text(body)
    return path


SMALL_SWEEP = """
name = "tiny"
scenes = ["disc.toml"]
seeds = [0, 1]
[settings]
annealer.chains = 32
annealer.iterations = 150
planner.max_replans = 0
[methods]
greedy = { annealer.method = "greedy" }
random = { annealer.method = "random" }
"""


# ------------------------------------------------------------------ the sweep file


def test_a_sweep_is_every_combination_of_scene_method_grid_point_and_seed(tmp_path):
    path = _sweep_file(
        tmp_path,
        SMALL_SWEEP.replace("[methods]", "[grid]\nannealer.block_iterations = [25, 50]\n[methods]"),
    )
    sweep = load_sweep(path)
    combos = {(r.method, r.settings["annealer.block_iterations"], r.seed) for r in sweep.runs}
    assert len(sweep.runs) == len(combos) == 2 * 2 * 2
    run = next(r for r in sweep.runs if r.method == "greedy")
    assert run.settings["annealer.method"] == "greedy" and run.settings["annealer.chains"] == 32
    assert len({r.run_id for r in sweep.runs}) == 8
    # The identity is the content: the same file gives the same ids; other bytes do not.
    assert [r.run_id for r in load_sweep(path).runs] == [r.run_id for r in sweep.runs]
    (tmp_path / "disc.toml").write_text((tmp_path / "disc.toml").read_text() + "\n# edited\n")
    assert not {r.run_id for r in load_sweep(path).runs} & {r.run_id for r in sweep.runs}


def test_variants_list_replaces_the_grid_and_seeds_count(tmp_path):
    body = """
scenes = ["disc.toml"]
seeds = 3
[[variants]]
annealer.chains = 8
[[variants]]
annealer.chains = 16
planner.max_replans = 0
"""
    sweep = load_sweep(
        _sweep_file(tmp_path, body.replace("planner.max_replans", '"planner.max_replans"'))
    )
    assert sorted({r.seed for r in sweep.runs}) == [0, 1, 2]
    assert len(sweep.runs) == 6 and sweep.name == "sweep"
    assert {r.method for r in sweep.runs} == {"annealing"}
    assert {tuple(sorted(r.settings.items())) for r in sweep.runs} == {
        (("annealer.chains", 8),),
        (("annealer.chains", 16), ("planner.max_replans", 0)),
    }


@pytest.mark.parametrize(
    "body, named",
    [
        ('scenes = ["disc.toml"]\nspeed = 3', ["speed: unknown key"]),
        ('scenes = ["nowhere.toml"]', ["scenes[0]: no such file"]),
        ("scenes = []", ["scenes: got []"]),
        ('scenes = ["disc.toml"]\nseeds = [1, 1]', ["seeds: got [1, 1]"]),
        ('scenes = ["disc.toml"]\nseeds = -2', ["seeds: got -2"]),
        ('scenes = ["disc.toml"]\nworkers = 0', ["workers: got 0"]),
        ('scenes = ["disc.toml"]\n[settings]\nannealer.seed = 4', ["settings.annealer.seed"]),
        ('scenes = ["disc.toml"]\n[settings]\nrobot.speed = 4', ["settings.robot"]),
        (
            'scenes = ["disc.toml"]\n[grid]\nannealer.chains = [8, -1]',
            ["grid point annealer.chains=-1", "annealer.chains: got -1"],
        ),
        ('scenes = ["disc.toml"]\n[grid]\nannealer.chains = 8', ["grid.annealer.chains: got 8"]),
        (
            'scenes = ["disc.toml"]\n[methods]\nfast = { annealer.method = "quick" }',
            ["methods.fast", "annealer.method: got 'quick'"],
        ),
        (
            'scenes = ["disc.toml"]\n[methods]\nx = { annealer.method = "greedy", '
            "annealer.parallel_tempering = true }",
            ['allowed: true only with method "annealing"'],
        ),
        ('scenes = ["disc.toml"]\n[grid]\n[[variants]]', ["grid, variants: give one"]),
        ('scenes = ["disc.toml"]\nname = ', ["TOML syntax"]),
    ],
)
def test_bad_sweep_files_name_the_key_before_any_run(tmp_path, capsys, body, named):
    path = _sweep_file(tmp_path, body)
    with pytest.raises(SweepError) as error:
        load_sweep(path)
    for text in named:
        assert text in str(error.value)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "-o", str(out), "-q"]) == 2
    assert "invalid sweep" in capsys.readouterr().err
    assert not out.exists()  # nothing written


def test_a_bad_scene_in_a_sweep_is_a_scene_error_with_its_key(tmp_path):
    path = _sweep_file(tmp_path, 'scenes = ["disc.toml", "bad.toml"]')
    (tmp_path / "bad.toml").write_text('name = "bad"\ndimension = 2\n[object]\nshape = "cube"\n')
    with pytest.raises(SweepError, match=r"bad\.toml: object\.shape"):
        load_sweep(path)


def test_non_utf8_sweep_file_is_a_sweep_error(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_bytes(b'scenes = ["\xff"]')
    with pytest.raises(SweepError, match="not UTF-8"):
        load_sweep(path)


# ------------------------------------------------------------------ the results file


def test_a_cut_last_line_is_skipped_then_cut_off_before_the_next_append(tmp_path):
    with ResultsFile(tmp_path) as results:
        results.append({"run": "a", "status": "solved", "final_energy": float("inf")})
        results.append({"run": "b", "status": "failed"})
    path = tmp_path / RESULTS
    whole = path.read_bytes()
    path.write_bytes(whole + b'{"run": "c", "stat')  # killed while writing run c
    records, warnings = read_results(tmp_path)
    assert sorted(records) == ["a", "b"] and "cut short" in warnings[0]
    assert records["a"]["final_energy"] is None  # JSON has no infinity
    with ResultsFile(tmp_path) as results:
        results.append({"run": "c", "status": "solved"})
        results.append({"run": "a", "status": "error"})  # a retried run: the last counts
    assert path.read_bytes().startswith(whole)
    records, warnings = read_results(tmp_path)
    assert warnings == [] and sorted(records) == ["a", "b", "c"]
    assert records["a"]["status"] == "error"
    assert all(json.loads(line) for line in path.read_text().splitlines())


def test_lines_that_are_not_records_are_skipped_with_their_line_number(tmp_path):
    (tmp_path / RESULTS).write_bytes(b'{"run": "a", "status": "solved"}\n[1, 2]\nnot json\n')
    records, warnings = read_results(tmp_path)
    assert list(records) == ["a"]
    assert [w.rsplit(":", 2)[-2] for w in warnings] == ["2", "3"]


# ------------------------------------------------------------------ running sweeps


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The small sweep, run by one local worker process (it fills the compilation
    cache that the later sweeps load)."""
    folder = tmp_path_factory.mktemp("sweep")
    path = _sweep_file(folder, SMALL_SWEEP)
    summary = run_sweep(load_sweep(path), folder / "out", workers=1, show_progress=False)
    return path, folder / "out", summary


@pytest.mark.slow
def test_every_run_is_recorded_once_with_its_plan(swept):
    path, out, summary = swept
    sweep = load_sweep(path)
    assert summary.complete and summary.ran == 4 and summary.finished_before == 0
    lines = (out / RESULTS).read_text().splitlines()
    records = [json.loads(line) for line in lines]
    assert sorted(r["run"] for r in records) == sorted(r.run_id for r in sweep.runs)
    for r in records:
        assert r["status"] in ("solved", "failed"), r.get("message")
        assert r["worker"]["pid"] != os.getpid() and r["devices"] == 1
        assert r["chains"] == 32 and r["timings"]["total_s"] <= r["wall_s"]
        plan = read_plan(out / r["plan"])
        assert plan["seed"] == r["seed"] and plan["status"] == r["status"]
        assert len(plan["steps"]) == r["steps"]
        trace = r["first_segment"]
        assert np.all(np.diff(trace["best_energy"]) <= 0)  # best so far never rises
        # The worker's re-check agrees with `reconfig verify` on the written plan.
        report = verify_file(out / r["plan"])
        assert r["verified"] == report.ok
        assert r["verify_failures"] == [c.name for c in report.failures]
    solved = [r for r in records if r["status"] == "solved"]
    assert solved, "the tiny sweep solved nothing: the test scene is too hard"
    assert all(r["verified"] for r in solved)


@pytest.mark.slow
def test_a_sweep_run_is_the_plan_that_reconfig_plan_makes(swept):
    """The worker's plan equals one made here, in this process, from the same scene,
    settings and seed: byte for byte once both name the same scene file. (A greedy run:
    its kernels have the shapes of ``test_plan_pipeline``'s plan, compiled already.)"""
    path, out, _ = swept
    records = [json.loads(line) for line in (out / RESULTS).read_text().splitlines()]
    record = next(r for r in records if r["method"] == "greedy")
    scene = load_scene(path.parent / "disc.toml")
    here = pipeline.plan(
        override_settings(scene, {**record["settings"], "annealer.seed": record["seed"]})
    )
    there = read_plan(out / record["plan"])
    document = {**here.document, "scene_file": there["scene_file"]}
    assert dumps(document) == (out / record["plan"]).read_text()


@pytest.mark.slow
def test_a_finished_sweep_started_again_runs_nothing(swept):
    path, out, _ = swept
    before = (out / RESULTS).read_bytes()
    summary = run_sweep(load_sweep(path), out, workers=1, show_progress=False)
    assert summary.ran == 0 and summary.finished_before == 4 and summary.complete
    assert (out / RESULTS).read_bytes() == before


@pytest.mark.slow
def test_report_counts_every_group_and_draws_both_figures(swept, tmp_path):
    _, out, _ = swept
    text, paths, _ = write_report(out, tmp_path)
    records = [json.loads(line) for line in (out / RESULTS).read_text().splitlines()]
    for method in ("greedy", "random"):
        mine = [r for r in records if r["method"] == method]
        solved = sum(r["status"] == "solved" for r in mine)
        energy = np.median([r["final_energy"] for r in mine])
        row = next(line for line in text.splitlines() if f"| {method} |" in line)
        assert f"({solved}/{len(mine)})" in row and f"{energy:.3g}" in row
        unverified = sum(r["status"] == "solved" and not r["verified"] for r in mine)
        assert row.endswith(f"| {unverified} |")
        warm = [r["wall_s"] for r in mine if r["timings"]["compile_s"] == 0.0]
        shown = f"{np.median(warm):.1f} ({len(warm)})" if warm else "- (0)"
        assert f"| {shown} |" in row
    assert "annealer.chains=32" in text  # a shared setting, listed once
    for p in paths[1:]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "report.md").read_text() == text


def test_report_of_a_folder_without_results_is_a_clear_error(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no results.jsonl" in capsys.readouterr().err


@pytest.mark.slow
def test_a_killed_sweep_resumes_and_loses_no_finished_run(tmp_path):
    body = SMALL_SWEEP.replace("seeds = [0, 1]", "seeds = [0, 1, 2]\nworkers = 2")
    path = _sweep_file(tmp_path, body)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "reconfig", "sweep", str(path), "-o", str(out), "-q"]
    process = subprocess.Popen(
        command, cwd=ROOT, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    results = out / RESULTS
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and process.poll() is None:
        if results.exists() and results.read_bytes().count(b"\n") >= 1:
            break
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)  # the sweep and its workers, mid-run
    process.wait()
    before = results.read_bytes()
    finished = before.count(b"\n")
    assert 1 <= finished < 6, "the sweep was not killed mid-run"
    for line in before.splitlines():
        record = json.loads(line)
        assert read_plan(out / record["plan"])["seed"] == record["seed"]
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=400)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"({finished} earlier; this time {6 - finished}:" in again.stdout
    after = results.read_bytes()
    assert after.startswith(before)  # nothing finished was lost or rewritten
    assert not list(out.rglob(".*.tmp"))  # a temporary the kill left is cleared
    ids = [json.loads(line)["run"] for line in after.splitlines()]
    assert sorted(ids) == sorted(r.run_id for r in load_sweep(path).runs)  # each once


@pytest.mark.slow
def test_a_sweep_runs_on_a_local_ray_cluster(tmp_path):
    import ray  # noqa: F401  (the test extra installs it: a missing Ray fails here)

    path = _sweep_file(tmp_path, SMALL_SWEEP.replace("seeds = [0, 1]", "seeds = [5]"))
    out = tmp_path / "out"
    summary = run_sweep(load_sweep(path), out, workers=2, ray_address="local", show_progress=False)
    assert summary.complete and summary.ran == 2
    records, _ = read_results(out)
    assert {r["method"] for r in records.values()} == {"greedy", "random"}
    for r in records.values():
        assert r["status"] in ("solved", "failed") and r["worker"]["pid"] != os.getpid()
        assert read_plan(out / r["plan"])["seed"] == 5


@pytest.mark.parametrize("name", ["sweep-small.toml", "sweep-methods.toml", "sweep-hard.toml"])
def test_shipped_sweeps_are_valid(name):
    sweep = load_sweep(ROOT / "examples" / name)
    scenes = {r.scene_name for r in sweep.runs}
    methods = {r.method for r in sweep.runs}
    seeds = {r.seed for r in sweep.runs}
    variants = {tuple(sorted(r.settings.items())) for r in sweep.runs}
    assert len(sweep.runs) == len(scenes) * len(seeds) * len(variants)
    assert len(variants) >= len(methods) >= 2


SWEEP_KEYS = ["name", "scenes", "seeds", "workers", "settings", "grid", "variants", "methods"]
SWEEP_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-3, 2**33)
    | st.floats(allow_nan=True)
    | st.text(max_size=6)
    | st.sampled_from(["disc.toml", "annealer", "chains", "greedy", "method", "seed"]),
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(
            st.sampled_from([*SWEEP_KEYS, "annealer", "planner", "chains", "method", "seed"])
            | st.text(max_size=4),
            inner,
            max_size=4,
        )
    ),
    max_leaves=20,
)


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.sampled_from(SWEEP_KEYS) | st.text(max_size=4), SWEEP_VALUES))
def test_random_sweep_data_raises_only_the_projects_errors(tmp_path_factory, data):
    folder = tmp_path_factory.getbasetemp()
    _disc_file(folder)
    try:
        sweep = parse_sweep(data, "fuzz.toml", folder)
    except ReconfigError:
        return
    assert all(r.run_id for r in sweep.runs)


def test_zero_workers_on_the_command_line_is_an_error_before_any_run(tmp_path, capsys):
    path = _sweep_file(tmp_path, SMALL_SWEEP)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "-o", str(out), "--workers", "0", "-q"]) == 2
    assert "workers: got 0" in capsys.readouterr().err
    assert not out.exists()
