"""Throughput of the straightforward annealing kernel on the three-arm ellipse scene.

One step evaluation = one candidate's rollout, constraints and force check for one step
of its segment. Compile time is measured apart from run time (first call vs the median
of later calls). This is the baseline the optimised kernel of issue 3 is measured against.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from kernels import annealer, planar_energy
from reconfig import geometry
from reconfig.placement import initial_state
from reconfig.scene import load_scene

SCENE = Path(__file__).parent.parent / "examples" / "three-arms-ellipse.toml"
STEPS = 8
BLOCK = 20


def _to_float32(tree):
    return jax.tree_util.tree_map(
        lambda x: x.astype(jnp.float32) if jnp.issubdtype(x.dtype, jnp.floating) else x, tree
    )


def _problem():
    scene = load_scene(SCENE)
    start = np.asarray(scene.object.start)
    segment = geometry.segment(scene, start, start + np.array([0.01, 0.0, 0.1]))
    model = geometry.force_model(scene, lever=0.05)
    contacts, q0 = initial_state(scene)
    return _to_float32((segment, model, contacts, q0)), len(scene.agents)


def measure(chain_counts, repeats=3):
    """Rows ``(name, value, unit, notes)`` for each chain count."""
    (segment, model, contacts, q0), n = _problem()
    weights = planar_energy.default_weights(jnp.float32)

    energy = planar_energy.annealer_energy(
        segment, model, weights, contacts, q0, force_iterations=20
    )

    def one(key):
        chain = annealer.start_chain(
            energy,
            jnp.zeros((n, STEPS), jnp.float32),
            jnp.ones((n, STEPS), jnp.int32),
            jnp.zeros(2 * n, jnp.float32),
        )
        temperatures = jnp.full(BLOCK, 1.0, jnp.float32)
        return annealer.anneal(
            energy, chain, key, temperatures, jnp.full(BLOCK, 0.002, jnp.float32), jnp.float32(0.05)
        )

    kernel = jax.jit(jax.vmap(one))
    rows = []
    for chains in chain_counts:
        keys = jax.random.split(jax.random.key(0), chains)
        t0 = time.perf_counter()
        jax.block_until_ready(kernel(keys))
        first = time.perf_counter() - t0
        times = []
        for r in range(repeats):
            keys = jax.random.split(jax.random.key(r + 1), chains)
            t0 = time.perf_counter()
            jax.block_until_ready(kernel(keys))
            times.append(time.perf_counter() - t0)
        run = float(np.median(times))
        # Each call evaluates the start plus BLOCK proposals per chain, STEPS steps each.
        evaluations = chains * (BLOCK + 1) * STEPS
        rows.append(
            (
                f"kernel.step_evals_per_s.{chains}",
                evaluations / run,
                "1/s",
                f"straightforward kernel, float32, {chains} chains, {STEPS} steps, "
                f"{BLOCK} iterations per call, median of {repeats}",
            )
        )
        rows.append(
            (
                f"kernel.compile_s.{chains}",
                first - run,
                "s",
                "first call minus a warm call (tracing and XLA compilation)",
            )
        )
    return rows
