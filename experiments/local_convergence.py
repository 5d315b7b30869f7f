"""Energy convergence of the local planner on one segment, against its baselines.

``python -m experiments.local_convergence [SCENE] [-o DIR] [--chains N] [--iterations N]
[--tempering] [--seed S]`` plans the first segment of the scene (a step of at most
``--step`` of the way from start to goal), with random selection and greedy descent on the
same energy and evaluation budget, and writes to ``DIR`` (default ``results/``):

- ``convergence.png``: every chain's energy against iteration (log scale), the best chain
  highlighted, random selection and greedy descent on the same axes;
- ``convergence.json``: status, reason, energies, acceptance, timings.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from reconfig.config.loading import load_scene, override_settings
from reconfig.figures.convergence import save_convergence_figure
from reconfig.planar.local_planner import LocalPlanner, LocalState

EXAMPLE = Path(__file__).parent.parent / "examples" / "three-arms-ellipse.toml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.local_convergence")
    parser.add_argument("scene", nargs="?", default=str(EXAMPLE))
    parser.add_argument("-o", "--output", default="results", help="output folder")
    parser.add_argument("--chains", type=int, default=256)
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--tempering", action="store_true", help="parallel tempering")
    parser.add_argument(
        "--step", type=float, default=1.0, help="fraction of the start-goal move to plan"
    )
    args = parser.parse_args(argv)
    if not 0.0 < args.step <= 1.0:
        parser.error(f"--step must be in (0, 1], got {args.step}")
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    if not os.access(output, os.W_OK):
        parser.error(f"cannot write to {output}")

    changes = {
        f"annealer.{k}": v
        for k, v in (
            ("chains", args.chains),
            ("iterations", args.iterations),
            ("seed", args.seed),
            ("parallel_tempering", True if args.tempering else None),
        )
        if v is not None
    }
    # The whole budget is spent (no early stop): the figure compares equal budgets.
    changes.update({"annealer.stop_energy": 0.0, "annealer.patience_blocks": 0})
    scene = override_settings(load_scene(args.scene), changes)
    settings = scene.annealer
    state = LocalState.initial(scene)
    goal = np.asarray(scene.object.goal)
    target = state.pose + args.step * (goal - state.pose)
    result = LocalPlanner(scene, settings).plan(state, target, baselines=True)

    b = result.baselines
    greedy_best = b.greedy_traces[:, int(np.argmin(b.greedy_traces.min(axis=0)))]
    title = (
        f"{scene.name}: {settings.chains} chains, {result.traces.shape[0]} iterations "
        f"({result.status})"
    )
    figure = save_convergence_figure(
        output / "convergence.png", result.traces.T, b.random_energies, greedy_best, title
    )
    summary = {
        "scene": scene.name,
        "target": target.tolist(),
        "status": result.status,
        "reason": result.reason,
        "energy_float64": result.energy,
        "kernel_energy": result.kernel_energy,
        "annealing_best": float(result.traces.min()),
        "random_selection_best": float(b.random_energies.min()),
        "greedy_best": float(b.greedy_traces.min()),
        "acceptance": result.acceptance,
        "timings_s": result.timings,
        "baseline_timings_s": {"random": b.random_s, "greedy": b.greedy_s},
    }
    temporary = output / ".convergence.json.tmp"
    temporary.write_text(json.dumps(summary, indent=2) + "\n")
    os.replace(temporary, output / "convergence.json")
    print(json.dumps(summary, indent=2))
    print(f"wrote {figure} and {output / 'convergence.json'}")
    return 0 if result.admissible else 1


if __name__ == "__main__":
    raise SystemExit(main())
