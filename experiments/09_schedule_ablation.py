"""The annealing schedule's parts, each against the others (issue 17's ablation).

``python -m experiments.09_schedule_ablation [-o DIR] [--segments FILE ...]
[--scenes NAME ...] [--seeds N] [--chains N] [--iterations N] [--variants NAME ...]``
runs the local planner on segments experiment 02 recorded (each example's hardest
segment, start state and target): by default those of its current ``results.json`` and
those it recorded before the schedule change (``segments-02-before.json`` here, labelled
"before"; on them greedy descent had beaten the earlier schedule), with every schedule
variant below, the same budget (``chains x iterations`` energy evaluations, early
stopping off) and seeds ``0 .. N-1``:

- ``plain``: the settings' defaults without the restarts (``temperature_quantile`` 0.5,
  ``final_temperature_ratio`` 1e-5, ``proposal_shrink`` 0, one schedule for every chain,
  ``restart_stalled`` false, ``violation_weight`` 0, ``cold_share`` 0); every variant
  below changes this base (:data:`BASE`), so the rows keep their meaning now that the
  restarts, the violation step and the cold chains are defaults. Results written
  before that change (commit 41748da) call this row ``default``;
- ``earlier default``: ``proposal_shrink`` 0.5 and ``final_temperature_ratio`` 1e-3 (the
  schedule before this experiment);
- ``shrinking proposals``: ``proposal_shrink`` 0.5 alone;
- ``warmer end``: ``final_temperature_ratio`` 1e-3 alone;
- ``cold half``: every second chain at ``cold_factor`` 0.01 of the temperature
  (``cold_share`` 0.5);
- ``all cold``: every chain at 0.01 of it (``cold_share`` 1);
- ``final descent``: the last quarter of the iterations (whole blocks) at ``T = 0`` from
  each chain's best, stalled chains restarting from the population's best there
  (``final_descent`` 0.25);
- ``restarts``: before every block, a chain whose best stalled over the last one
  restarts from the population's best (``restart_stalled``: the default now);
- ``cold half, final descent``: both;
- ``violation step``: 10 energy units more per hard part over its tolerance
  (``violation_weight`` 10), so a candidate that breaks a rule by a hair no longer ranks
  below an admissible one; ``restarts, violation step`` and
  ``greedy, violation step`` (greedy descent on that energy) with it;
- ``restarts, cold half``, ``restarts, all cold``, ``restarts, final descent``, and
  ``restarts, all cold, violation step`` (the settings' defaults) and ``restarts, cold
  half, violation step``: the restarts with each of the other parts;
- ``adaptive proposals``: the proposal scales adapted after every block toward a quarter
  of the proposals accepted (``target_acceptance`` 0.25), and ``restarts, adaptive
  proposals`` with the restarts as well;
- ``tempering``: parallel tempering with the default schedule, and ``tempering,
  swap-rate ladder`` with its rungs moved toward equal swap rates
  (``tempering_ladder = "swap_rates"``);
- ``greedy``: descent at ``T = 0`` (the baseline every variant must match).

Success: the best candidate is admissible under the planner's float64 judgement. Writes
``results.json`` (every run), ``table.md`` (success, median final energy and median
search time per segment and variant) and ``ablation.png`` to ``DIR`` (default
``experiments/results/09_schedule_ablation/``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import time
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import reconfig  # noqa: F401  (float64 on the host)
from experiments.success_rows import success_rows
from reconfig.config.loading import load_scene, override_settings
from reconfig.io.atomic_files import atomic_path, atomic_write_text
from reconfig.planar.local_planner import LocalPlanner, LocalState

RESULTS = Path(__file__).parent / "results"
OUTPUT = RESULTS / "09_schedule_ablation"
SEGMENTS = (
    RESULTS / "02_annealing_vs_baselines" / "results.json",
    OUTPUT / "segments-02-before.json",
)
BASE: dict = {"restart_stalled": False, "violation_weight": 0.0, "cold_share": 0.0}
"""The annealer settings every variant starts from, besides the scene's and the
settings' defaults: the schedule before the restarts, the violation step and the cold
chains became defaults."""
VARIANTS: dict[str, dict] = {
    "plain": {},
    "earlier default": {"proposal_shrink": 0.5, "final_temperature_ratio": 1e-3},
    "shrinking proposals": {"proposal_shrink": 0.5},
    "warmer end": {"final_temperature_ratio": 1e-3},
    "cold half": {"cold_share": 0.5},
    "all cold": {"cold_share": 1.0},
    "final descent": {"final_descent": 0.25},
    "restarts": {"restart_stalled": True},
    "cold half, final descent": {"cold_share": 0.5, "final_descent": 0.25},
    "tempering": {"parallel_tempering": True},
    "tempering, swap-rate ladder": {"parallel_tempering": True, "tempering_ladder": "swap_rates"},
    "greedy": {"method": "greedy"},
    "violation step": {"violation_weight": 10.0},
    "restarts, violation step": {"restart_stalled": True, "violation_weight": 10.0},
    "greedy, violation step": {"method": "greedy", "violation_weight": 10.0},
    "adaptive proposals": {"target_acceptance": 0.25},
    "restarts, adaptive proposals": {"restart_stalled": True, "target_acceptance": 0.25},
    "restarts, cold half": {"restart_stalled": True, "cold_share": 0.5},
    "restarts, all cold": {"restart_stalled": True, "cold_share": 1.0},
    "restarts, final descent": {"restart_stalled": True, "final_descent": 0.25},
    "restarts, all cold, violation step": {
        "restart_stalled": True,
        "cold_share": 1.0,
        "violation_weight": 10.0,
    },
    "restarts, cold half, violation step": {
        "restart_stalled": True,
        "cold_share": 0.5,
        "violation_weight": 10.0,
    },
}
"""Variant name -> annealer settings it changes from :data:`BASE`."""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.09_schedule_ablation")
    parser.add_argument("-o", "--output", default=str(OUTPUT), help="output folder")
    parser.add_argument(
        "--segments",
        nargs="+",
        default=[str(p) for p in SEGMENTS],
        help="files with experiment 02's 'segments' (default: its results.json and "
        "segments-02-before.json)",
    )
    parser.add_argument(
        "--scenes", nargs="+", metavar="NAME", help="only these scenes' segments (default all)"
    )
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1 (default 20)")
    parser.add_argument("--chains", type=int, default=64, help="chains (default 64)")
    parser.add_argument("--iterations", type=int, default=300, help="iterations (default 300)")
    parser.add_argument(
        "--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS), metavar="NAME"
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    args = parser.parse_args(argv)
    for name in ("seeds", "chains", "iterations"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.chains % 2:
        parser.error("--chains must be even (parallel tempering pairs chains)")
    missing = [p for p in args.segments if not Path(p).is_file()]
    if missing:
        parser.error(f"no such file: {', '.join(missing)} (experiment 02 writes results.json)")
    segments = labelled_segments([Path(p) for p in args.segments])
    if args.scenes:
        unknown = sorted(set(args.scenes) - {s["scene"] for s in segments})
        if unknown:
            parser.error(
                f"no segment of scene {', '.join(unknown)} in {', '.join(args.segments)}; "
                f"allowed: {', '.join(sorted({s['scene'] for s in segments}))}"
            )
        segments = [s for s in segments if s["scene"] in args.scenes]
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))

    t_start = time.perf_counter()
    runs = []
    for segment in segments:
        runs.extend(run_segment(segment, args, say))
    document = {
        "experiment": "09_schedule_ablation",
        "settings": {
            "chains": args.chains,
            "iterations": args.iterations,
            "seeds": args.seeds,
            "stop_energy": 0.0,
            "patience_blocks": 0,
            "segments": args.segments,
            "scenes": args.scenes,
            "base": BASE,
            "variants": {name: VARIANTS[name] for name in args.variants},
        },
        "segments": [s["label"] for s in segments],
        "runs": runs,
        "wall_s": time.perf_counter() - t_start,
        "machine": platform.platform(),
    }
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    atomic_write_text(output / "results.json", json.dumps(document, indent=2) + "\n")
    rows = success_rows(
        runs,
        document["segments"],
        "variant",
        args.variants,
        lambda mine: {"median_T0": float(np.median([r["T0"] for r in mine]))},
    )
    atomic_write_text(output / "table.md", table_markdown(rows, document["settings"]))
    save_figure(output / "ablation.png", rows, document["settings"])
    say(f"wrote {output} in {document['wall_s']:.0f} s")
    return 0


def labelled_segments(paths: list[Path]) -> list[dict]:
    """Every file's segments, each with a ``label``: its scene name, and " (before)" for
    those of ``segments-02-before.json`` (" (file k)" for any other file after the first)."""
    segments = []
    for k, path in enumerate(paths):
        suffix = "" if k == 0 else " (before)" if "before" in path.name else f" (file {k + 1})"
        for segment in json.loads(path.read_text())["segments"]:
            segments.append({**segment, "label": segment["scene"] + suffix})
    return segments


def run_segment(segment: dict, args, say) -> list[dict]:
    """Every variant on one recorded segment, seeds 0 .. seeds-1."""
    scene = load_scene(segment["file"])
    start = segment["start"]
    state = LocalState(
        pose=np.asarray(start["pose"], np.float64),
        u=np.asarray(start["u"], np.float64),
        phi_rel=np.asarray(start["phi_rel"], np.float64),
        q=np.asarray(start["q"], np.float64),
    )
    target = np.asarray(segment["target"], np.float64)
    base = override_settings(
        scene,
        {
            "annealer.chains": args.chains,
            "annealer.iterations": args.iterations,
            "annealer.stop_energy": 0.0,
            "annealer.patience_blocks": 0,
        },
    )
    records = []
    for name in args.variants:
        settings = dataclasses.replace(base.annealer, **{**BASE, **VARIANTS[name]})
        warm = dataclasses.replace(settings, iterations=settings.block_iterations, seed=2**31)
        LocalPlanner(base, warm).plan(state, target)  # compiles outside the timings
        for seed in range(args.seeds):
            result = LocalPlanner(base, dataclasses.replace(settings, seed=seed)).plan(
                state, target
            )
            records.append(
                {
                    "scene": segment["label"],
                    "variant": name,
                    "seed": seed,
                    "status": result.status,
                    "energy": _finite(result.energy),
                    "wall_s": result.timings["anneal_s"],
                    "T0": float(result.temperatures[0]) if result.temperatures.size else 0.0,
                }
            )
        mine = [r for r in records if r["variant"] == name]
        ok = sum(r["status"] == "admissible" for r in mine)
        say(f"{segment['label']:38s} {name:20s} {ok}/{len(mine)}")
    return records


def table_markdown(rows: list[dict], settings: dict) -> str:
    lines = [
        "# The annealing schedule's parts (ablation)",
        "",
        f"Experiment 02's segments, {settings['chains']} chains x {settings['iterations']} "
        f"iterations, early stopping off, seeds 0-{settings['seeds'] - 1}. Success: the "
        "best candidate is admissible under the planner's float64 judgement. Variants "
        "change these annealer settings from the defaults"
        + (f" and {json.dumps(settings['base'])}" if settings.get("base") else "")
        + ": "
        + "; ".join(
            f"{name}: {json.dumps(change) if change else 'none'}"
            for name, change in settings["variants"].items()
        )
        + ".",
        "",
        "| scene | variant | success | median final energy | median T0 | median search (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['variant']} | {r['successes']}/{r['runs']} "
            f"({100 * r['success_rate']:.0f}%) | {r['median_energy']:.3g} | "
            f"{r['median_T0']:.3g} | {r['median_wall_s']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def save_figure(path, rows: list[dict], settings: dict, dpi=130) -> Path:
    """Success rate per segment (groups) and variant (bars)."""
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    figure = Figure(figsize=(max(12, 1.6 * len(scenes)), 4.6))
    FigureCanvasAgg(figure)
    ax = figure.subplots()
    width = 0.8 / len(variants)
    cmap = colormaps["tab10" if len(variants) <= 10 else "tab20"]
    for j, variant in enumerate(variants):
        rate = {r["scene"]: r["success_rate"] for r in rows if r["variant"] == variant}
        rates = [100 * rate.get(s, 0.0) for s in scenes]
        x = np.arange(len(scenes)) + (j - (len(variants) - 1) / 2) * width
        ax.bar(x, rates, width, label=variant, color=cmap(j))
    ax.set_xticks(np.arange(len(scenes)), [s.replace(" (", "\n(") for s in scenes], fontsize=8)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate (%)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(ncol=4, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    ax.set_title(
        f"Schedule ablation: {settings['chains']} chains x {settings['iterations']} iterations, "
        f"{settings['seeds']} seeds, early stopping off"
    )
    figure.tight_layout()
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=dpi, format="png")
    return path


def _finite(x) -> float | None:
    """JSON has no inf or NaN: None stands for them."""
    x = float(x)
    return x if math.isfinite(x) else None


if __name__ == "__main__":
    raise SystemExit(main())
