"""The annealing benchmarks' shared problem and measuring helpers.

The benchmark segment (the three-arm ellipse scene moving 1 cm along x while turning
0.1 rad, ``STEPS`` steps), the chain kernel's block of ``BLOCK`` fused Metropolis
iterations, and the warm-call timer. Used by ``benchmarks.kernel`` and
``benchmarks.scaling``, and by the reference energies' ``__main__`` blocks
(``benchmarks.numpy_energy``, ``benchmarks.python_energy``), which this module never
imports.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from kernels.energy_weights import default_weights
from kernels.planar.chain import annealer as chain_annealer
from kernels.planar.chain import energy as chain_energy
from reconfig.config.loading import load_scene
from reconfig.planar import model as geometry
from reconfig.planar.placement import initial_state

SCENE = Path(__file__).parent.parent / "examples" / "three-arms-ellipse.toml"
OBSTACLE_SCENE = SCENE.with_name("three-arms-ellipse-obstacle.toml")  # a box below the object
STEPS = 8
BLOCK = 20
OPTIONS = chain_annealer.EnergyOptions(force_iterations=10, clearance_iterations=12, substeps=1)


def benchmark_segment(scene_path: Path = SCENE):
    """``(segment, force model, contacts, q0, agent count)`` of the benchmark segment of
    the scene at ``scene_path``, float64."""
    scene = load_scene(scene_path)
    start = np.asarray(scene.object.start)
    segment = geometry.segment(scene, start, start + np.array([0.01, 0.0, 0.1]))
    model = geometry.force_model(scene, lever=0.05)
    contacts, q0 = initial_state(scene)
    return segment, model, contacts, q0, len(scene.agents)


def benchmark_problem(steps: int = STEPS, scene_path: Path = SCENE):
    """The benchmark segment as the chain kernel sees it: ``(ChainProblem, EnergyWeights)``
    in float64 (the NumPy and pure-Python baselines convert it)."""
    segment, model, contacts, q0, _ = benchmark_segment(scene_path)
    problem = chain_energy.chain_problem(segment, model, contacts, q0, steps)
    return problem, default_weights(jnp.float64)


def anneal_block(problem, weights, state, seed, first, temperatures, ladder, scales, flip):
    """One call of the chain kernel: ``BLOCK`` Metropolis iterations (block width 2, at
    least two contacts holding per step: the planner's defaults)."""
    min_holding = jnp.int32(2)
    return chain_annealer.anneal_block(
        problem,
        weights,
        state,
        seed,
        first,
        temperatures,
        ladder,
        scales,
        flip,
        min_holding,
        2,
        OPTIONS,
    )


def warm_block_seconds(compiled, args: list, repeats: int, place=lambda x: x) -> float:
    """Median seconds of ``repeats`` warm calls of a compiled annealing block, after one
    warm-up call; each call continues from the last state (``args[2]``) at the next
    iteration (``args[4]``, put where ``place`` says)."""
    state, _ = jax.block_until_ready(compiled(*args))  # warm-up
    times = []
    for r in range(repeats):
        args[2], args[4] = state, place(jnp.int32(BLOCK * (r + 1)))
        t0 = time.perf_counter()
        state, _ = jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))
