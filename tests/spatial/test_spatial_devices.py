"""The spatial chains split over two CPU devices (``reconfig.chain_devices``, through the
planner's own placement) score candidates as one device does. XLA fixes the CPU device
count when it starts, so a subprocess with two devices evaluates the planner's batch
executable both ways: the chains split (``SpatialLocalPlanner._on_devices``) and all on
one device.

Unlike the planar chain kernel (bit for bit, ``tests/app/test_devices.py``), the spatial
energies agree to rounding only: XLA compiles the half batches' small matrix products
differently (measured: 1e-12 of a 0.06 energy)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.paths import ROOT

PROGRAM = """
import json
from tests.spatial.test_spatial_devices import _energies_here
print("RESULT " + json.dumps(_energies_here()))
"""
CHAINS = 8


def _energies_here() -> dict:
    import jax
    import jax.numpy as jnp

    from reconfig.annealing import EXECUTABLES
    from reconfig.config.loading import load_scene, override_settings
    from reconfig.spatial import model as sg
    from reconfig.spatial.local_planner import (
        CHAIN_ARGUMENTS,
        SpatialLocalPlanner,
        SpatialState,
        _evaluate_batch,
    )

    scene = load_scene(ROOT / "examples" / "spatial-sphere.toml")
    scene = override_settings(scene, {"annealer.chains": CHAINS})
    planner = SpatialLocalPlanner(scene)
    state = SpatialState.initial(scene)
    target = np.asarray(scene.object.start, float)
    target[0] += 0.02
    K, n = scene.annealer.steps_per_segment, len(scene.agents)
    segment = sg.segment(scene, sg.segment_poses(state.pose, target, K))
    rng = np.random.default_rng(0)
    args = (
        segment,
        jax.tree_util.tree_map(jnp.asarray, state.contacts),
        jnp.asarray(state.q),
        planner.weights,
        jnp.asarray(rng.normal(0.0, 3e-3, (CHAINS, n, K, 2))),
        jnp.asarray(rng.integers(0, 3, (CHAINS, n, K)), jnp.int32),
        jnp.zeros((CHAINS, K + 1, 4 * n)),
    )
    timings: dict = {}
    split = planner._on_devices(
        EXECUTABLES.caller(_evaluate_batch, timings, name="split"), CHAIN_ARGUMENTS
    )
    terms, rollout = split(*args)
    one, _ = jax.jit(_evaluate_batch)(*args)
    return {
        "devices": len(jax.devices()),
        "split_over": planner._devices.count,
        "sharded": len(terms.energy.sharding.device_set),
        "split": np.asarray(terms.energy).tolist(),
        "one": np.asarray(one.energy).tolist(),
        "q": np.asarray(rollout.q).ravel().tolist(),
    }


@pytest.mark.slow
def test_split_chains_score_as_one_device_does():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    out = subprocess.run(
        [sys.executable, "-c", PROGRAM], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")][-1]
    result = json.loads(line[len("RESULT ") :])
    assert (result["devices"], result["split_over"], result["sharded"]) == (2, 2, 2)
    split, one = np.array(result["split"]), np.array(result["one"])
    assert np.all(np.isfinite(one)) and np.ptp(one) > 0  # distinct candidates
    np.testing.assert_allclose(split, one, rtol=1e-9, atol=0)
    assert np.all(np.isfinite(result["q"]))
