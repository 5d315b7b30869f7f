"""The chain kernel against plain NumPy on equal cores: both pinned to ONE core.

``kernel.vs_numpy`` (``benchmarks.kernel``) divides the kernel on every core by NumPy on
one (NumPy's energy is single-threaded). Here a fresh process is pinned to one core
(``os.sched_setaffinity``) before JAX starts, with one XLA device and XLA's CPU thread
pools cut to one thread, and measures in that process the chain kernel (float32) at the
given chain counts and the NumPy energy (float32) at its own: ``kernel.one_core.*`` and
``kernel.vs_numpy.one_core``, each side at its fastest measured configuration.

``python -m benchmarks.one_core`` prints the rows.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROGRAM = """
import json, os, sys
os.sched_setaffinity(0, {int(sys.argv[1])})
from benchmarks.one_core import measure_here
print("RESULT " + json.dumps(measure_here(json.loads(sys.argv[2]), json.loads(sys.argv[3]))))
"""


def measure_here(kernel_chains: list[int], numpy_chains: list[int], repeats: int = 3) -> dict:
    """In this (pinned) process: the kernel's and NumPy's rates by chain count."""
    from benchmarks import numpy_energy
    from benchmarks.kernel import chain_kernel_rate
    from benchmarks.problem import benchmark_problem

    kernel = {c: chain_kernel_rate(c, repeats=repeats)[0] for c in kernel_chains}
    problem, weights = benchmark_problem()
    numpy = {
        c: numpy_energy.measure_rate(problem, weights, c, repeats=repeats, dtype="float32")
        for c in numpy_chains
    }
    return {"cores": len(os.sched_getaffinity(0)), "kernel": kernel, "numpy": numpy}


def measure(kernel_chains=(1024, 4096), numpy_chains=(1024, 16384)) -> list[tuple]:
    """Rows ``(name, value, unit, notes)`` from one pinned subprocess."""
    env = {
        **os.environ,
        "XLA_FLAGS": "--xla_force_host_platform_device_count=1 "
        "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
    }
    core = min(os.sched_getaffinity(0))
    out = subprocess.run(
        [sys.executable, "-c", PROGRAM, str(core), json.dumps(list(kernel_chains))]
        + [json.dumps(list(numpy_chains))],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        raise RuntimeError(f"the one-core benchmark failed:\n{out.stderr[-2000:]}")
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")][-1]
    result = json.loads(line[len("RESULT ") :])
    assert result["cores"] == 1, result
    kernel = {int(c): r for c, r in result["kernel"].items()}
    numpy = {int(c): r for c, r in result["numpy"].items()}
    best_kernel, best_numpy = max(kernel, key=kernel.get), max(numpy, key=numpy.get)
    rows = [
        (
            f"kernel.one_core.step_evals_per_s.{c}",
            r,
            "1/s",
            f"chain kernel, float32, {c} chains, one device pinned to one core",
        )
        for c, r in kernel.items()
    ]
    rows.append(
        (
            "numpy.one_core.step_evals_per_s",
            numpy[best_numpy],
            "1/s",
            f"plain NumPy energy, float32, same process, best of {sorted(numpy)}: {best_numpy}",
        )
    )
    rows.append(
        (
            "kernel.vs_numpy.one_core",
            kernel[best_kernel] / numpy[best_numpy],
            "x",
            f"chain kernel ({best_kernel} chains) / NumPy ({best_numpy}), both on one core "
            "in one process; goal 10",
        )
    )
    return rows


if __name__ == "__main__":
    for row in measure():
        print(row)
