"""``reconfig report DIR``: a sweep's results as a markdown table and figures.

Runs are grouped by scene, method and the settings that vary across the sweep (those
every run shares are listed once above the table). Per group: runs, success rate
(solved / runs; an ``error`` run counts as a failure and is counted apart), median final
energy (``final_energy``: the plan's worst segment), median wall time of a run, and the
same over the runs that compiled no planner kernel (``timings.compile_s`` 0: a worker's
first run of a scene and budget compiles, and which method runs first is the sweep's
order, not the method's cost). The
figures (``reconfig.figures.sweep_figures``): success rate and wall time against chain
count, and the first segment's best energy against iteration, median and quartiles
across seeds.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reconfig.errors import ReconfigError
from reconfig.io.atomic_files import atomic_write_text
from reconfig.sweeps.results import RESULTS, read_results

REPORT = "report.md"


@dataclass(frozen=True)
class Group:
    scene: str
    method: str
    settings: str
    """The varying settings of the group, ``key=value, ...`` ("" when none vary)."""


def group_records(records: list[dict]) -> tuple[dict[Group, list[dict]], dict, list[str]]:
    """(group -> its records, the settings every run shares, the varying keys). Keys
    that only differ between methods are the methods' own and label no group."""
    keys = sorted({k for r in records for k in r.get("settings", {})})
    shared, varying = {}, []
    for key in keys:
        values = {json.dumps(r.get("settings", {}).get(key), sort_keys=True) for r in records}
        if len(values) == 1:
            shared[key] = records[0]["settings"].get(key)
        elif not _set_by_method(records, key):
            varying.append(key)
    groups: dict[Group, list[dict]] = defaultdict(list)
    for r in records:
        label = ", ".join(f"{k.split('.', 1)[1]}={_value(r['settings'].get(k))}" for k in varying)
        groups[Group(r["scene"], r["method"], label)].append(r)
    return dict(sorted(groups.items(), key=lambda item: _sort_key(item[0]))), shared, varying


def _set_by_method(records: list[dict], key: str) -> bool:
    """Whether ``key`` takes one value per method (a method's own setting, which the
    method column already names)."""
    values = defaultdict(set)
    for r in records:
        values[r["method"]].add(json.dumps(r.get("settings", {}).get(key), sort_keys=True))
    return all(len(v) == 1 for v in values.values())


def _sort_key(group: Group):
    parts = []
    for item in group.settings.split(", "):
        value = item.partition("=")[2]
        try:
            parts.append((0, float(value), ""))
        except ValueError:
            parts.append((1, 0.0, value))
    return (group.scene, group.method, parts)


def _value(v) -> str:
    return "default" if v is None else json.dumps(v) if isinstance(v, str) else str(v)


def summary_rows(groups: dict[Group, list[dict]]) -> list[dict]:
    rows = []
    for group, records in groups.items():
        energies = [r["final_energy"] for r in records if r.get("final_energy") is not None]
        walls = [r["wall_s"] for r in records if r.get("wall_s") is not None]
        warm = [
            r["wall_s"] for r in records if r.get("wall_s") is not None and _compiled_nothing(r)
        ]
        rows.append(
            {
                "scene": group.scene,
                "method": group.method,
                "settings": group.settings,
                "runs": len(records),
                "solved": sum(r["status"] == "solved" for r in records),
                "errors": sum(r["status"] == "error" for r in records),
                "success_rate": sum(r["status"] == "solved" for r in records) / len(records),
                "unverified": sum(
                    r["status"] == "solved" and r.get("verified") is False for r in records
                ),
                "median_final_energy": float(np.median(energies)) if energies else math.nan,
                "median_wall_s": float(np.median(walls)) if walls else math.nan,
                "warm_runs": len(warm),
                "median_warm_wall_s": float(np.median(warm)) if warm else math.nan,
            }
        )
    return rows


def _compiled_nothing(record: dict) -> bool:
    """The run found every planner kernel compiled (its ``timings.compile_s`` is 0)."""
    return (record.get("timings") or {}).get("compile_s", math.nan) == 0.0


def markdown_table(rows: list[dict], shared: dict, title: str) -> str:
    lines = [f"# {title}", ""]
    if shared:
        lines.append(
            "Settings of every run: "
            + ", ".join(f"`{k}={_value(v)}`" for k, v in shared.items())
            + "."
        )
        lines.append("")
    lines += [
        "| scene | method | settings | runs | success | median final energy "
        "| median wall time (s) | median wall time, runs compiling nothing (s) "
        "| errors | solved, failing verify |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        energy = "-" if math.isnan(r["median_final_energy"]) else f"{r['median_final_energy']:.3g}"
        wall = "-" if math.isnan(r["median_wall_s"]) else f"{r['median_wall_s']:.1f}"
        warm = "-" if math.isnan(r["median_warm_wall_s"]) else f"{r['median_warm_wall_s']:.1f}"
        lines.append(
            f"| {r['scene']} | {r['method']} | {r['settings'] or '-'} | {r['runs']} | "
            f"{100 * r['success_rate']:.0f}% ({r['solved']}/{r['runs']}) | {energy} | {wall} | "
            f"{warm} ({r['warm_runs']}) | {r['errors']} | {r['unverified']} |"
        )
    lines += [
        "",
        "Success: the plan is solved (a run that raised, `errors`, counts as a failure); "
        "every run's plan is re-checked as `reconfig verify` does, and a solved plan that "
        "fails a check is counted in the last column (a planner bug). "
        "Final energy: the highest float64 energy among a "
        "plan's accepted segments (a failed plan: its failing segment's). Wall time: one "
        "run in its worker, compilation included; beside it the median over the runs "
        "that compiled no planner kernel (their count in brackets), since a worker's "
        "first run of a scene and budget compiles whichever method comes first.",
        "",
    ]
    return "\n".join(lines)


def write_report(folder: str | os.PathLike[str], output: str | os.PathLike[str] | None = None):
    """Write ``report.md``, ``chains.png`` and ``energy.png`` into ``output`` (default
    ``folder``); returns (the markdown text, the paths written, warnings)."""
    from reconfig.figures.sweep_figures import save_chains_figure, save_energy_figure

    folder = Path(folder)
    if not (folder / RESULTS).is_file():
        raise ReconfigError(
            f"no {RESULTS} in {str(folder)!r}; allowed: the output folder of `reconfig sweep`"
        )
    records, warnings = read_results(folder)
    if not records:
        raise ReconfigError(f"{folder / RESULTS} holds no run record yet")
    records = list(records.values())
    groups, shared, _ = group_records(records)
    rows = summary_rows(groups)
    sweeps = sorted({r.get("sweep", "") for r in records} - {""})
    title = f"Sweep {', '.join(sweeps)}" if sweeps else f"Sweep {folder.name}"
    text = markdown_table(rows, shared, f"{title}: {len(records)} runs")
    output = Path(output) if output is not None else folder
    if not output.is_dir():
        raise ReconfigError(f"report folder {str(output)!r} does not exist")
    paths = [
        save_chains_figure(output / "chains.png", groups, title),
        save_energy_figure(output / "energy.png", groups, title),
    ]
    text += "\n![success rate and wall time against chains](chains.png)\n"
    text += "\n![best energy of the first segment against iteration](energy.png)\n"
    atomic_write_text(output / REPORT, text)
    return text, [output / REPORT, *paths], warnings
