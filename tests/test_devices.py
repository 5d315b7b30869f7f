"""The same seed gives the same local plan on one CPU device and on two (chains split
across devices by ``reconfig.local_planner.chain_mesh``). Each count needs its own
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
from reconfig.local_planner import LocalPlanner, LocalState
scene = override_settings(load_scene("examples/three-arms-ellipse.toml"), {
    "annealer.chains": 32, "annealer.iterations": 100, "annealer.block_iterations": 50,
    "annealer.stop_energy": 0.0, "annealer.patience_blocks": 0, "annealer.seed": 3})
state = LocalState.initial(scene)
planner = LocalPlanner(scene)
result = planner.plan(state, state.pose + np.array([0.01, 0.0, 0.3]))
print("RESULT " + json.dumps({
    "devices": len(jax.devices()), "sharded": planner._mesh is not None,
    "X": result.X.tolist(), "modes": result.modes.tolist(),
    "traces": np.asarray(result.traces, np.float64).tolist(), "status": result.status}))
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
    one, two = run_with(1), run_with(2)
    assert (one["devices"], one["sharded"]) == (1, False)
    assert (two["devices"], two["sharded"]) == (2, True)
    assert one["X"] == two["X"] and one["modes"] == two["modes"]
    assert one["traces"] == two["traces"]  # every chain's every energy, bit for bit
