"""``python -m benchmarks [--quick]``: measure, print a table, write results/latest.json."""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import jax

from benchmarks import kernel

RESULTS = Path(__file__).parent / "results"


def machine() -> str:
    return (
        f"{platform.machine()} {os.cpu_count()} cores, {platform.system()}, "
        f"jax {jax.__version__} on {jax.default_backend()}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks")
    parser.add_argument("--quick", action="store_true", help="fewer chain counts (< 1 min)")
    args = parser.parse_args(argv)
    counts = (64, 256) if args.quick else (64, 1024, 16384)
    rows = kernel.measure(counts)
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
