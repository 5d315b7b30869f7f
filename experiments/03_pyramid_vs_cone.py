"""The linearised friction pyramid against the exact cone, on planar contact-force problems.

``python -m experiments.03_pyramid_vs_cone [--scenes NAME|TOML ...] [--samples N]
[--datasets plans random] [--plans PLAN.json ...] [--seed S] [-o DIR]`` answers the issue's
question "how many feasible steps does the linearised pyramid reject, and how much more
squeezing force does it ask for?" and writes to ``DIR`` (default
``experiments/results/03_pyramid_vs_cone/``) ``results.json``, ``table.md`` and ``cone.png``.

What is compared. In the plane the friction cone ``|f_t| <= -mu f_n`` is already linear
(MODEL.md §2), so the planar QP is the exact-cone problem. The spatial annealer uses the
inscribed 4-face pyramid ``|f_x|, |f_y| <= -mu f_z / sqrt(2)`` (MODEL.md §2.3, §4). A
planar problem is a section of a spatial one through each contact's normal and one
tangent direction; if that tangent makes the angle ``a`` with the pyramid's ``x`` face
axis, the pyramid admits ``|f_t| max(|cos a|, |sin a|) <= -mu f_n / sqrt(2)``: a planar
friction coefficient

    mu_pyr(a) = mu / (sqrt(2) max(|cos a|, |sin a|)),

``mu / sqrt(2)`` along a face axis (``a = 0``: the worst case) and ``mu`` along an edge
(``a = 45 deg``: no loss at all, the pyramid's edges lie on the cone). Each problem is
solved with three friction models:

- ``cone``: the agents' ``mu`` (exact);
- ``pyramid_face``: ``mu / sqrt(2)`` at every contact, the face-aligned section: the worst
  case, an upper bound on the pyramid's conservatism;
- ``pyramid_sampled``: ``mu_pyr(a_i)`` with an independent uniform angle ``a_i`` per
  contact (each contact has its own frame, so its tangent meets its pyramid at its own
  angle): the representative case.

The edge-aligned section is the ``cone`` model itself (zero loss, nothing to solve), so
the reported range is [``cone``, ``pyramid_face``] with ``pyramid_sampled`` inside it.
The issue suggested ``mu / (|cos a| + |sin a|)``: that is the inscribed pyramid rotated
by 45 degrees (``|f_x| + |f_y| <= -mu f_z``); under a uniform angle both give the same
distribution of ``mu_pyr``, and the formula above is the one of MODEL.md's pyramid.

Sliding contacts (plan steps only). MODEL.md §4's annealer writes a sliding contact's
force as ``lambda (-z + mu s_hat)``: on the exact cone, whatever the linearisation, so the
pyramid models keep the exact ``mu`` on sliding contacts (and scale only the rolling and
fixed ones). Every pyramid problem is then a restriction of its cone problem, which the
tests rely on. The issue's literal reading (the same ``mu / sqrt(2)`` on sliding contacts
too, their force on the pyramid's boundary) is reported as ``pyramid_face_slide_scaled``
for the plan data sets that have sliding contacts; it is not a restriction of the cone
problem (a different sliding force), so the cone may reject what it admits.

Each model is the project's contact-force QP
(:class:`reconfig.forces.contact_forces.ContactForceQP`,
the scene's ``[forces]`` solver, ``eps_abs``, ``min_normal_force`` and
``max_normal_force``; no warm start, so every problem is solved on its own), minimum norm
``1/2 |f|^2`` subject to equilibrium, the friction law per mode and the normal-force
bounds. Joint-torque limits are left out: they are the same for both models and are not
what is being compared. A problem is *feasible* when the QP returns "solved" (its answer
re-checked to 1e-8).

Data sets.

1. ``plans``: every step of the plan of each scene (``reconfig.pipeline.plan``,
   seed 0; or a plan file given with ``--plans``, matched to its scene by name), with
   its modes, external wrench, contact points and normals taken from the plan document
   (world frame) and converted to contact frames: ``f_n = f.n``, ``f_t = f.t``,
   ``t = (-n_y, n_x)``; the grasp matrix from the points relative to the COM
   (``mass_properties(scene.object).com_object`` at the step's pose). A sliding
   contact's slip sign is the sign of the plan's ``f_t`` (its force lies along the
   slip). The plan's own forces must balance this grasp matrix (``plan_residual_max``
   in the results checks the conversion).
2. ``random``: ``--samples`` (default 2000) random placements of the scene's three
   contacts on its object at the start pose, boundary parameters uniform over their
   period, all rolling; external wrench of the size the scene sees: gravity ``m g`` in a
   uniformly random direction (a vertical plane: zero torque about the COM, which is
   what gravity gives) plus the table's friction on the limit surface of MODEL.md §5 for
   a random twist direction, ``(f_max cos b cos p, f_max cos b sin p, m_max sin b)`` with
   ``p`` uniform on the circle and ``b`` uniform in ``[-pi/2, pi/2]``
   (``f_max = mu_O m g``, ``m_max = f_max c``).

Random draws (grasps, wrenches, section angles) are seeded by ``--seed`` and the scene's
name, per data set, so a scene's numbers do not depend on what else runs. ``plans/all``
and ``random/all`` pool each kind's problems.

Measures, per data set and pyramid model: problems feasible under the cone and under the
pyramid; the pyramid's rejections (cone-feasible, pyramid-infeasible) as a fraction of
the cone-feasible problems; problems the pyramid admits and the cone rejects (0 by
construction for the restricting models); and, over problems feasible under both, the
ratio pyramid / cone of the total normal force ``sum(-f_n)`` of the QP's answer (what the
planner would squeeze with; median, mean, 90th percentile). The minimum-norm QP does not
minimise the squeeze, so its ratio can dip below 1; the least total normal force each
model needs (an LP, ``scipy.optimize.linprog`` with HiGHS, on the same constraint rows)
is reported beside it (``min_squeeze_ratio``, >= 1 for restricting models), and the LP's
feasibility verdict is compared with the QP's (``qp_lp_disagreements``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import scipy.optimize
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from kernels.modes import FIXED, ROLL, SLIDE
from kernels.planar import contact as planar_contact
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.config.loading import load_scene, override_settings
from reconfig.forces.contact_forces import ContactForceQP, friction_rows
from reconfig.io.atomic_files import atomic_path, atomic_write_text
from reconfig.io.plan_file import read_plan
from reconfig.planar import model as geometry
from reconfig.planar.document import contact_frames

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
DEFAULT_OUTPUT = Path(__file__).resolve().parent / "results" / "03_pyramid_vs_cone"
DATASETS = ("plans", "random")
MODELS = ("cone", "pyramid_face", "pyramid_sampled")
SLIDE_SCALED = "pyramid_face_slide_scaled"
PYRAMID_MODELS = ("pyramid_face", "pyramid_sampled", SLIDE_SCALED)
MODE_CODES = {
    "fixed": FIXED,
    "roll": ROLL,
    "slide": SLIDE,
}
SQRT2 = math.sqrt(2.0)


# ------------------------------------------------------------------ problems


@dataclass(frozen=True)
class Problems:
    """``N`` planar contact-force problems of ``n`` contacts each (MODEL.md §4)."""

    G: np.ndarray
    """(N, 3, 2n) grasp matrices, world axes, moments about the COM."""
    w_ext: np.ndarray
    """(N, 3) external wrenches, N and N m."""
    mu: np.ndarray
    """(N, n) the agents' friction coefficients (the exact cone's)."""
    modes: np.ndarray
    """(N, n) FIXED, ROLL or SLIDE (:mod:`kernels.planar.contact`)."""
    slips: np.ndarray
    """(N, n) slip sign of each sliding contact (+-1; 1 otherwise)."""
    angles: np.ndarray
    """(N, n) angle of each contact's section to its pyramid's face axis, rad."""
    f_min: float
    f_max: float
    solver: str = "proxsuite"
    eps_abs: float = 1e-9

    def __len__(self) -> int:
        return self.G.shape[0]

    @property
    def sliding(self) -> np.ndarray:
        return self.modes == SLIDE


def pyramid_section_friction(mu, angle):
    """Planar friction coefficient of the section at ``angle`` (rad, to the face axis) of
    the pyramid ``|f_x|, |f_y| <= -mu f_z / sqrt(2)``: ``mu`` along an edge, ``mu/sqrt(2)``
    along a face axis."""
    return np.asarray(mu) / (SQRT2 * np.maximum(np.abs(np.cos(angle)), np.abs(np.sin(angle))))


def model_friction(problems: Problems, model: str) -> np.ndarray:
    """(N, n) the friction coefficient each contact's QP rows use under ``model``."""
    mu = problems.mu
    if model == "cone":
        return mu.copy()
    if model == "pyramid_face":
        rolling = mu / SQRT2
    elif model == "pyramid_sampled":
        rolling = pyramid_section_friction(mu, problems.angles)
    elif model == SLIDE_SCALED:
        return mu / SQRT2
    else:
        raise ValueError(f"unknown friction model {model!r}; allowed: {MODELS + (SLIDE_SCALED,)}")
    return np.where(problems.sliding, mu, rolling)  # MODEL.md §4: sliding stays on the cone


def grasp_matrix(points_from_com, normals) -> np.ndarray:
    """(3, 2n) planar grasp matrix (the kernel's, as NumPy)."""
    return np.asarray(
        planar_contact.grasp_matrix(
            jnp.asarray(points_from_com, jnp.float64), jnp.asarray(normals, jnp.float64)
        )
    )


def plan_step_problems(scene: sc.Scene, document: dict, rng: np.random.Generator):
    """The problems of every step of a plan document, and the worst equilibrium residual
    of the plan's own forces under the rebuilt grasp matrices (N, N m)."""
    com_object = geometry.mass_properties(scene.object).com_object
    mu_agents = np.array([a.friction for a in scene.agents], np.float64)
    G, w, modes, slips, residuals = [], [], [], [], []
    for step in document["steps"]:
        pose = np.asarray(step["object_pose"], np.float64)
        com = geometry.com_world(pose, com_object)
        contacts = step["contacts"]
        points = np.array([c["point"] for c in contacts], np.float64)
        normals = np.array([c["normal"] for c in contacts], np.float64)
        world = np.array([c["force"] for c in contacts], np.float64)
        tangents = np.stack([-normals[:, 1], normals[:, 0]], axis=1)
        local = np.stack([np.sum(world * tangents, 1), np.sum(world * normals, 1)], axis=1)
        G_step = grasp_matrix(points - com, normals)
        w_step = np.asarray(step["external_wrench"], np.float64)
        residuals.append(float(np.linalg.norm(G_step @ local.reshape(-1) + w_step)))
        step_modes = np.array([MODE_CODES[c["mode"]] for c in contacts])
        slip = np.where(local[:, 0] < 0.0, -1.0, 1.0)
        G.append(G_step)
        w.append(w_step)
        modes.append(step_modes)
        slips.append(np.where(step_modes == SLIDE, slip, 1.0))
    count, n = len(G), len(scene.agents)
    problems = Problems(
        G=np.stack(G),
        w_ext=np.stack(w),
        mu=np.broadcast_to(mu_agents, (count, n)).copy(),
        modes=np.stack(modes),
        slips=np.stack(slips),
        angles=rng.uniform(0.0, 0.5 * np.pi, (count, n)),
        f_min=scene.forces.min_normal_force,
        f_max=scene.forces.max_normal_force,
        solver=scene.forces.solver,
        eps_abs=scene.forces.eps_abs,
    )
    return problems, max(residuals, default=0.0)


def random_problems(scene: sc.Scene, count: int, rng: np.random.Generator) -> Problems:
    """``count`` random rolling grasps of the scene's object by its agents (module
    docstring, data set 2)."""
    n = len(scene.agents)
    shape = geometry.object_shape(scene.object.shape)
    period = float(planar_shapes.parameter_period(shape))
    mass = geometry.mass_properties(scene.object)
    pose = np.asarray(scene.object.start, np.float64)
    u = rng.uniform(0.0, period, (count, n))
    poses = np.broadcast_to(pose, (count, 3))
    points, normals, _ = (np.asarray(a) for a in contact_frames(scene, poses, u))
    com = geometry.com_world(pose, mass.com_object)
    G = np.stack([grasp_matrix(p - com, nrm) for p, nrm in zip(points, normals, strict=True)])
    gravity = np.asarray(scene.environment.gravity, np.float64)
    g_angle = rng.uniform(0.0, 2.0 * np.pi, count)
    f_gravity = mass.mass * np.linalg.norm(gravity)
    f_max = scene.environment.support_friction * mass.mass * planar_contact.STANDARD_GRAVITY
    m_max = f_max * mass.mean_distance
    p = rng.uniform(0.0, 2.0 * np.pi, count)
    b = rng.uniform(-0.5 * np.pi, 0.5 * np.pi, count)
    w = np.stack(
        [
            f_gravity * np.cos(g_angle) + f_max * np.cos(b) * np.cos(p),
            f_gravity * np.sin(g_angle) + f_max * np.cos(b) * np.sin(p),
            m_max * np.sin(b),
        ],
        axis=1,
    )
    mu = np.array([a.friction for a in scene.agents], np.float64)
    return Problems(
        G=G,
        w_ext=w,
        mu=np.broadcast_to(mu, (count, n)).copy(),
        modes=np.full((count, n), ROLL),
        slips=np.ones((count, n)),
        angles=rng.uniform(0.0, 0.5 * np.pi, (count, n)),
        f_min=scene.forces.min_normal_force,
        f_max=scene.forces.max_normal_force,
        solver=scene.forces.solver,
        eps_abs=scene.forces.eps_abs,
    )


# ------------------------------------------------------------------ solving


@dataclass(frozen=True)
class Solved:
    """One friction model's answers to a set of problems."""

    status: np.ndarray
    """(N,) "solved", "infeasible" or "failed" (the QP's verdict)."""
    forces: np.ndarray
    """(N, n, 2) the QP's ``(f_t, f_n)`` (meaningful where solved)."""
    min_squeeze: np.ndarray
    """(N,) the least total normal force ``sum(-f_n)`` any admissible force has (LP), N;
    NaN where the LP finds none."""
    lp_status: np.ndarray
    """(N,) linprog's status (0 optimal, 2 infeasible, else trouble)."""
    seconds: float

    @property
    def feasible(self) -> np.ndarray:
        return self.status == "solved"

    @property
    def normal_sum(self) -> np.ndarray:
        """(N,) total normal force of the QP's answer, N."""
        return -self.forces[:, :, 1].sum(axis=1)

    @property
    def norm(self) -> np.ndarray:
        """(N,) |f| of the QP's answer, N (what the QP minimises)."""
        return np.linalg.norm(self.forces.reshape(len(self.status), -1), axis=1)


def least_squeeze(G, w_ext, mu, modes, slips, f_min, f_max):
    """``(status, min sum(-f_n))``: the LP over the QP's own constraint rows."""
    n = len(mu)
    C, lower, upper = friction_rows(mu, modes, slips, f_min, f_max)
    equal = np.isfinite(lower) & np.isfinite(upper) & (lower == upper)
    rows_ub, b_ub = [], []
    for r in np.flatnonzero(~equal):
        if np.isfinite(upper[r]):
            rows_ub.append(C[r])
            b_ub.append(upper[r])
        if np.isfinite(lower[r]):
            rows_ub.append(-C[r])
            b_ub.append(-lower[r])
    cost = np.zeros(2 * n)
    cost[1::2] = -1.0
    result = scipy.optimize.linprog(
        cost,
        A_ub=np.array(rows_ub),
        b_ub=np.array(b_ub),
        A_eq=np.concatenate([G, C[equal]]),
        b_eq=np.concatenate([-w_ext, lower[equal]]),
        bounds=[(None, None)] * (2 * n),
        method="highs",
    )
    return int(result.status), float(result.fun) if result.status == 0 else float("nan")


def solve_model(problems: Problems, model: str) -> Solved:
    """Every problem under ``model``: the project's QP, and the least-squeeze LP."""
    mu = model_friction(problems, model)
    n = problems.mu.shape[1]
    qp = ContactForceQP(n, eps_abs=problems.eps_abs, backend=problems.solver, warm_start=False)
    status = np.empty(len(problems), dtype=object)
    forces = np.full((len(problems), n, 2), np.nan)
    squeeze = np.full(len(problems), np.nan)
    lp_status = np.zeros(len(problems), int)
    start = time.perf_counter()
    for k in range(len(problems)):
        args = (problems.G[k], problems.w_ext[k], mu[k], problems.modes[k], problems.slips[k])
        solution = qp.solve(*args, problems.f_min, problems.f_max)
        status[k] = solution.status
        forces[k] = solution.forces
        lp_status[k], squeeze[k] = least_squeeze(*args, problems.f_min, problems.f_max)
    return Solved(status.astype(str), forces, squeeze, lp_status, time.perf_counter() - start)


# ------------------------------------------------------------------ summaries


def _stats(values) -> dict:
    values = np.asarray(values, np.float64)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"count": 0, "median": None, "mean": None, "p90": None, "min": None, "max": None}
    return {
        "count": int(values.size),
        "median": float(np.median(values)),
        "mean": float(np.mean(values)),
        "p90": float(np.percentile(values, 90)),
        "min": float(np.min(values)),
        "max": float(np.max(values)),
    }


def cone_summary(cone: Solved) -> dict:
    """The exact cone's own figures."""
    return {
        "feasible": int(cone.feasible.sum()),
        "failed": int((cone.status == "failed").sum()),
        "qp_lp_disagreements": int((cone.feasible != (cone.lp_status == 0)).sum()),
        "normal_force": _stats(cone.normal_sum[cone.feasible]),
        "solve_s": cone.seconds,
    }


def compare(cone: Solved, pyramid: Solved) -> dict:
    """The pyramid model's figures against the cone's on the same problems."""
    both = cone.feasible & pyramid.feasible
    rejected = cone.feasible & ~pyramid.feasible
    cone_count = int(cone.feasible.sum())
    squeeze_both = (cone.lp_status == 0) & (pyramid.lp_status == 0)
    return {
        "feasible": int(pyramid.feasible.sum()),
        "failed": int((pyramid.status == "failed").sum()),
        "rejected": int(rejected.sum()),
        "rejected_fraction": float(rejected.sum() / cone_count) if cone_count else None,
        "admitted_not_cone": int((pyramid.feasible & ~cone.feasible).sum()),
        "normal_force_ratio": _stats(pyramid.normal_sum[both] / cone.normal_sum[both]),
        "norm_ratio": _stats(pyramid.norm[both] / cone.norm[both]),
        "min_squeeze_ratio": _stats(
            pyramid.min_squeeze[squeeze_both] / cone.min_squeeze[squeeze_both]
        ),
        "qp_lp_disagreements": int((pyramid.feasible != (pyramid.lp_status == 0)).sum()),
        "solve_s": pyramid.seconds,
    }


def run_dataset(problems: Problems, models) -> tuple[dict, dict[str, Solved]]:
    """Solve ``problems`` under the cone and each of ``models``; their summary."""
    solved = {"cone": solve_model(problems, "cone")}
    cone = solved["cone"]
    summary = {
        "problems": len(problems),
        "sliding_contacts": int(problems.sliding.sum()),
        "steps_with_sliding": int(problems.sliding.any(axis=1).sum()),
        "cone": cone_summary(cone),
    }
    for model in models:
        solved[model] = solve_model(problems, model)
        summary[model] = compare(cone, solved[model])
    return summary, solved


def _concatenate(parts: list[Solved]) -> Solved:
    return Solved(
        np.concatenate([p.status for p in parts]),
        np.concatenate([p.forces for p in parts]),
        np.concatenate([p.min_squeeze for p in parts]),
        np.concatenate([p.lp_status for p in parts]),
        sum(p.seconds for p in parts),
    )


def pooled_summary(runs: list[dict[str, Solved]]) -> dict:
    """The summary of several data sets' problems taken together (the models all have)."""
    cone = _concatenate([r["cone"] for r in runs])
    models = [m for m in MODELS[1:] if all(m in r for r in runs)]
    summary = {
        "problems": len(cone.status),
        "pooled": True,
        "cone": cone_summary(cone),
    }
    for model in models:
        summary[model] = compare(cone, _concatenate([r[model] for r in runs]))
    return summary


# ------------------------------------------------------------------ outputs


def _pct(x) -> str:
    return "-" if x is None else f"{100.0 * x:.1f}%"


def _num(x, digits=3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def table_markdown(results: dict) -> str:
    """Markdown tables: one per pyramid model, one row per data set."""
    settings = results["settings"]
    sources = []
    if "plans" in settings["datasets"]:
        plans = ", ".join(
            f"{name} {p['status']} ({p['steps']} steps)" for name, p in results["plans"].items()
        )
        sources.append(f"Plan steps: every step of each scene's plan (seed 0): {plans}.")
    if "random" in settings["datasets"]:
        sources.append(
            f"Random grasps: {settings['samples']} per scene, all rolling, seed {settings['seed']}."
        )
    lines = [
        "# Linearised pyramid vs exact friction cone (planar sections)",
        "",
        *sources,
        "Normal-force ratios are pyramid / cone over problems feasible under both: `QP` the "
        "total normal force of the minimum-norm QP's answer (median / mean / p90), `LP` the "
        "least total normal force each model admits (median / p90). Rejected: cone-feasible "
        "problems the pyramid rejects, as a share of the cone-feasible ones.",
    ]
    titles = {
        "pyramid_face": "face-aligned section, mu/sqrt(2) (worst case)",
        "pyramid_sampled": "uniform section angle, mu/(sqrt(2) max(|cos a|,|sin a|)) "
        "(representative)",
        SLIDE_SCALED: "face-aligned, mu/sqrt(2) on sliding contacts too (the issue's "
        "literal reading; not a restriction of the cone)",
    }
    for model in PYRAMID_MODELS:
        rows = [(name, d) for name, d in results["datasets"].items() if model in d]
        if not rows:
            continue
        lines += [
            "",
            f"## Pyramid: {titles[model]}",
            "",
            "| data set | problems | cone feasible | pyramid feasible | rejected | "
            "cone admits, pyramid not | pyramid admits, cone not | QP normal-force ratio | "
            "LP least-squeeze ratio |",
            "|---|---:|---:|---:|---:|---:|---:|---|---|",
        ]
        for name, d in rows:
            m = d[model]
            q, lp = m["normal_force_ratio"], m["min_squeeze_ratio"]
            lines.append(
                f"| {name} | {d['problems']} | {d['cone']['feasible']} | {m['feasible']} | "
                f"{_pct(m['rejected_fraction'])} | {m['rejected']} | {m['admitted_not_cone']} | "
                f"{_num(q['median'])} / {_num(q['mean'])} / {_num(q['p90'])} | "
                f"{_num(lp['median'])} / {_num(lp['p90'])} |"
            )
    lines += [
        "",
        "Edge-aligned section: the pyramid's edges lie on the cone, so it admits `mu`: "
        "no rejection, ratio 1 (the best case; the cone column).",
        "",
    ]
    return "\n".join(lines)


def save_figure(path: Path, results: dict, ratios: dict) -> None:
    """``cone.png``: rejection rates per data set, and histograms of the QP's total
    normal-force ratio pyramid / cone (plan steps and random grasps pooled)."""
    figure = Figure(figsize=(15, 4.8), layout="constrained")
    FigureCanvasAgg(figure)
    bars, *hists = figure.subplots(1, 3)
    names = list(results["datasets"])
    x = np.arange(len(names))
    colours = {"pyramid_face": "tab:red", "pyramid_sampled": "tab:blue"}
    labels = {"pyramid_face": "face-aligned (mu/sqrt 2)", "pyramid_sampled": "uniform angle"}
    for j, model in enumerate(("pyramid_face", "pyramid_sampled")):
        values = [
            100.0 * (results["datasets"][n][model]["rejected_fraction"] or 0.0) for n in names
        ]
        drawn = bars.bar(
            x + (j - 0.5) * 0.38, values, 0.38, color=colours[model], label=labels[model]
        )
        bars.bar_label(drawn, [f"{v:.1f}" if v else "0" for v in values], fontsize=7)
    bars.set_xticks(x, names, rotation=35, ha="right", fontsize=8)
    bars.set_ylabel("cone-feasible problems the pyramid rejects (%)")
    bars.set_title("rejections")
    bars.legend(fontsize=8)
    bars.grid(axis="y", alpha=0.3)
    pooled = {
        model: {kind: np.concatenate(ratios[model][kind]) for kind in ratios[model]}
        for model in ratios
    }
    every = [v for by_kind in pooled.values() for v in by_kind.values() if v.size]
    # The tail is long (near-infeasible grasps): the last bin holds everything above the
    # largest 99th percentile, and the legend says how many.
    hi = max((float(np.percentile(v, 99)) for v in every), default=2.0)
    lo = min([1.0] + [float(v.min()) for v in every])
    edges = np.geomspace(lo * (1 - 1e-9), hi * (1 + 1e-9), 41)
    for ax, model in zip(hists, ("pyramid_face", "pyramid_sampled"), strict=True):
        for kind, values in pooled[model].items():
            if values.size:
                above = int(np.sum(values > hi))
                ax.hist(
                    np.minimum(values, hi),
                    edges,
                    histtype="step" if kind == "plans" else "stepfilled",
                    alpha=1.0 if kind == "plans" else 0.45,
                    linewidth=1.6,
                    weights=np.full(values.size, 100.0 / values.size),
                    label=f"{kind} ({values.size}, median {np.median(values):.3f}; "
                    f"{above} > {hi:.2f} in the last bin)",
                )
        ax.axvline(1.0, color="0.3", linewidth=0.8, linestyle=":")
        ax.axvline(SQRT2, color="0.3", linewidth=0.8, linestyle="--", label="sqrt 2")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(ScalarFormatter())
        ax.tick_params(axis="x", which="both", labelsize=7)
        ax.set_xlabel("total normal force, pyramid / cone (QP answers, log scale)")
        ax.set_ylabel("share of problems feasible under both (%)")
        ax.set_title(f"normal-force ratio: {labels[model]}")
        ax.legend(fontsize=8)
    figure.suptitle("Linearised friction pyramid vs exact cone, planar sections")
    with atomic_path(path) as temporary:
        figure.savefig(temporary, format="png", dpi=110)


# ------------------------------------------------------------------ main


def resolve_scene(name: str) -> Path:
    """A scene path: an existing file, or the name of an example (``examples/NAME.toml``)."""
    path = Path(name)
    if path.is_file():
        return path
    example = EXAMPLES / f"{name.removesuffix('.toml')}.toml"
    if example.is_file():
        return example
    names = ", ".join(
        sorted(
            p.stem for p in EXAMPLES.glob("*.toml") if not p.name.startswith(("sweep-", "spatial-"))
        )
    )
    raise SystemExit(f"unknown scene {name!r}; allowed: a TOML path or one of {names}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.03_pyramid_vs_cone")
    parser.add_argument(
        "--scenes", nargs="+", default=None, help="scene files or example names (default: all)"
    )
    parser.add_argument("--samples", type=int, default=2000, help="random grasps per scene")
    parser.add_argument(
        "--datasets", nargs="+", choices=DATASETS, default=list(DATASETS), help="what to run"
    )
    parser.add_argument("--plans", nargs="*", default=[], help="plan files to use, not plan")
    parser.add_argument("--seed", type=int, default=0, help="random grasps and angles")
    parser.add_argument("-o", "--output", default=str(DEFAULT_OUTPUT), help="output folder")
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error(f"--samples must be >= 1, got {args.samples}")
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    if not os.access(output, os.W_OK):
        parser.error(f"cannot write to {output}")
    paths = (
        [resolve_scene(s) for s in args.scenes]
        if args.scenes
        else sorted(
            p for p in EXAMPLES.glob("*.toml") if not p.name.startswith(("sweep-", "spatial-"))
        )
    )
    scenes = [override_settings(load_scene(p), {"annealer.seed": 0}) for p in paths]
    given = {}
    for plan_path in args.plans:
        document = read_plan(plan_path)
        given[document["scene"]] = (plan_path, document)
    unknown = sorted(set(given) - {s.name for s in scenes})
    if unknown:
        parser.error(f"--plans for scenes not selected: {unknown}")

    t_start = time.perf_counter()
    results = {
        "settings": {
            "samples": args.samples,
            "seed": args.seed,
            "datasets": args.datasets,
            "scenes": [str(p) for p in paths],
            "models": {
                "cone": "mu",
                "pyramid_face": "mu / sqrt(2) on rolling and fixed contacts; sliding mu",
                "pyramid_sampled": "mu / (sqrt(2) max(|cos a|, |sin a|)), a ~ U[0, pi/2) "
                "per contact, on rolling and fixed contacts; sliding mu",
                SLIDE_SCALED: "mu / sqrt(2) on every contact (plans with sliding only)",
            },
        },
        "datasets": {},
        "plans": {},
        "timings_s": {},
    }
    ratios = {m: {k: [] for k in args.datasets} for m in ("pyramid_face", "pyramid_sampled")}
    answers: dict[str, list[dict[str, Solved]]] = {k: [] for k in args.datasets}
    for scene in scenes:
        key = [args.seed, zlib.crc32(scene.name.encode())]  # the same draws whatever else runs
        if "plans" in args.datasets:
            t0 = time.perf_counter()
            if scene.name in given:
                source, document = given[scene.name]
                source = str(source)
            else:
                from reconfig import pipeline  # only when planning

                print(f"{scene.name}: planning ...", flush=True)
                document, source = pipeline.plan(scene).document, "plan (seed 0)"
            plan_s = time.perf_counter() - t0
            problems, residual = plan_step_problems(
                scene, document, np.random.default_rng([*key, 0])
            )
            models = list(MODELS[1:])
            if problems.sliding.any():
                models.append(SLIDE_SCALED)
            summary, solved = run_dataset(problems, models)
            summary["plan_residual_max"] = residual
            name = f"plans/{scene.name}"
            results["datasets"][name] = summary
            results["plans"][scene.name] = {
                "source": source,
                "status": document["status"],
                "message": document["message"],
                "steps": len(document["steps"]),
                "plan_s": plan_s,
            }
            _collect(ratios, "plans", solved)
            answers["plans"].append(solved)
            print(_line(name, summary), flush=True)
        if "random" in args.datasets:
            problems = random_problems(scene, args.samples, np.random.default_rng([*key, 1]))
            summary, solved = run_dataset(problems, MODELS[1:])
            name = f"random/{scene.name}"
            results["datasets"][name] = summary
            _collect(ratios, "random", solved)
            answers["random"].append(solved)
            print(_line(name, summary), flush=True)
    for kind, runs in answers.items():
        if len(runs) > 1:
            results["datasets"][f"{kind}/all"] = pooled_summary(runs)
    order = {kind: i for i, kind in enumerate(DATASETS)}
    results["datasets"] = dict(  # plan data sets first, each kind's pool last
        sorted(
            results["datasets"].items(),
            key=lambda item: (order[item[0].split("/")[0]], item[0].endswith("/all")),
        )
    )
    results["timings_s"]["total"] = time.perf_counter() - t_start

    atomic_write_text(output / "results.json", json.dumps(results, indent=2) + "\n")
    table = table_markdown(results)
    atomic_write_text(output / "table.md", table)
    save_figure(output / "cone.png", results, ratios)
    print(table)
    print(f"wrote {output / 'results.json'}, {output / 'table.md'}, {output / 'cone.png'}")
    return 0


def _collect(ratios: dict, kind: str, solved: dict[str, Solved]) -> None:
    cone = solved["cone"]
    for model in ratios:
        both = cone.feasible & solved[model].feasible
        ratios[model][kind].append(solved[model].normal_sum[both] / cone.normal_sum[both])


def _line(name: str, summary: dict) -> str:
    face = summary["pyramid_face"]
    return (
        f"{name}: {summary['problems']} problems, cone feasible {summary['cone']['feasible']}, "
        f"face-aligned pyramid rejects {_pct(face['rejected_fraction'])}, "
        f"normal-force ratio median {_num(face['normal_force_ratio']['median'])}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
