"""Annealing against random selection, greedy descent and parallel tempering (MODEL.md §7).

``python -m experiments.02_annealing_vs_baselines [-o DIR] [--chains N] [--iterations N]
[--seeds N] [--scenes NAME ...] [--segment hardest|first] [--pipeline-set
TABLE.KEY=VALUE ...]`` benchmarks one segment per example scene:

- the segment (``--segment hardest``, the default): ``plan`` runs once with the scene's
  own settings and seed 0; its accepted attempt that needed the most iterations (ties:
  the higher final energy, then the first) is the hardest segment the planner solved;
  when the plan failed, its last (failing) attempt. ``--segment first``: the scene's
  start to the first subgoal of its global path, the segment the hard scenes
  (``examples/hard-*.toml``) are built around. Its start state and target are recorded;
- the methods, on that segment with the same evaluation budget (``chains x iterations``,
  early stopping off) and seeds ``0 .. N-1``: ``annealing`` (the default schedule),
  ``tempering`` (parallel tempering), ``greedy`` (``T = 0`` from the same start) and
  ``random`` (the best of ``chains x iterations`` random candidates);
- per run: success (the best candidate is admissible under the planner's float64
  judgement: geometry and refined forces), its float64 energy, and the search's wall time
  (annealing: ``anneal_s``; baselines: ``random_s``, ``greedy_s``; compilation excluded,
  it happens in one short warm-up run per scene).

Writes to ``DIR`` (default ``experiments/results/02_annealing_vs_baselines/``):
``results.json`` (settings, segments, every run), ``table.md`` (per scene and method:
success rate, median final energy, median wall time) and ``baselines.png``;
``--replot`` rewrites the last two from ``results.json`` alone.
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
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import reconfig  # noqa: F401  (float64 on the host)
from experiments.success_rows import success_rows
from reconfig import pipeline
from reconfig.config.loading import load_scene, override_settings
from reconfig.config.scene import Scene
from reconfig.config.settings import parse_override
from reconfig.errors import SceneError
from reconfig.io.atomic_files import atomic_path, atomic_write_text
from reconfig.pipeline import SegmentAttempt, subgoals_along
from reconfig.planar.local_planner import LocalPlanner, LocalState
from reconfig.world import world_for

EXAMPLES = Path(__file__).parent.parent / "examples"
SCENES = (
    "three-arms-ellipse",
    "three-arms-ellipse-obstacle",
    "disc-vertical",
    "rounded-polygon",
)
OUTPUT = Path(__file__).parent / "results" / "02_annealing_vs_baselines"
METHODS = ("annealing", "tempering", "greedy", "random")
COLORS = {
    "annealing": "tab:blue",
    "tempering": "tab:purple",
    "greedy": "tab:green",
    "random": "tab:red",
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.02_annealing_vs_baselines")
    parser.add_argument("-o", "--output", default=str(OUTPUT), help="output folder")
    parser.add_argument("--chains", type=int, default=64, help="chains (default 64)")
    parser.add_argument(
        "--iterations", type=int, default=300, help="iterations per chain (default 300)"
    )
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1 (default 20)")
    parser.add_argument(
        "--scenes",
        nargs="+",
        default=list(SCENES),
        help="example names (examples/NAME.toml) or scene files (default: the four examples)",
    )
    parser.add_argument(
        "--segment",
        choices=("hardest", "first"),
        default="hardest",
        help="which segment of each scene: the seed-0 plan's hardest attempt (default) or "
        "the start to the first subgoal",
    )
    parser.add_argument(
        "--pipeline-set",
        action="append",
        default=[],
        metavar="TABLE.KEY=VALUE",
        help="override a setting of the pipeline run that picks the segment (repeatable; "
        "default: the scene's own settings)",
    )
    parser.add_argument(
        "--replot",
        action="store_true",
        help="only rewrite table.md and baselines.png from DIR/results.json",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    args = parser.parse_args(argv)
    for name in ("chains", "iterations", "seeds"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.chains % 2:
        parser.error("--chains must be even (parallel tempering pairs chains)")
    paths = [_scene_path(s) for s in args.scenes]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        parser.error(f"no such scene: {', '.join(missing)}")
    try:
        pipeline_overrides = {f"{t}.{k}": v for t, k, v in map(parse_override, args.pipeline_set)}
    except SceneError as error:
        parser.error(str(error))
    output = Path(args.output)
    if args.replot:
        if not (output / "results.json").is_file():
            parser.error(f"--replot: no {output / 'results.json'}")
        document = json.loads((output / "results.json").read_text())
        write_summaries(output, document)
        return 0
    output.mkdir(parents=True, exist_ok=True)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))

    t_start = time.perf_counter()
    segments, runs = [], []
    for path in paths:
        scene = load_scene(path)
        t0 = time.perf_counter()
        overridden = override_settings(scene, pipeline_overrides)
        if args.segment == "first":
            index, attempts, how = first_segment(overridden)
        else:
            index, attempts, how = benchmark_segment(overridden)
        attempt = attempts[index]
        segment = _segment_record(scene, path, index, attempts, how)
        segment["pipeline_s"] = time.perf_counter() - t0
        segments.append(segment)
        say(
            f"{scene.name}: attempt {index + 1} of {len(attempts)} "
            f"({how}; {segment['pipeline_iterations']} iterations in the pipeline)"
        )
        for record in benchmark(scene, attempt.state, attempt.target, args, say):
            runs.append({"scene": scene.name, **record})
    wall_s = time.perf_counter() - t_start

    # Annealing runs whole blocks: the iterations run may round --iterations up.
    iterations = max(r["iterations"] for r in runs)
    settings = {
        "chains": args.chains,
        "iterations": iterations,
        "iterations_asked": args.iterations,
        "seeds": args.seeds,
        "stop_energy": 0.0,
        "patience_blocks": 0,
        "evaluations_per_run": args.chains * iterations,
        "pipeline_overrides": pipeline_overrides,
        "segment": args.segment,
    }
    document = {
        "experiment": "02_annealing_vs_baselines",
        "settings": settings,
        "segments": segments,
        "runs": runs,
        "wall_s": wall_s,
        "machine": platform.platform(),
    }
    atomic_write_text(output / "results.json", json.dumps(document, indent=2) + "\n")
    write_summaries(output, document)
    say(f"wrote {output}/results.json, table.md, baselines.png in {wall_s:.0f} s")
    return 0


def _scene_path(name: str) -> Path:
    path = Path(name)
    if path.suffix == ".toml" or path.parent != Path("."):
        return path
    return EXAMPLES / f"{name}.toml"


# -------------------------------------------------------------------------- segment


def benchmark_segment(scene: Scene) -> tuple[int, list[SegmentAttempt], str]:
    """The segment to benchmark, as (index, the pipeline's attempts, why): the pipeline's
    (seed 0) hardest accepted attempt, the one that needed the most iterations (ties: the
    higher final energy, then the first); when the plan failed, its failing (last)
    attempt."""
    plan = pipeline.plan(override_settings(scene, {"annealer.seed": 0}))
    attempts = plan.attempts
    if not attempts:
        raise SystemExit(f"{scene.name}: the pipeline made no local-planner attempt")
    if not plan.solved:
        return len(attempts) - 1, attempts, f"failing attempt of a failed plan: {plan.message}"
    accepted = [i for i, a in enumerate(attempts) if a.accepted]
    index = max(
        accepted,
        key=lambda i: (attempts[i].result.traces.shape[0], _finite(attempts[i].result.energy) or 0),
    )
    return index, attempts, "hardest accepted attempt"


def first_segment(scene: Scene) -> tuple[int, list[SegmentAttempt], str]:
    """The scene's first segment as (0, [one attempt], why): its start state to the first
    subgoal of the global path, as the pipeline would plan it first (the attempt runs the
    local planner once, seed 0, so that the record has the pipeline's fields)."""
    world = world_for(scene)
    state = world.initial_state(scene)
    goal = np.asarray(scene.object.goal, np.float64)
    lattice = world.lattice(scene)
    path = lattice.search(state.pose, goal)
    if not path.found:
        raise SystemExit(f"{scene.name}: the global planner found no path: {path.reason}")
    target = subgoals_along(scene, lattice.shortcut(path.poses, []))[1]
    settings = dataclasses.replace(scene.annealer, seed=0)
    result = world.local_planner(scene, settings).plan(state, target)
    attempt = SegmentAttempt(state.pose, target, 0, 0, result, state=state)
    return 0, [attempt], "first segment"


def _segment_record(scene, path, index: int, attempts: list[SegmentAttempt], how: str) -> dict:
    attempt = attempts[index]
    state = attempt.state
    return {
        "scene": scene.name,
        "file": str(path),
        "chosen": how,
        "attempt": index,
        "attempts": len(attempts),
        "depth": attempt.depth,
        "replan": attempt.replan,
        "pipeline_iterations": int(attempt.result.traces.shape[0]),
        "pipeline_status": attempt.result.status,
        "pipeline_energy": _finite(attempt.result.energy),
        "start": {
            "pose": np.asarray(state.pose).tolist(),
            "u": np.asarray(state.u).tolist(),
            "phi_rel": np.asarray(state.phi_rel).tolist(),
            "q": np.asarray(state.q).tolist(),
        },
        "target": np.asarray(attempt.target).tolist(),
    }


# -------------------------------------------------------------------------- runs


def benchmark(scene: Scene, state: LocalState, target, args, say) -> list[dict]:
    """Every method on the segment ``state`` -> ``target`` for seeds 0 .. seeds-1."""
    base = override_settings(
        scene,
        {
            "annealer.chains": args.chains,
            "annealer.iterations": args.iterations,
            "annealer.stop_energy": 0.0,
            "annealer.patience_blocks": 0,
        },
    )
    settings = base.annealer
    # Warm-up: one block compiles every kernel of this scene shape (annealing, replica
    # exchange, random selection); later runs only reuse them.
    warm = dataclasses.replace(settings, iterations=settings.block_iterations, seed=2**31)
    LocalPlanner(base, warm).plan(state, target, baselines=True)
    LocalPlanner(base, dataclasses.replace(warm, parallel_tempering=True)).plan(state, target)
    records = []
    for seed in range(args.seeds):
        plain = dataclasses.replace(settings, seed=seed)
        annealed = LocalPlanner(base, plain).plan(state, target, baselines=True)
        tempered = LocalPlanner(base, dataclasses.replace(plain, parallel_tempering=True)).plan(
            state, target
        )
        b = annealed.baselines
        found = {
            "annealing": (annealed, annealed.timings["anneal_s"]),
            "tempering": (tempered, tempered.timings["anneal_s"]),
            "greedy": (b.greedy_result, b.greedy_s),
            "random": (b.random_result, b.random_s),
        }
        for method, (result, wall_s) in found.items():
            records.append(
                {
                    "method": method,
                    "seed": seed,
                    "status": result.status,
                    "reason": result.reason,
                    "energy": _finite(result.energy),
                    "kernel_energy": _finite(result.kernel_energy),
                    "wall_s": wall_s,
                    "iterations": int(annealed.traces.shape[0]),
                }
            )
        say(
            f"  seed {seed:2d}: "
            + ", ".join(
                f"{m} {'ok' if r.status == 'admissible' else '--'} {r.energy:.3g} ({w:.2f} s)"
                for m, (r, w) in found.items()
            )
        )
    return records


# -------------------------------------------------------------------------- summary


def write_summaries(output: Path, document: dict) -> None:
    """``table.md`` and ``baselines.png`` from a ``results.json`` document."""
    runs, settings = document["runs"], document["settings"]
    rows = success_rows(runs, [s["scene"] for s in document["segments"]], "method", METHODS)
    atomic_write_text(output / "table.md", table_markdown(rows, settings))
    save_figure(output / "baselines.png", runs, rows, settings)


SEGMENT_CHOICES = {
    "hardest": "each scene's hardest segment of its seed-0 plan",
    "first": "each scene's first segment (its start to the first subgoal)",
}


def table_markdown(rows: list[dict], settings: dict) -> str:
    lines = [
        "# Annealing against its baselines",
        "",
        f"On {SEGMENT_CHOICES[settings.get('segment', 'hardest')]}: "
        f"{settings['chains']} chains x {settings['iterations']} iterations "
        f"({settings['evaluations_per_run']} energy evaluations per run), early stopping "
        f"off, seeds 0-{settings['seeds'] - 1}. Success: the best candidate is admissible "
        "under the planner's float64 judgement. Energy: the best candidate's float64 "
        "energy. Wall time: the search alone (compilation and judgement excluded).",
        "",
        "| scene | method | success | median final energy | median wall time (s) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['method']} | {r['successes']}/{r['runs']} "
            f"({100 * r['success_rate']:.0f}%) | {r['median_energy']:.3g} | "
            f"{r['median_wall_s']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def save_figure(path, runs: list[dict], rows: list[dict], settings: dict, dpi=130) -> Path:
    """Per scene (one row): success rate, final energies (log axis; filled: admissible,
    crosses: not) and wall times (bars: medians, dots: runs) per method."""
    path = Path(path)
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    figure = Figure(figsize=(13, 3.1 * len(scenes) + 0.6))
    FigureCanvasAgg(figure)
    axes = figure.subplots(len(scenes), 3, squeeze=False)
    rng = np.random.default_rng(0)  # jitter of the strip plots only
    for row, scene in zip(axes, scenes, strict=True):
        mine = {m: [r for r in runs if r["scene"] == scene and r["method"] == m] for m in METHODS}
        methods = [m for m in METHODS if mine[m]]
        x = np.arange(len(methods))
        colors = [COLORS[m] for m in methods]
        summary = {r["method"]: r for r in rows if r["scene"] == scene}

        ax = row[0]
        rates = [100 * summary[m]["success_rate"] for m in methods]
        ax.bar(x, rates, color=colors)
        for xi, m in zip(x, methods, strict=True):
            s = summary[m]
            ax.text(xi, 2, f"{s['successes']}/{s['runs']}", ha="center", va="bottom", fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_ylabel(f"{scene}\nsuccess rate (%)")

        ax = row[1]
        energies = [np.array([_energy(r) for r in mine[m]]) for m in methods]
        finite = np.concatenate([e[np.isfinite(e) & (e > 0)] for e in energies] + [[]])
        floor = float(finite.min()) * 0.5 if finite.size else 1e-12
        top = float(finite.max()) * 2.0 if finite.size else 1.0
        shown = [np.clip(np.where(np.isfinite(e), e, top), floor, top) for e in energies]
        ax.boxplot(shown, positions=x, widths=0.6, showfliers=False, medianprops={"color": "k"})
        for xi, m, e in zip(x, methods, shown, strict=True):
            ok = np.array([r["status"] == "admissible" for r in mine[m]])
            jitter = xi + rng.uniform(-0.18, 0.18, e.shape)
            ax.scatter(jitter[ok], e[ok], s=14, color=COLORS[m], alpha=0.8, zorder=3)
            ax.scatter(jitter[~ok], e[~ok], s=18, color=COLORS[m], marker="x", zorder=3)
        ax.set_yscale("log")
        ax.set_ylabel("final energy (float64)")

        ax = row[2]
        walls = [np.array([r["wall_s"] for r in mine[m]]) for m in methods]
        ax.bar(x, [np.median(w) for w in walls], color=colors, alpha=0.6)
        for xi, m, w in zip(x, methods, walls, strict=True):
            ax.scatter(xi + rng.uniform(-0.18, 0.18, w.shape), w, s=8, color=COLORS[m], zorder=3)
        ax.set_ylabel("wall time (s)")
        for ax in row:
            ax.set_xticks(x, methods)
            ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[0][0].set_title("success (admissible best candidate)")
    axes[0][1].set_title("final energy (dots: admissible, x: not)")
    axes[0][2].set_title("search wall time (bars: median)")
    figure.suptitle(
        f"Annealing vs baselines on {settings.get('segment', 'hardest')} segments: "
        f"{settings['chains']} chains x {settings['iterations']} iterations, "
        f"{settings['seeds']} seeds, early stopping off"
    )
    figure.tight_layout(rect=(0, 0, 1, 1 - 0.35 / figure.get_figheight()))
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=dpi, format="png")
    return path


def _energy(record: dict) -> float:
    return math.inf if record["energy"] is None else float(record["energy"])


def _finite(x) -> float | None:
    """JSON has no inf or NaN: None stands for them."""
    x = float(x)
    return x if math.isfinite(x) else None


if __name__ == "__main__":
    raise SystemExit(main())
