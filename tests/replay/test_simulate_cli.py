"""``reconfig simulate``: exit status 0 / 1 / 2, replay.json's fields, the figure, and
nothing written on bad input."""

from __future__ import annotations

import json

import pytest

from reconfig.app.cli import main
from tests.paths import EXAMPLES
from tests.replay.rigid_carry import spatial_rigid_carry


@pytest.fixture(scope="module")
def carry(tmp_path_factory):
    return spatial_rigid_carry(tmp_path_factory.mktemp("carry"), steps=6)


def test_a_rigid_carry_passes_and_writes_its_outputs(carry, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", str(carry), "-o", str(out)]) == 0
    line = capsys.readouterr().out
    assert line.startswith("replay OK") and "replay.json" in line
    document = json.loads((out / "replay.json").read_text())
    assert document["verdict"] == "ok" and document["reasons"] == []
    assert document["dropped"] is False and document["dropped_at"] is None
    assert len(document["steps"]) == 6
    assert document["thresholds"] == {"max_position_error": 0.005, "max_rotation_error": 0.05}
    assert document["worst"]["position_error"] < 0.005
    assert document["final"]["step"] == 5
    assert document["mujoco_version"]
    assert document["fingertip_mu"] == {"a": 0.8, "b": 0.8, "c": 0.8}
    contact = document["steps"][3]["contacts"][0]
    assert contact["mode_into_step"] == "fixed" and contact["in_contact"]
    assert contact["normal_force"] == pytest.approx(contact["planned_normal_force"], rel=0.05)
    assert (out / "replay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_cut_friction_fails_with_status_1_and_says_why(carry, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", str(carry), "-o", str(out), "--mu", "0.05"]) == 1
    line = capsys.readouterr().out
    assert line.startswith("replay FAIL") and "dropped at step" in line
    document = json.loads((out / "replay.json").read_text())
    assert document["verdict"] == "fail" and document["dropped"] is True
    assert document["settings"]["mu"] == 0.05
    assert (out / "replay.png").is_file()


def test_a_tight_threshold_fails_with_status_1(carry, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", str(carry), "-o", str(out), "--max-position-error", "1e-7"]) == 1
    assert "position error" in capsys.readouterr().out


@pytest.mark.parametrize(
    "arguments",
    [
        ["{missing}"],
        ["{plan}", "--squeeze-scale", "-1"],
        ["{plan}", "--mu", "0"],
        ["{plan}", "--scene", str(EXAMPLES / "spatial-ellipsoid.toml")],
        ["{plan}", "--scene", "{missing}"],
        ["{plan}", "-o", "{missing}/deeper/out"],
    ],
)
def test_bad_input_exits_2_and_writes_nothing(carry, tmp_path, capsys, arguments):
    out = tmp_path / "out"
    values = {"plan": str(carry), "missing": str(tmp_path / "nothing.json")}
    argv = ["simulate", *(a.format(**values) for a in arguments)]
    if "-o" not in argv:
        argv += ["-o", str(out)]
    before = sorted(carry.parent.iterdir())
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith("error:")
    assert not out.exists()
    assert sorted(carry.parent.iterdir()) == before
