"""The command line and the results files of an experiment that measures one row per
example scene (``06_executable_plans``, ``07_robots``): ``--scenes``, ``-o DIR``,
``--keep`` (the other scenes' rows already in ``DIR/results.json`` stay), and every row
written to ``results.json`` and ``report.md`` as soon as it is measured."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path

from reconfig.io.atomic_files import atomic_write_text


def main(
    prog: str,
    scenes: Sequence[str],
    default_output: Path,
    run: Callable[[str], dict],
    report: Callable[[list[dict]], str],
    argv=None,
) -> int:
    """Parse ``argv``, measure ``run(name)`` for each chosen scene and write the files."""
    parser = argparse.ArgumentParser(prog=prog)
    parser.add_argument("--scenes", nargs="+", default=list(scenes), choices=scenes)
    parser.add_argument("-o", "--output", type=Path, default=default_output)
    parser.add_argument(
        "--keep",
        action="store_true",
        help="keep the rows of other scenes already in DIR/results.json (measure a few "
        "scenes at a time)",
    )
    args = parser.parse_args(argv)
    args.output.mkdir(parents=True, exist_ok=True)
    kept = []
    if args.keep and (args.output / "results.json").exists():
        earlier = json.loads((args.output / "results.json").read_text())
        kept = [r for r in earlier if r["scene"] not in args.scenes]
    measured, rows = [], kept
    order = {name: i for i, name in enumerate(scenes)}
    for name in args.scenes:  # each scene's row is written as soon as it is measured
        measured.append(run(name))
        print(json.dumps(measured[-1], indent=1), flush=True)
        rows = sorted(kept + measured, key=lambda r: order[r["scene"]])
        atomic_write_text(args.output / "results.json", json.dumps(rows, indent=2) + "\n")
        atomic_write_text(args.output / "report.md", report(rows))
    print(report(rows))
    return 0
