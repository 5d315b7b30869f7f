"""``reconfig view``'s error paths: each is refused before any work, with exit status 2
and a message that says what is allowed."""

from __future__ import annotations

import pytest

from reconfig.app.cli import main
from tests.paths import ROOT

PLAN = ROOT / "experiments/results/01_application/three-arms-ellipse/plan.json"


@pytest.mark.parametrize(
    "output, message",
    [("plan.png", "must be a .html file"), ("missing/plan.html", "does not exist; create it")],
)
def test_view_rejects_a_bad_output_before_any_work(tmp_path, capsys, output, message):
    assert main(["view", str(PLAN), "-o", str(tmp_path / output)]) == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_view_rejects_a_missing_plan(tmp_path, capsys):
    assert main(["view", str(tmp_path / "none.json"), "-o", str(tmp_path / "p.html")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_view_rejects_no_frames(tmp_path, capsys):
    assert main(["view", str(PLAN), "-o", str(tmp_path / "p.html"), "--max-frames", "0"]) == 2
    assert "--max-frames: 0; allowed: an integer >= 1" in capsys.readouterr().err
