"""experiments/03_pyramid_vs_cone.py: outputs, and the invariants its numbers rest on.

The pyramid's planar section only shrinks the friction cone, so it can never admit a
problem the cone rejects, nor need less force: the least total normal force (LP) and the
QP's optimum |f| are never smaller under the pyramid. (The minimum-norm QP's total
normal force itself may dip slightly below the cone's, since the QP does not minimise it.)
The cone QP's optimum is checked against an independent SLSQP solve with constraints
written here from MODEL.md §2-§4.
"""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest
import scipy.optimize

from kernels.modes import ROLL
from reconfig.config.loading import load_scene
from reconfig.forces.contact_forces import solve_contact_forces
from reconfig.io.plan_file import write_plan
from reconfig.planar.document import contact_frames, plan_document, plan_external_wrenches

experiment = importlib.import_module("experiments.03_pyramid_vs_cone")

SCENE = experiment.EXAMPLES / "three-arms-ellipse.toml"
SAMPLES = 40


@pytest.fixture(scope="module")
def random_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cone")
    code = experiment.main(
        [
            "--scenes",
            str(SCENE),
            "--datasets",
            "random",
            "--samples",
            str(SAMPLES),
            "-o",
            str(folder),
        ]
    )
    assert code == 0
    return folder


@pytest.fixture(scope="module")
def solved():
    scene = load_scene(SCENE)
    problems = experiment.random_problems(scene, SAMPLES, np.random.default_rng(7))
    return problems, {m: experiment.solve_model(problems, m) for m in experiment.MODELS}


def test_outputs_are_written(random_run):
    results = json.loads((random_run / "results.json").read_text())
    summary = results["datasets"]["random/three-arms-ellipse"]
    assert summary["problems"] == SAMPLES
    assert 0 < summary["cone"]["feasible"] <= SAMPLES
    for model in ("pyramid_face", "pyramid_sampled"):
        m = summary[model]
        assert m["admitted_not_cone"] == 0
        assert m["feasible"] + m["rejected"] == summary["cone"]["feasible"]
        assert m["qp_lp_disagreements"] == 0
        if m["min_squeeze_ratio"]["count"]:
            assert m["min_squeeze_ratio"]["min"] >= 1.0 - 1e-6
    assert "random/three-arms-ellipse" in (random_run / "table.md").read_text()
    assert (random_run / "cone.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(random_run.glob(".*.tmp"))


def test_section_friction_spans_face_to_edge():
    mu = 0.6
    assert experiment.pyramid_section_friction(mu, 0.0) == pytest.approx(mu / np.sqrt(2))
    assert experiment.pyramid_section_friction(mu, np.pi / 2) == pytest.approx(mu / np.sqrt(2))
    assert experiment.pyramid_section_friction(mu, np.pi / 4) == pytest.approx(mu)
    a = np.linspace(0.0, np.pi / 2, 101)
    values = experiment.pyramid_section_friction(mu, a)
    assert np.all(values >= mu / np.sqrt(2) - 1e-12) and np.all(values <= mu + 1e-12)


@pytest.mark.parametrize("model", ["pyramid_face", "pyramid_sampled"])
def test_pyramid_never_beats_the_cone(solved, model):
    problems, answers = solved
    cone, pyramid = answers["cone"], answers[model]
    assert cone.feasible.any()
    assert not np.any(pyramid.feasible & ~cone.feasible)
    both = cone.feasible & pyramid.feasible
    assert both.any()
    # The least squeeze each admits, and the QP's optimum, only grow on the smaller set.
    assert np.all(pyramid.min_squeeze[both] >= cone.min_squeeze[both] - 1e-6)
    assert np.all(pyramid.norm[both] >= cone.norm[both] - 1e-6)
    # The QP's answer squeezes at least the least squeeze (and the LP agrees on feasibility).
    for answer in (cone, pyramid):
        assert np.array_equal(answer.feasible, answer.lp_status == 0)
        ok = answer.feasible
        assert np.all(answer.normal_sum[ok] >= answer.min_squeeze[ok] - 1e-6)


def _independent_qp(G, w_ext, mu, f_min, f_max):
    """min 1/2 |f|^2 s.t. G f = -w, |f_t| <= -mu f_n, f_min <= -f_n <= f_max (SLSQP)."""
    n = len(mu)
    rows = []  # rows @ f >= 0: the two cone edges of each contact
    for i in range(n):
        for sign in (1.0, -1.0):
            row = np.zeros(2 * n)
            row[2 * i], row[2 * i + 1] = -sign, -mu[i]  # -mu f_n - sign f_t >= 0
            rows.append(row)
    rows = np.array(rows)
    bounds = [(None, None), (-f_max, -f_min)] * n
    # A feasible start: the least-squeeze LP (scipy's HiGHS), also an independent verdict.
    lp = scipy.optimize.linprog(
        np.tile([0.0, -1.0], n),
        A_ub=-rows,
        b_ub=np.zeros(len(rows)),
        A_eq=G,
        b_eq=-w_ext,
        bounds=bounds,
        method="highs",
    )
    if lp.status != 0:
        return lp.status, None
    result = scipy.optimize.minimize(
        lambda f: 0.5 * f @ f,
        lp.x,
        jac=lambda f: f,
        bounds=bounds,
        constraints=[
            {"type": "eq", "fun": lambda f: G @ f + w_ext, "jac": lambda f: G},
            {"type": "ineq", "fun": lambda f: rows @ f, "jac": lambda f: rows},
        ],
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 1000},
    )
    assert result.success, result.message
    return 0, result.x


def test_cone_qp_matches_an_independent_solve(solved):
    problems, answers = solved
    cone = answers["cone"]
    checked = {True: 0, False: 0}
    for k in range(len(problems)):
        feasible = bool(cone.feasible[k])
        if checked[feasible] >= 4:
            continue
        checked[feasible] += 1
        assert np.all(problems.modes[k] == ROLL)
        status, f = _independent_qp(
            problems.G[k], problems.w_ext[k], problems.mu[k], problems.f_min, problems.f_max
        )
        assert (status == 0) == feasible
        if feasible:
            ours = cone.forces[k].reshape(-1)
            assert 0.5 * ours @ ours == pytest.approx(0.5 * f @ f, rel=1e-6, abs=1e-9)
            np.testing.assert_allclose(ours, f, atol=1e-4)
    assert checked[True] >= 1


def _holding_plan(scene, steps: int) -> dict:
    """A plan document that holds the object at its start: the cone QP's forces for the
    scene's initial grasp (arms' joint angles are not read by the experiment)."""
    n = len(scene.agents)
    poses = np.repeat(np.asarray(scene.object.start, np.float64)[None], steps, axis=0)
    u = np.repeat(np.array([a.contact for a in scene.agents])[None], steps, axis=0)
    w_ext = plan_external_wrenches(poses, scene)
    points, normals, _ = (np.asarray(a) for a in contact_frames(scene, poses, u))
    G = experiment.grasp_matrix(points[0] - poses[0, :2], normals[0])
    mu = [a.friction for a in scene.agents]
    forces = solve_contact_forces(G, w_ext[0], mu, [ROLL] * n, [1.0] * n, 0.1, 50.0)
    assert forces.solved
    return plan_document(
        scene,
        poses=poses,
        u=u,
        q=np.zeros((steps, n, 3)),
        modes=np.full((steps, n), ROLL),
        forces=np.repeat(forces.forces[None], steps, axis=0),
        external_wrenches=w_ext,
        status="solved",
        message="",
        seed=0,
        subgoals=poses[[0, -1]],
        stats={},
    )


def test_plan_steps_rebuild_the_plans_equilibrium(tmp_path):
    scene = load_scene(SCENE)
    plan_path = tmp_path / "plan.json"
    write_plan(plan_path, _holding_plan(scene, steps=3))
    out = tmp_path / "out"
    argv = ["--scenes", str(SCENE), "--datasets", "plans", "--plans", str(plan_path)]
    assert experiment.main([*argv, "-o", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    ((name, summary),) = results["datasets"].items()
    assert name == "plans/three-arms-ellipse"
    assert results["plans"]["three-arms-ellipse"]["source"] == str(plan_path)
    assert summary["problems"] == 3
    assert summary["plan_residual_max"] < 1e-7  # the plan's own forces balance our G
    assert summary["cone"]["feasible"] == 3  # so a cone solution exists at every step
    assert summary["pyramid_face"]["admitted_not_cone"] == 0
