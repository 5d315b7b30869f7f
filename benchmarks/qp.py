"""Time per contact-force QP solve, by backend, on one path of planar problems.

The problems: the three-arm ellipse scene's object moved from its start to its goal
along the screw between them (``kernels.lie.se2.interpolate``), ``PROBLEMS`` poses; each
contact at its initial boundary parameter plus a small random offset (fixed seed, so
neighbouring problems differ a little); the external wrench is gravity plus the table's
friction for the motion to the next pose (``kernels.planar.energy.external_wrenches``);
every contact rolling. Each problem is the QP of ``reconfig.forces.contact_forces.force_qp`` (3
contacts: 6 variables, 3 equalities, 9 inequality rows; two-sided rows count once).

Timed: the backend's ``solve`` call alone (matrices built beforehand), median over all
problems and ``repeats`` passes along the path. ProxSuite is timed raw, without the
DAQP second opinion the planner adds. In the plane the friction cone is linear, so the
QP is the exact-cone problem: quadprog (exact active set; GPL, so a reference only)
gives the reference optimum. Each row's notes count the answers that disagree with it:
verdict differs (after the 1e-8 post-check of ``reconfig.forces.contact_forces``) or
forces differ by
more than 1e-6 N.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import daqp
import jax
import jax.numpy as jnp
import numpy as np
import qpsolvers

from kernels.lie import se2
from kernels.modes import ROLL
from kernels.planar import contact as planar_contact
from kernels.planar import energy as planar_energy
from reconfig.config.loading import load_scene
from reconfig.forces import contact_forces as forces
from reconfig.forces.qp_backends import ProxSuiteBackend, QpsolversBackend
from reconfig.planar import model as geometry

SCENE = Path(__file__).parent.parent / "examples" / "three-arms-ellipse.toml"
PROBLEMS = 200
CONTACT_JITTER = 0.01  # rad of boundary parameter, standard deviation
SEED = 0
AGREEMENT = 1e-6  # N


def _frames(shape, poses, parameters):
    frame = jax.vmap(jax.vmap(planar_contact.contact_frame, (None, None, 0)), (0, None, 0))
    return frame(poses, shape, parameters)


def problems(count: int = PROBLEMS, seed: int = SEED):
    """``(qps, checks)``: per problem the QP ``(H, g, A, b, C, lower, upper)`` and the
    arguments of the post-check ``(G, w_ext, mu, modes, slip, f_min, f_max)``."""
    scene = load_scene(SCENE)
    start = np.asarray(scene.object.start, np.float64)
    goal = np.asarray(scene.object.goal, np.float64)
    goal[2] = start[2] + float(se2.wrap_angle(goal[2] - start[2]))  # the short way round
    fractions = jnp.linspace(0.0, 1.0, count)
    poses = jax.vmap(se2.interpolate, (None, None, 0))(
        jnp.asarray(start), jnp.asarray(goal), fractions
    )
    model = geometry.force_model(scene)
    w_ext = np.asarray(planar_energy.external_wrenches(poses, model))
    rng = np.random.default_rng(seed)
    initial = np.array([a.contact for a in scene.agents])
    parameters = initial + CONTACT_JITTER * rng.standard_normal((count, initial.size))
    shape = geometry.object_shape(scene.object.shape)
    points, normals, _ = (np.asarray(x) for x in _frames(shape, poses, jnp.asarray(parameters)))
    com_object = np.asarray(model.com_object)
    mu = np.array([a.friction for a in scene.agents])
    n = mu.size
    modes, slip = np.full(n, ROLL), np.ones(n)
    f_min, f_max = scene.forces.min_normal_force, scene.forces.max_normal_force
    grasp = jax.jit(planar_contact.grasp_matrix)
    qps, checks = [], []
    for k in range(count):
        com = geometry.com_world(np.asarray(poses[k]), com_object)
        G = np.asarray(grasp(jnp.asarray(points[k] - com), jnp.asarray(normals[k])))
        qps.append(forces.force_qp(G, w_ext[k], mu, modes, slip, f_min, f_max))
        checks.append((G, w_ext[k], mu, modes, slip, f_min, f_max))
    return qps, checks


class _NativeDaqp:
    """``daqp.solve`` called directly (one stacked constraint matrix, equalities as
    sense 5, same tolerances as reconfig's DAQP backend): the cost of the interface."""

    def solve(self, H, g, A, b, C, lower, upper, warm=False):
        rows = np.concatenate([C, A])
        upper = np.minimum(np.concatenate([upper, b]), 1e30)
        lower = np.maximum(np.concatenate([lower, b]), -1e30)
        sense = np.zeros(rows.shape[0], dtype=np.intc)
        sense[C.shape[0] :] = 5
        x, _, exitflag, _ = daqp.solve(
            H, g, rows, upper, lower, sense, primal_tol=1e-12, eq_reduction=1
        )
        return np.array(x) if exitflag > 0 else None


def _verdict(x, check):
    if x is None:
        return "infeasible"
    equilibrium, violation = forces.check_forces(*check[:2], x, *check[2:])
    ok = equilibrium <= forces.EQUILIBRIUM_TOLERANCE and violation <= forces.FRICTION_TOLERANCE
    return "solved" if ok else "rejected"


def _run(make_backend, qps, repeats, warm, fresh=False):
    """Median microseconds per solve, and the first pass's answers."""
    backend = make_backend()
    times, answers = [], []
    for r in range(repeats):
        for k, qp in enumerate(qps):
            if fresh:
                t0 = time.perf_counter()
                backend = make_backend()
                x = backend.solve(*qp)
            else:
                t0 = time.perf_counter()
                x = backend.solve(*qp, warm=warm and (r > 0 or k > 0))
            times.append(time.perf_counter() - t0)
            if r == 0:
                answers.append(None if x is None else np.array(x))
    return 1e6 * float(np.median(times)), answers


def _disagreements(answers, reference, checks):
    count = 0
    for x, ref, check in zip(answers, reference, checks, strict=True):
        if _verdict(x, check) != "solved" or np.max(np.abs(x - ref)) > AGREEMENT:
            count += 1
    return count


def measure(repeats: int = 5):
    """Rows ``(name, value, unit, notes)``: median microseconds per QP solve."""
    qps, checks = problems()
    reference = [QpsolversBackend("quadprog").solve(*qp) for qp in qps]
    feasible = [k for k, check in enumerate(checks) if _verdict(reference[k], check) == "solved"]
    qps = [qps[k] for k in feasible]
    checks = [checks[k] for k in feasible]
    reference = [reference[k] for k in feasible]
    count = len(qps)
    base = (
        f"{count} feasible planar 3-contact problems of {PROBLEMS} along the start-goal "
        f"path of three-arms-ellipse (contacts jittered {CONTACT_JITTER} rad, seed {SEED})"
    )
    # (row, backend factory, warm start, new object per problem, description)
    variants = [
        (
            "qp.proxsuite_warm_us",
            ProxSuiteBackend,
            True,
            False,
            "ProxSuite dense, one object updated in place, warm start from the previous "
            "answer along the path",
        ),
        (
            "qp.proxsuite_cold_us",
            ProxSuiteBackend,
            False,
            False,
            "ProxSuite dense, one object updated in place, cold (equality-constrained "
            "initial guess)",
        ),
        (
            "qp.proxsuite_new_object_us",
            ProxSuiteBackend,
            False,
            True,
            "ProxSuite dense, a new QP object (construction and init) for every problem",
        ),
    ]
    installed = qpsolvers.available_solvers
    for name in [name for name in ("daqp", "piqp", "quadprog") if name in installed]:
        description = f"{name} through qpsolvers (reconfig.forces.qp_backends defaults)"
        variants.append(
            (f"qp.{name}_us", partial(QpsolversBackend, name), False, False, description)
        )
    if "daqp" in installed:
        description = "daqp.solve called directly (no input checks, no qpsolvers conversion)"
        variants.append(("qp.daqp_native_us", _NativeDaqp, False, False, description))
    rows = []
    for row, make, warm, fresh, what in variants:
        microseconds, answers = _run(make, qps, repeats, warm, fresh)
        wrong = _disagreements(answers, reference, checks)
        notes = (
            f"{what}; median of {repeats} passes over {base}; {wrong} of {count} answers "
            f"disagree with the exact-cone optimum (quadprog reference; verdict after the "
            f"1e-8 post-check, or forces more than {AGREEMENT:g} N apart)"
        )
        rows.append((row, microseconds, "us", notes))
    return rows
