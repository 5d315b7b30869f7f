"""``python -m benchmarks [--quick]``: measure, print a table, write results/latest.json."""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

# One XLA CPU device per core, so the sharded kernel can use every core. Set before
# JAX is imported; a device count the caller already set is kept.
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "")
        + f" --xla_force_host_platform_device_count={os.cpu_count() or 1}"
    ).strip()

import jax  # noqa: E402

from benchmarks import astar, kernel, plan, qp, scaling, sweep_throughput  # noqa: E402

RESULTS = Path(__file__).parent / "results"


def machine() -> str:
    return (
        f"{platform.machine()} {os.cpu_count()} cores, {platform.system()}, "
        f"jax {jax.__version__} on {jax.default_backend()}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="two chain counts, no straightforward baseline (about a minute)",
    )
    args = parser.parse_args(argv)
    if args.quick:
        rows = kernel.measure((64, 1024), numpy_chains=(1024,), straightforward=False, repeats=2)
    else:
        rows = kernel.measure((64, 1024, 4096, 16384), numpy_chains=(1024, 16384))
    rows += qp.measure(repeats=3 if args.quick else 5)
    rows += astar.measure(repeats=3)
    if args.quick:
        rows += plan.measure(("three-arms-ellipse",), repeats=1)
        rows += scaling.measure((64, 1024), (1, 2), repeats=1)
    else:
        rows += plan.measure()
        rows += scaling.measure()
        rows += sweep_throughput.measure()
    where = machine()
    results = [
        {"name": n, "value": v, "unit": u, "machine": where, "notes": notes}
        for n, v, u, notes in rows
    ]
    RESULTS.mkdir(exist_ok=True)
    temporary = RESULTS / ".latest.json.tmp"
    temporary.write_text(json.dumps(results, indent=2) + "\n")
    os.replace(temporary, RESULTS / "latest.json")
    width = max(len(r["name"]) for r in results)
    print(f"machine: {where}")
    for r in results:
        print(f"  {r['name']:<{width}}  {r['value']:>12.4g} {r['unit']}")
    print(f"wrote {RESULTS / 'latest.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
