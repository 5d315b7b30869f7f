"""The spatial experiments: the pyramid against the exact cone, annealing against random
selection, on the three spatial examples (three 6-DOF arms; sphere, ellipsoid, cylinder).

``python -m experiments.05_spatial [--scenes NAME ...] [--seeds N] [-o DIR]`` writes
``results.json`` and ``report.md`` to ``DIR`` (default
``experiments/results/05_spatial/``).

1. Pyramid against cone. Each example is planned (``reconfig.spatial.pipeline``). At
   every step of the plan, with the planner's own contact frames (``C_o``: the object's
   Gauss frames, which orient the pyramid) and the plan's modes, the minimum-norm
   contact forces are solved twice: in the exact friction cone
   (``reconfig.spatial.forces.refine_spatial_forces``, cutting planes on ProxSuite) and
   in the inscribed 4-face pyramid ``|f_x|, |f_y| <= -mu f_z / sqrt(2)`` the annealer
   checks (one QP, ProxSuite's ProxQP through qpsolvers). Reported: the steps each model can hold,
   and the pyramid's total normal force over the cone's. The same again with every
   friction coefficient scaled by ``LOW_FRICTION``, where the pyramid's conservatism
   starts to reject grasps the cone holds.
2. Annealing against random selection. The first segment of each example (start to the
   first subgoal of its A* path), planned by ``method = "annealing"`` and by ``method =
   "random"`` (the best of ``chains x iterations`` random candidates: the same number of
   energy evaluations) for ``--seeds`` seeds. Reported: admissible segments, the median
   float64 energy of the chosen candidate, the median seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import qpsolvers
import scipy.sparse as sparse

from kernels.modes import SLIDE
from kernels.spatial import energy as spatial_energy
from reconfig.config.loading import load_scene
from reconfig.pipeline import plan, subgoals_along
from reconfig.spatial import lattice as sgp
from reconfig.spatial import model as sg
from reconfig.spatial.forces import refine_spatial_forces
from reconfig.spatial.local_planner import SpatialLocalPlanner, SpatialState
from reconfig.spatial.plan_steps import join_segments

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENES = ("spatial-sphere", "spatial-ellipsoid", "spatial-cylinder")
OUT = Path(__file__).resolve().parent / "results" / "05_spatial"
LOW_FRICTION = 0.55


def pyramid_forces(G, w_ext, mu, modes, slips, f_min, f_max):
    """Minimum-norm forces (n, 3) in the inscribed pyramid (sliding contacts on their
    Coulomb ray), or None when the QP is infeasible."""
    n = len(mu)
    rows, upper, A_rows, b = [], [], [G], [-w_ext]
    for i in range(n):
        base = 3 * i
        if modes[i] == SLIDE:
            for axis in (0, 1):  # f_t = -mu f_z s_hat
                r = np.zeros(3 * n)
                r[base + axis] = 1.0
                r[base + 2] = mu[i] * slips[i, axis]
                A_rows.append(r[None])
                b.append(np.zeros(1))
        else:
            for axis in (0, 1):
                for sign in (1.0, -1.0):
                    r = np.zeros(3 * n)
                    r[base + axis] = sign
                    r[base + 2] = mu[i] / math.sqrt(2.0)
                    rows.append(r)
                    upper.append(0.0)
        r = np.zeros(3 * n)
        r[base + 2] = 1.0
        rows.append(r)
        upper.append(-f_min)
        rows.append(-r)
        upper.append(f_max)
    f = qpsolvers.solve_qp(
        sparse.csc_matrix(np.eye(3 * n)),
        np.zeros(3 * n),
        sparse.csc_matrix(np.array(rows)),
        np.array(upper),
        sparse.csc_matrix(np.vstack(A_rows)),
        np.concatenate(b),
        solver="proxqp",
        eps_abs=1e-9,
        eps_rel=0.0,
    )
    if f is None or np.linalg.norm(G @ f + w_ext) > 1e-6:
        return None
    return f.reshape(n, 3)


def cone_against_pyramid(scene, result) -> dict:
    accepted = [a.result for a in result.attempts if a.accepted]
    steps = join_segments(scene, accepted)
    X_at, modes_at = steps.X, steps.modes.T
    segment = sg.segment(scene, steps.poses)
    f = scene.forces
    mu0 = np.array([a.friction for a in scene.agents])
    out = {}
    for label, scale in (("mu", 1.0), (f"{LOW_FRICTION} mu", LOW_FRICTION)):
        mu = mu0 * scale
        held = {"cone": 0, "pyramid": 0}
        ratios = []
        for k in range(len(steps.poses)):
            contacts = jax.tree_util.tree_map(
                lambda x, k=k: jnp.asarray(x[k]), steps.rollout.contacts
            )
            G, _ = spatial_energy.step_grasp(segment, contacts, segment.poses[k])
            slips = np.asarray(
                spatial_energy.step_slips(
                    contacts, jnp.asarray(X_at[:, k]), jnp.asarray(modes_at[k])
                )
            )
            G, w = np.asarray(G), np.asarray(segment.w_ext[k])
            cone = refine_spatial_forces(
                G, w, mu, modes_at[k], slips, f.min_normal_force, f.max_normal_force
            )
            pyramid = pyramid_forces(
                G, w, mu, modes_at[k], slips, f.min_normal_force, f.max_normal_force
            )
            held["cone"] += cone.solved
            held["pyramid"] += pyramid is not None
            if cone.solved and pyramid is not None:
                ratios.append(float(np.sum(-pyramid[:, 2]) / np.sum(-cone.forces[:, 2])))
        out[label] = {
            "steps": len(steps.poses),
            "held_by_cone": held["cone"],
            "held_by_pyramid": held["pyramid"],
            "normal_force_ratio_median": float(np.median(ratios)) if ratios else None,
            "normal_force_ratio_max": float(np.max(ratios)) if ratios else None,
        }
    return out


def first_subgoal(scene) -> np.ndarray:
    lattice = sgp.SpatialLattice(scene)
    path = lattice.search(scene.object.start, scene.object.goal)
    waypoints = lattice.shortcut(path.poses)
    return subgoals_along(scene, waypoints)[1]


def annealing_against_random(scene, seeds: int) -> dict:
    state = SpatialState.initial(scene)
    target = first_subgoal(scene)
    out = {}
    for method in ("annealing", "random"):
        runs = []
        for seed in range(seeds):
            settings = dataclasses.replace(scene.annealer, method=method, seed=seed)
            t0 = time.perf_counter()
            r = SpatialLocalPlanner(scene, settings).plan(state, target)
            runs.append((r.admissible, r.energy, time.perf_counter() - t0 - r.timings["compile_s"]))
        out[method] = {
            "admissible": int(sum(a for a, _, _ in runs)),
            "runs": seeds,
            "energy_median": float(np.median([e for _, e, _ in runs])),
            "seconds_median": float(np.median([s for _, _, s in runs])),
        }
    return out


def report(results: dict) -> str:
    lines = [
        "# Spatial experiments (three 6-DOF arms)",
        "",
        "Written by `python -m experiments.05_spatial`; see the module docstring.",
        "",
        "## Pyramid against cone: steps each model can hold, and the pyramid's extra squeeze",
        "",
        "| scene | friction | steps | held (cone) | held (pyramid) "
        "| normal force pyramid/cone median | max |",
        "|---|---|---|---|---|---|---|",
    ]
    for scene, r in results.items():
        for label, c in r["cone"].items():
            med = c["normal_force_ratio_median"]
            top = c["normal_force_ratio_max"]
            lines.append(
                f"| {scene} | {label} | {c['steps']} | {c['held_by_cone']} | "
                f"{c['held_by_pyramid']} | {med if med is None else f'{med:.3f}'} | "
                f"{top if top is None else f'{top:.3f}'} |"
            )
    lines += [
        "",
        "## Annealing against random selection: the first segment, same evaluation budget",
        "",
        "| scene | method | admissible | median energy | median s (no compile) |",
        "|---|---|---|---|---|",
    ]
    for scene, r in results.items():
        for method, m in r["methods"].items():
            lines.append(
                f"| {scene} | {method} | {m['admissible']}/{m['runs']} | "
                f"{m['energy_median']:.4g} | {m['seconds_median']:.1f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.05_spatial")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("-o", "--output", default=str(OUT))
    args = parser.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    # Scenes measured before (another --scenes list) are kept; these are replaced.
    previous = out / "results.json"
    results = json.loads(previous.read_text()) if previous.exists() else {}
    for name in args.scenes:
        scene = load_scene(EXAMPLES / f"{name}.toml")
        t0 = time.perf_counter()
        result = plan(scene)
        print(f"{name}: plan {result.status} in {time.perf_counter() - t0:.0f} s", flush=True)
        results[name] = {
            "plan_status": result.status,
            "cone": cone_against_pyramid(scene, result),
            "methods": annealing_against_random(scene, args.seeds),
        }
        print(json.dumps(results[name]), flush=True)
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    (out / "report.md").write_text(report(results))
    print(report(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
