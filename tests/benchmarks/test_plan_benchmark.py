"""The plan benchmark's child (``benchmarks.plan._one``) plans a scene of either world
through the one pipeline, ``repeats + 1`` times, and reports what it got. The pipeline
is replaced by a recorder here: the wiring is what is tested, not the plans."""

from __future__ import annotations

import types

from benchmarks import plan as plan_benchmark
from reconfig import pipeline


def test_the_child_plans_either_world_through_the_pipeline(monkeypatch):
    calls = []

    def recorded(scene):
        calls.append((scene.name, scene.dimension))
        return types.SimpleNamespace(
            status="solved",
            timings={"compile_s": 1.5},
            document={"steps": [{}, {}, {}]},
            attempts=[object()],
        )

    monkeypatch.setattr(pipeline, "plan", recorded)
    planar = plan_benchmark._one("disc-vertical", 1)
    spatial = plan_benchmark._one("spatial-sphere", 0)
    assert calls == [("disc-vertical", 2), ("disc-vertical", 2), ("spatial-sphere", 3)]
    assert planar["statuses"] == ["solved", "solved"] and spatial["statuses"] == ["solved"]
    assert planar["steps"] == 3 and planar["attempts"] == 1 and planar["compile_s"] == 1.5
