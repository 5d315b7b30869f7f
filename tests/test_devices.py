"""The same seed gives the same plan on one CPU device and on two (chains split across
devices by ``reconfig.local_planner.chain_mesh``). Each count needs its own
process: XLA fixes the CPU device count when it starts."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parent.parent
PROGRAM = """
import json, jax, numpy as np
from reconfig.scene import load_scene, override_settings
from reconfig.pipeline import plan_scene
from reconfig.plan_file import dumps
from reconfig.local_planner import chain_mesh
scene = override_settings(load_scene("examples/disc-vertical.toml"), {
    "annealer.chains": 32, "annealer.iterations": 100, "annealer.seed": 3})
result = plan_scene(scene)
print("RESULT " + json.dumps({
    "devices": len(jax.devices()), "sharded": chain_mesh(32) is not None,
    "plan": dumps(result.document), "status": result.status,
    "traces": [np.asarray(a.result.traces, np.float64).tolist() for a in result.attempts]}))
"""


def run_with(devices: int) -> dict:
    env = {**os.environ, "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}"}
    out = subprocess.run(
        [sys.executable, "-c", PROGRAM], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def test_one_and_two_devices_give_the_same_plan():
    """The whole plan of the disc example: the plan file byte for byte, and every
    attempt's every chain's energy after every iteration, bit for bit."""
    one, two = run_with(1), run_with(2)
    assert (one["devices"], one["sharded"]) == (1, False)
    assert (two["devices"], two["sharded"]) == (2, True)
    assert one["status"] == "solved"
    assert one["plan"] == two["plan"]
    assert one["traces"] == two["traces"]
