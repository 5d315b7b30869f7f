"""The same seed gives the same plan on one CPU device and on two (chains split across
devices by ``reconfig.chain_devices.chain_mesh``). XLA fixes the CPU device count when it
starts: the test process has one device (``tests/conftest.py``), a subprocess two.

The scene and budget are ``tests.planar.test_plan_pipeline``'s, so the one-device plan reuses
that module's compiled kernels."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from reconfig import pipeline
from reconfig.chain_devices import chain_mesh
from reconfig.config.loading import load_scene, override_settings
from reconfig.io.plan_file import dumps
from tests.paths import ROOT
from tests.scenes import disc_scene, toml_text

SETTINGS = {"annealer.chains": 32, "annealer.iterations": 150, "annealer.seed": 3}
# The two-device process runs the same function as the test process.
PROGRAM = """
import json, sys
from pathlib import Path
from tests.app.test_devices import _plan_here
print("RESULT " + json.dumps(_plan_here(Path(sys.argv[1]))))
"""


def _plan_here(scene_path: Path) -> dict:
    result = pipeline.plan(override_settings(load_scene(scene_path), SETTINGS))
    return {
        "devices": len(jax.devices()),
        "sharded": chain_mesh(SETTINGS["annealer.chains"]) is not None,
        "plan": dumps(result.document),
        "status": result.status,
        "traces": [np.asarray(a.result.traces, np.float64).tolist() for a in result.attempts],
    }


def _plan_on_two_devices(scene_path: Path) -> dict:
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    out = subprocess.run(
        [sys.executable, "-c", PROGRAM, str(scene_path)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


@pytest.mark.slow
def test_one_and_two_devices_give_the_same_plan(tmp_path):
    """The whole plan: the plan file byte for byte, and every attempt's every chain's
    energy after every iteration, bit for bit."""
    data = disc_scene()
    data["object"]["goal"] = [0.015, 0.305, 0.3]
    scene_path = tmp_path / "disc.toml"
    scene_path.write_text(toml_text(data))
    one, two = _plan_here(scene_path), _plan_on_two_devices(scene_path)
    assert (one["devices"], one["sharded"]) == (1, False)
    assert (two["devices"], two["sharded"]) == (2, True)
    assert one["status"] == "solved"
    assert one["plan"] == two["plan"]
    assert one["traces"] == two["traces"]
