"""A real plan (``reconfig plan`` on the three-arm ellipse) replays through the CLI and
writes its outputs; its verdict depends on the plan's friction margin, so only the
replay's own consistency is asserted."""

from __future__ import annotations

import json
import math

import pytest

from reconfig.app.cli import main
from tests.paths import EXAMPLES


@pytest.mark.slow
def test_a_planned_ellipse_replays_and_writes_its_outputs(tmp_path, capsys):
    folder = tmp_path / "plan"
    assert main(["plan", str(EXAMPLES / "three-arms-ellipse.toml"), "-o", str(folder), "-q"]) == 0
    code = main(["simulate", str(folder / "plan.json")])
    document = json.loads((folder / "replay.json").read_text())
    assert code == (0 if document["verdict"] == "ok" else 1)
    assert (folder / "replay.png").is_file()
    plan = json.loads((folder / "plan.json").read_text())
    assert len(document["steps"]) == len(plan["steps"])
    first = document["steps"][0]
    assert first["position_error"] < 1e-3  # the settle starts on the plan
    measured = [s for s in document["steps"] if s["measured"]]
    worst = max(s["position_error"] for s in measured)
    assert math.isclose(document["worst"]["position_error"], worst)
    assert document["dropped"] == (len(measured) < len(plan["steps"]))
