"""Sweep throughput: finished runs per minute with local worker processes and with Ray.

The same sweep (``RUNS`` plans of the disc example, 32 chains x 200 iterations, one
seed each) runs with 1 and 2 local workers and on a local Ray instance of 2 CPUs, each
into a fresh folder, all in this run. The JAX compilation cache is filled first by a
one-run warm-up sweep, so each configuration pays its worker start-up and cache loads
(as any sweep does from its second run on) but no compilation.
``runs_per_min = RUNS / wall time * 60``, the wall time of ``run_sweep`` from start to
the last record.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
RUNS = 16
SWEEP = """
name = "throughput"
scenes = ["{scene}"]
seeds = {seeds}
[settings]
annealer.chains = 32
annealer.iterations = 200
"""


def _sweep(folder: Path, seeds: int):
    from reconfig.sweeps.sweep_file import load_sweep

    path = folder / f"sweep-{seeds}.toml"
    path.write_text(SWEEP.format(scene=EXAMPLES / "disc-vertical.toml", seeds=seeds))
    return load_sweep(path)


def measure(runs: int = RUNS, ray: bool = True):
    """Rows ``(name, value, unit, notes)``."""
    from reconfig.sweeps.runner import run_sweep

    rows = []
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary)
        old = os.environ.get("RECONFIG_CACHE_DIR")
        os.environ["RECONFIG_CACHE_DIR"] = str(folder / "jax-cache")
        try:
            run_sweep(_sweep(folder, 1), folder / "warm-up", workers=1, show_progress=False)
            sweep = _sweep(folder, runs)
            configs = [("local_1worker", 1, None), ("local_2workers", 2, None)]
            if ray:
                configs.append(("ray_local_2cpus", 2, "local"))
            for name, workers, address in configs:
                t0 = time.perf_counter()
                summary = run_sweep(
                    sweep, folder / name, workers=workers, ray_address=address, show_progress=False
                )
                wall = time.perf_counter() - t0
                if not summary.complete:
                    raise RuntimeError(f"throughput sweep {name} stopped: {summary.interrupted}")
                how = (
                    f"Ray, a local instance of {workers} CPUs"
                    if address
                    else f"{workers} local worker process(es)"
                )
                rows.append(
                    (
                        f"sweep.runs_per_min.{name}",
                        runs / wall * 60.0,
                        "1/min",
                        f"{runs} plans of disc-vertical (32 chains x 200 iterations) on {how}, "
                        f"compilation cached; {wall:.1f} s wall",
                    )
                )
        finally:
            if old is None:
                os.environ.pop("RECONFIG_CACHE_DIR", None)
            else:
                os.environ["RECONFIG_CACHE_DIR"] = old
    return rows


if __name__ == "__main__":
    for row in measure():
        print(f"  {row[0]:<36} {row[1]:>10.3g} {row[2]}  ({row[3]})")
