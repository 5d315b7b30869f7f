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

from benchmarks import (  # noqa: E402
    astar,
    kernel,
    one_core,
    plan,
    qp,
    refinement,
    scaling,
    spatial,
    sweep_throughput,
)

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
    parser.add_argument(
        "--only",
        nargs="+",
        choices=sorted(GROUPS),
        help="measure only these groups and replace their rows in latest.json (the other "
        "rows are kept as they were measured)",
    )
    args = parser.parse_args(argv)
    if args.only:
        rows = [row for group in args.only for row in GROUPS[group]()]
        return _write(rows, keep_others=True)
    if not args.quick:
        return _write([row for group in GROUPS.values() for row in group()])
    rows = kernel.measure((64, 1024), numpy_chains=(1024,), straightforward=False, repeats=2)
    rows += qp.measure(repeats=3)
    rows += astar.measure(repeats=3)
    rows += plan.measure(("three-arms-ellipse",), repeats=1)
    rows += scaling.measure((64, 1024), (1, 2), repeats=1)
    return _write(rows)


GROUPS = {
    "kernel": lambda: kernel.measure((64, 1024, 4096, 16384), numpy_chains=(1024, 16384)),
    "one-core": lambda: one_core.measure(),
    "qp": lambda: qp.measure(repeats=5),
    "refinement": lambda: refinement.measure(repeats=5),
    "astar": lambda: astar.measure(repeats=3),
    "plan": lambda: plan.measure(),
    "scaling": lambda: scaling.measure(),
    "sweep": lambda: sweep_throughput.measure(),
    "spatial": lambda: spatial.measure(),
    "spatial-kernel": lambda: spatial.kernel_rows(baseline=True),
    "spatial-hand": lambda: spatial.kernel_rows(
        spatial.HAND_CHAINS, scene_name="hand-sphere", prefix="hand."
    ),
}
"""What ``--only`` can measure alone."""


def _write(rows, keep_others: bool = False) -> int:
    where = machine()
    results = [
        {"name": n, "value": v, "unit": u, "machine": where, "notes": notes}
        for n, v, u, notes in rows
    ]
    if keep_others and (RESULTS / "latest.json").exists():
        fresh = {r["name"] for r in results}
        kept = json.loads((RESULTS / "latest.json").read_text())
        results = [r for r in kept if r["name"] not in fresh] + results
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
