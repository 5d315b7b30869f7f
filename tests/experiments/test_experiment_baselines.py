"""experiments/02_annealing_vs_baselines.py end to end on one small scene (the pipeline
tests' disc, moved 1.5 cm and turned 0.3 rad: one segment), 2 seeds, tiny budget."""

import importlib
import json

import numpy as np

from reconfig import pipeline
from reconfig.config.loading import load_scene, override_settings
from tests.scenes import disc_scene, toml_text

experiment = importlib.import_module("experiments.02_annealing_vs_baselines")


def test_writes_runs_table_and_figure(tmp_path):
    data = disc_scene()
    data["name"] = "small-disc"
    data["object"]["goal"] = [0.015, 0.305, 0.3]
    scene_path = tmp_path / "scene" / "small-disc.toml"
    scene_path.parent.mkdir()
    scene_path.write_text(toml_text(data))
    output = tmp_path / "out"
    # The pipeline that picks the segment runs test_plan_pipeline's shapes (compiled).
    tiny = ["annealer.chains=32", "annealer.iterations=150"]
    code = experiment.main(
        [
            "-o",
            str(output),
            "--scenes",
            str(scene_path),
            "--seeds",
            "2",
            "--chains",
            "32",
            "--iterations",
            "50",
            "-q",
            *[a for t in tiny for a in ("--pipeline-set", t)],
        ]
    )
    assert code == 0
    assert sorted(p.name for p in output.iterdir()) == [
        "baselines.png",
        "results.json",
        "table.md",
    ]
    document = json.loads((output / "results.json").read_text())
    assert document["settings"]["evaluations_per_run"] == 32 * 50
    (segment,) = document["segments"]
    assert segment["scene"] == "small-disc" and len(segment["target"]) == 3
    assert np.asarray(segment["start"]["q"]).shape == (3, 3)
    runs = document["runs"]
    assert sorted((r["method"], r["seed"]) for r in runs) == sorted(
        (m, s) for m in experiment.METHODS for s in (0, 1)
    )
    for r in runs:
        assert r["status"] in ("admissible", "inadmissible")
        assert (r["reason"] == "") == (r["status"] == "admissible")
        assert r["wall_s"] > 0 and r["iterations"] == 50
    # Random selection and annealing search differently: their best candidates differ.
    by = {(r["method"], r["seed"]): r for r in runs}
    assert by[("random", 0)]["energy"] != by[("annealing", 0)]["energy"]

    table = (output / "table.md").read_text().splitlines()
    rows = [line for line in table if line.startswith("| small-disc |")]
    assert [row.split("|")[2].strip() for row in rows] == list(experiment.METHODS)
    for row, method in zip(rows, experiment.METHODS, strict=True):
        successes = sum(by[(method, s)]["status"] == "admissible" for s in (0, 1))
        assert f"{successes}/2" in row.split("|")[3]
    assert (output / "baselines.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # --replot rewrites the table and the figure from results.json alone.
    (output / "table.md").unlink()
    assert experiment.main(["-o", str(output), "--replot"]) == 0
    assert (output / "table.md").read_text().splitlines() == table


def test_first_segment_is_the_pipelines_first_attempt(tmp_path):
    """``--segment first``: the scene's start state and the target the pipeline's first
    local-planner attempt had."""
    data = disc_scene()
    data["object"]["goal"] = [0.04, 0.31, 0.9]  # more than one segment away
    scene_path = tmp_path / "disc.toml"
    scene_path.write_text(toml_text(data))
    scene = override_settings(
        load_scene(scene_path), {"annealer.chains": 32, "annealer.iterations": 150}
    )
    index, (attempt,), how = experiment.first_segment(scene)
    assert (index, how) == (0, "first segment")
    planned = pipeline.plan(override_settings(scene, {"planner.max_replans": 0}))
    first = planned.attempts[0]
    np.testing.assert_array_equal(attempt.state.pose, scene.object.start)
    np.testing.assert_allclose(attempt.target, first.target, atol=1e-12)
    np.testing.assert_allclose(attempt.state.q, first.state.q, atol=1e-12)
    assert not np.allclose(attempt.target, scene.object.goal)
