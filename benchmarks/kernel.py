"""Throughput of the annealing kernel on the three-arm ellipse scene (and, at the
fastest chain count, on the obstacle scene, where the obstacle searches run:
``kernel.obstacle.*``).

One step evaluation = one candidate's rollout, every constraint and the force check for
one step of its K-step segment (an annealing iteration evaluates K of them per chain).
The chain kernel (``kernels.planar.chain.annealer``: chains on the minor axis, counter-based
random numbers, ``BLOCK`` Metropolis iterations fused per call) is timed at several chain
counts. Compile time is the ahead-of-time ``lower().compile()`` time, apart from run
time (the median of warm calls). Baselines measured in the same run: the straightforward
``vmap`` kernel of issue 2 (``kernels.annealer``), the plain vectorised NumPy energy
(``benchmarks.numpy_energy``) and a pure-Python loop (``benchmarks.python_energy``).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks import numpy_energy, python_energy
from benchmarks.problem import (
    BLOCK,
    OBSTACLE_SCENE,
    OPTIONS,
    SCENE,
    STEPS,
    anneal_block,
    benchmark_problem,
    benchmark_segment,
    warm_block_seconds,
)
from kernels import annealer
from kernels.energy_weights import default_weights
from kernels.modes import ROLL
from kernels.planar import energy as planar_energy
from kernels.planar.chain import annealer as chain_annealer
from reconfig.planar import model as geometry


def _split(tree, devices: int):
    """Chains (the last axis) split into a leading device axis."""

    def one(x):
        x = jnp.asarray(x)
        moved = jnp.moveaxis(x, -1, 0).reshape(devices, -1, *x.shape[:-1])
        return jnp.moveaxis(moved, 1, -1)

    return jax.tree_util.tree_map(one, tree)


def chain_kernel_rate(
    chains: int, dtype=jnp.float32, repeats: int = 3, devices: int = 1, scene_path=SCENE
):
    """``(step evaluations per second, compile seconds)`` of the chain kernel on the
    benchmark segment of ``scene_path``; with ``devices > 1`` the chains are split over
    that many (CPU) devices by ``pmap``, each device with its own seed."""
    problem, weights = geometry.cast_floats(benchmark_problem(scene_path=scene_path), dtype)
    n = problem.base.shape[0]
    X = jnp.zeros((STEPS, n, chains), dtype)
    modes = jnp.full((STEPS, n, chains), ROLL, jnp.int32)
    lam = jnp.zeros((STEPS + 1, 2 * n, chains), dtype)
    state = jax.jit(lambda p, w, X, m, lam: chain_annealer.start(p, w, X, m, lam, OPTIONS))(
        problem, weights, X, modes, lam
    )
    args = [
        problem,
        weights,
        state,
        jnp.uint32(1),
        jnp.int32(0),
        jnp.full(BLOCK, 1.0, dtype),
        jnp.ones((chains,), dtype),
        jnp.full(BLOCK, 0.002, dtype),
        jnp.asarray(0.05, dtype),
    ]
    if devices > 1:
        args[2] = _split(args[2], devices)
        args[3] = jnp.arange(1, devices + 1, dtype=jnp.uint32)
        args[6] = _split(args[6], devices)
        mapped = jax.pmap(anneal_block, in_axes=(None, None, 0, 0, None, None, 0, None, None))
        t0 = time.perf_counter()
        compiled = mapped.lower(*args).compile()
    else:
        t0 = time.perf_counter()
        compiled = jax.jit(anneal_block).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    seconds = warm_block_seconds(compiled, args, repeats)
    return chains * BLOCK * STEPS / seconds, compile_s


def straightforward_rate(chains: int, repeats: int = 3):
    """Step evaluations per second of the straightforward ``vmap`` kernel (float32)."""
    *tree, n = benchmark_segment()
    segment, model, contacts, q0 = geometry.cast_floats(tuple(tree), jnp.float32)
    weights = default_weights(jnp.float32)
    energy = planar_energy.annealer_energy(
        segment, model, weights, contacts, q0, force_iterations=OPTIONS.force_iterations
    )

    def one(key):
        chain = annealer.start_chain(
            energy,
            jnp.zeros((n, STEPS), jnp.float32),
            jnp.ones((n, STEPS), jnp.int32),
            jnp.zeros(2 * n, jnp.float32),
        )
        return annealer.anneal(
            energy,
            chain,
            key,
            jnp.full(BLOCK, 1.0, jnp.float32),
            jnp.full(BLOCK, 0.002, jnp.float32),
            jnp.float32(0.05),
        )

    kernel = jax.jit(jax.vmap(one))
    jax.block_until_ready(kernel(jax.random.split(jax.random.key(0), chains)))
    times = []
    for r in range(repeats):
        keys = jax.random.split(jax.random.key(r + 1), chains)
        t0 = time.perf_counter()
        jax.block_until_ready(kernel(keys))
        times.append(time.perf_counter() - t0)
    return chains * (BLOCK + 1) * STEPS / float(np.median(times))


def measure(chain_counts, numpy_chains=(1024,), straightforward=True, repeats=3):
    """Rows ``(name, value, unit, notes)``."""
    rows = []
    rates, compiles = {}, {}
    devices = jax.device_count()
    best = (0.0, None, None)  # rate, chains, devices
    for chains in chain_counts:
        rate, compile_s = chain_kernel_rate(chains, repeats=repeats)
        rates[chains], compiles[chains] = rate, compile_s
        best = max(best, (rate, chains, 1), key=lambda b: b[0])
        note = (
            f"chain kernel, float32, {chains} chains, {STEPS} steps, {BLOCK} fused "
            f"iterations per call, median of {repeats} warm calls, one device"
        )
        rows.append((f"kernel.step_evals_per_s.{chains}", rate, "1/s", note))
        rows.append((f"kernel.compile_s.{chains}", compile_s, "s", "ahead-of-time lower+compile"))
        if devices > 1 and chains >= 512 * devices:
            rate, _ = chain_kernel_rate(chains, repeats=repeats, devices=devices)
            best = max(best, (rate, chains, devices), key=lambda b: b[0])
            rows.append(
                (
                    f"kernel.step_evals_per_s.{chains}.sharded",
                    rate,
                    "1/s",
                    f"the same, chains split over {devices} CPU devices (pmap), one per core",
                )
            )
    fastest = best[1]
    # The same kernel where the obstacle searches run (the headline scene has none).
    rate, compile_s = chain_kernel_rate(fastest, repeats=repeats, scene_path=OBSTACLE_SCENE)
    note = f"chain kernel, float32, {fastest} chains, three-arms-ellipse-obstacle, one device"
    rows.append((f"kernel.obstacle.step_evals_per_s.{fastest}", rate, "1/s", note))
    rows.append((f"kernel.obstacle.compile_s.{fastest}", compile_s, "s", "ahead-of-time"))
    if devices > 1 and fastest >= 512 * devices:
        rate, _ = chain_kernel_rate(
            fastest, repeats=repeats, devices=devices, scene_path=OBSTACLE_SCENE
        )
        note = f"the same, chains split over {devices} CPU devices (pmap), one per core"
        rows.append((f"kernel.obstacle.step_evals_per_s.{fastest}.sharded", rate, "1/s", note))
    rows.append(
        (
            "kernel.step_evals_per_s",
            best[0],
            "1/s",
            f"fastest measured: {best[1]} chains on {best[2]} device(s), float32; goal 5e6",
        )
    )
    rows.append(
        (
            "kernel.compile_s",
            compiles[fastest],
            "s",
            f"compile time of the kernel at {fastest} chains (one device)",
        )
    )
    rate64, _ = chain_kernel_rate(fastest, jnp.float64, repeats)
    rows.append(("kernel.step_evals_per_s_f64", rate64, "1/s", f"float64, {fastest} chains"))

    problem, weights = benchmark_problem()
    numpy_rates = {
        c: numpy_energy.measure_rate(problem, weights, c, repeats=repeats, dtype=np.float32)
        for c in numpy_chains
    }
    best_numpy = max(numpy_rates, key=numpy_rates.get)
    python_rate = python_energy.measure_rate(problem, weights, chains=10, repeats=repeats)
    rows.append(
        (
            "numpy.step_evals_per_s",
            numpy_rates[best_numpy],
            "1/s",
            f"plain vectorised NumPy energy, float32, best of chain counts {list(numpy_chains)}: "
            f"{best_numpy}",
        )
    )
    rows.append(("python.step_evals_per_s", python_rate, "1/s", "pure-Python loop, 10 candidates"))
    rows.append(
        (
            "kernel.vs_numpy",
            best[0] / numpy_rates[best_numpy],
            "x",
            "chain kernel / NumPy, each at its fastest measured configuration; goal 10",
        )
    )
    rows.append(("kernel.vs_python", best[0] / python_rate, "x", "chain kernel / pure Python"))
    if straightforward:
        chains = 1024 if 1024 in rates else fastest
        base = straightforward_rate(chains, repeats)
        rows.append(
            (
                "straightforward.step_evals_per_s",
                base,
                "1/s",
                f"issue 2's vmap kernel, float32, {chains} chains",
            )
        )
        rows.append(
            (
                "kernel.vs_straightforward",
                rates[chains] / base,
                "x",
                f"chain kernel / straightforward kernel at {chains} chains, one device each",
            )
        )
    return rows
