"""The command line: exit statuses, error messages without tracebacks, outputs."""

import subprocess
import sys

import pytest

from reconfig.app.cli import main
from tests.paths import ROOT
from tests.scenes import ellipse_scene, toml_text, with_key

EXAMPLES = ROOT / "examples"


def write_scene(tmp_path, data, name="scene.toml"):
    path = tmp_path / name
    path.write_text(toml_text(data))
    return path


def test_check_valid_example_exits_zero(capsys):
    assert main(["check", str(EXAMPLES / "three-arms-ellipse.toml")]) == 0
    out = capsys.readouterr().out
    assert "valid grasp" in out and "top" in out


def test_check_invalid_scene_prints_every_problem_and_exits_two(tmp_path, capsys):
    data = with_key(ellipse_scene(), "object.mass", -1.0)
    data = with_key(data, "agents[0].links", [0.1, 0.1])
    code = main(["check", str(write_scene(tmp_path, data))])
    err = capsys.readouterr().err
    assert code == 2
    assert "object.mass" in err and "agents[0]" in err
    assert "Traceback" not in err


def test_check_invalid_grasp_exits_one_with_reason(tmp_path, capsys):
    data = with_key(ellipse_scene(), "agents[1].base", [-0.6, 0.1, 0.5])
    assert main(["check", str(write_scene(tmp_path, data))]) == 1
    out = capsys.readouterr().out
    assert "NOT a valid grasp" in out and "agents[1].contact" in out


def test_show_writes_png(tmp_path, capsys):
    output = tmp_path / "scene.png"
    assert main(["show", str(EXAMPLES / "disc-vertical.toml"), "-o", str(output)]) == 0
    assert output.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.png"]


@pytest.mark.parametrize(
    "output, message",
    [("missing-folder/scene.png", "does not exist"), ("scene.jpg", "must be a .png")],
)
def test_show_rejects_bad_output_before_any_work(tmp_path, capsys, output, message):
    assert main(["show", str(tmp_path / "nothing.toml"), "-o", str(tmp_path / output)]) == 2
    # The output is checked first: the missing scene is not even read.
    assert message in capsys.readouterr().err


def test_console_script_prints_errors_without_traceback(tmp_path):
    scene = tmp_path / "broken.toml"
    scene.write_bytes(b"name = \xff\xfe\n")
    run = subprocess.run(
        [sys.executable, "-m", "reconfig", "check", str(scene)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    assert "UTF-8" in run.stderr and "Traceback" not in run.stderr
