"""Scaling curves of the annealing kernel: step evaluations per second against chains
(64 to 65536) and against devices.

Each device count runs in its own process (XLA fixes the CPU device count when it
starts). The kernel is the one the local planner runs: ``BLOCK`` fused Metropolis
iterations (``benchmarks.problem``'s block and benchmark segment), jitted with the chains
split over a one-axis device mesh by ``NamedSharding``, exactly as
``reconfig.chain_devices`` places them (``chain_mesh``). Compile time (ahead-of-time
``lower().compile()``) is reported apart from run time (the median of warm calls).

``python -m benchmarks.scaling [--devices 1 2] [--chains 64 256 ...]`` prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CHAINS = (64, 256, 1024, 4096, 16384, 65536)
DEVICES = (1, 2)
ROOT = Path(__file__).resolve().parent.parent


def _measure_here(chain_counts, repeats: int) -> list[dict]:
    """In this process: the rate at every chain count over every device JAX shows."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import reconfig  # noqa: F401  (x64 on the host; the kernel runs float32)
    from benchmarks.problem import (
        BLOCK,
        OPTIONS,
        STEPS,
        anneal_block,
        benchmark_problem,
        warm_block_seconds,
    )
    from kernels.modes import ROLL
    from kernels.planar.chain import annealer as chain_annealer
    from reconfig.planar import model as geometry

    devices = jax.devices()
    mesh = Mesh(np.array(devices), ("chains",))
    by_chain = lambda x: NamedSharding(mesh, PartitionSpec(*([None] * (x.ndim - 1)), "chains"))  # noqa: E731
    replicated = NamedSharding(mesh, PartitionSpec())
    problem, weights = geometry.cast_floats(benchmark_problem(), jnp.float32)
    n = problem.base.shape[0]
    place = lambda tree, sharding: jax.tree_util.tree_map(  # noqa: E731
        lambda x: jax.device_put(jnp.asarray(x), sharding(x) if callable(sharding) else sharding),
        tree,
    )
    rows = []
    for chains in chain_counts:
        if chains % len(devices):
            continue
        X = jnp.zeros((STEPS, n, chains), jnp.float32)
        modes = jnp.full((STEPS, n, chains), ROLL, jnp.int32)
        lam = jnp.zeros((STEPS + 1, 2 * n, chains), jnp.float32)
        state = jax.jit(lambda p, w, X, m, lam: chain_annealer.start(p, w, X, m, lam, OPTIONS))(
            problem, weights, X, modes, lam
        )
        args = [
            place(problem, replicated),
            place(weights, replicated),
            place(state, by_chain),
            *place(
                (
                    jnp.uint32(1),
                    jnp.int32(0),
                    jnp.full(BLOCK, 1.0, jnp.float32),
                ),
                replicated,
            ),
            place(jnp.ones((chains,), jnp.float32), by_chain),
            *place(
                (jnp.full(BLOCK, 0.002, jnp.float32), jnp.asarray(0.05, jnp.float32)), replicated
            ),
        ]
        t0 = time.perf_counter()
        compiled = jax.jit(anneal_block).lower(*args).compile()
        compile_s = time.perf_counter() - t0
        seconds = warm_block_seconds(compiled, args, repeats, lambda x: place(x, replicated))
        rows.append(
            dict(
                devices=len(devices),
                chains=chains,
                rate=chains * BLOCK * STEPS / seconds,
                compile_s=compile_s,
                call_s=seconds,
            )
        )
    return rows


def _in_child(devices: int, chain_counts, repeats: int) -> list[dict]:
    env = {
        **os.environ,
        "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}",
        "RECONFIG_CACHE_DIR": "off",
    }
    code = (
        "import json, sys\n"
        "from benchmarks.scaling import _measure_here\n"
        f"print('ROWS ' + json.dumps(_measure_here({list(chain_counts)!r}, {repeats})))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True
    )
    if out.returncode:
        raise RuntimeError(f"scaling child ({devices} devices) failed:\n{out.stderr[-3000:]}")
    line = [x for x in out.stdout.splitlines() if x.startswith("ROWS ")][-1]
    return json.loads(line[5:])


def measure(chain_counts=CHAINS, device_counts=DEVICES, repeats: int = 2):
    """Rows ``(name, value, unit, notes)``: ``kernel.scaling.<devices>dev.<chains>`` (rate
    and compile time) and the speed-up of the most devices over one at each chain count."""
    rows, rates = [], {}
    for devices in device_counts:
        for r in _in_child(devices, chain_counts, repeats):
            rates[(devices, r["chains"])] = r["rate"]
            note = (
                f"chain kernel, float32, {r['chains']} chains over {devices} CPU device(s) "
                f"(NamedSharding, as the local planner), 8 steps, 20 fused iterations; median "
                f"of {repeats} warm calls ({r['call_s']:.3g} s each)"
            )
            rows.append((f"kernel.scaling.{devices}dev.{r['chains']}", r["rate"], "1/s", note))
            rows.append(
                (
                    f"kernel.scaling.{devices}dev.{r['chains']}.compile_s",
                    r["compile_s"],
                    "s",
                    "ahead-of-time lower+compile, apart from the run time",
                )
            )
    most = max(device_counts)
    if most > 1:
        for chains in chain_counts:
            if (1, chains) in rates and (most, chains) in rates:
                rows.append(
                    (
                        f"kernel.scaling.speedup_{most}dev.{chains}",
                        rates[(most, chains)] / rates[(1, chains)],
                        "x",
                        f"{most} devices / 1 device at {chains} chains, same run",
                    )
                )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.scaling")
    parser.add_argument("--chains", type=int, nargs="+", default=list(CHAINS))
    parser.add_argument("--devices", type=int, nargs="+", default=list(DEVICES))
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    for name, value, unit, _ in measure(args.chains, args.devices, args.repeats):
        print(f"  {name:<44} {value:>12.4g} {unit}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
