"""Spatial contact forces on the host: exact-cone refinement and the force-closure margin.

MODEL.md §2 (items 2-4) and §4 for spatial point contacts with friction. Forces are on
the object, ``f_i = (f_x, f_y, f_z)`` (N) in contact ``i``'s frame ``C_i`` (z the object's
outward normal, so ``f_z <= 0`` pushes inward); ``G`` (6, 3n) maps them to the world
wrench about the COM (N, then N m; :func:`kernels.spatial.force_feasibility.grasp_matrix`)
and equilibrium is ``G f + w_ext = 0``.

- :func:`refine_spatial_forces`: the minimum-norm forces of one step, rolling and fixed
  contacts within the EXACT cone ``sqrt(f_x^2 + f_y^2) <= -mu f_z`` (cutting planes and
  a KKT-certified Newton polish, :func:`reconfig.forces.cone_qp.solve_cone_qp`), sliding
  contacts on the cone along their slip, ``f_t = -mu f_z s_hat``, normal bounds
  ``f_min <= -f_z <= f_max`` and optional joint-torque limits.
- :func:`refine_spatial_segment`: the same at every step of a segment, reporting the
  first step that fails and why.
- :func:`spatial_force_closure`: ``rank G`` and the exact-cone force-closure margin,
  by cutting planes on a linear programme (SciPy's HiGHS).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from reconfig.errors import ReconfigError
from reconfig.forces.cone_qp import ConeSolution, solve_cone_qp
from reconfig.forces.contact_forces import ForceClosure
from reconfig.forces.holding_margin import check_target_margin, solve_steps_with_margin
from reconfig.forces.qp_backends import NATIVE_PROXSUITE, QPBackend, make_backend
from reconfig.forces.segment_forces import SegmentForces

__all__ = [
    "ConeSolution",
    "SpatialSegmentForces",
    "refine_spatial_forces",
    "refine_spatial_segment",
    "spatial_force_closure",
]

WRENCH_DIMENSION = 6
RANK_TOLERANCE = 1e-9
"""Singular values of ``G`` (moment rows divided by the largest lever arm, so in N per
N) below this do not count towards its rank."""


def refine_spatial_forces(
    G,
    w_ext,
    mu,
    modes,
    slips,
    f_min: float,
    f_max: float,
    backend: str | QPBackend = NATIVE_PROXSUITE,
    torque_maps=None,
    max_torque=None,
    tol: float = 1e-9,
    max_rounds: int = 20,
    guess=None,
) -> ConeSolution:
    """The minimum-norm contact forces of one spatial step (MODEL.md §4).

    ``G`` (6, 3n); ``w_ext`` (6,), N and N m about the COM (world axes); ``mu`` (n,);
    ``modes`` (n,) of FIXED, ROLL, SLIDE (:mod:`kernels.planar.contact`); ``slips``
    (n, 2) each sliding contact's unit slip direction of the agent relative to the
    object (contact-frame x, y; ignored at the others); ``f_min``, ``f_max`` normal
    bounds, N. ``torque_maps`` (n, L, 3), N m per N (agent i's joint torques are
    ``torque_maps[i] @ f_i``, ``f_i`` in its contact frame) with ``max_torque`` (n, L),
    N m (> 0, ``inf`` = unlimited): ``|tau_ij| <= max_torque[i, j]``; both or neither.
    ``backend``: a name (``"proxsuite"``, the default, with its DAQP second opinion, or
    a qpsolvers name) or a :class:`~reconfig.forces.qp_backends.QPBackend`. ``tol``: accepted
    distance outside a cone, N. ``guess`` (n, 3), N: forces to polish first (a
    neighbouring step's; :func:`~reconfig.forces.cone_qp.solve_cone_qp`).

    Returns a :class:`~reconfig.forces.cone_qp.ConeSolution`: ``status`` "solved",
    "infeasible" or "failed", ``forces`` (n, 3), ``reason``, ``cone_violation``,
    ``equilibrium_residual``, ``torque_violation``, ``rounds``, ``cuts``,
    ``solve_time_s``.
    """
    return solve_cone_qp(
        G,
        w_ext,
        mu,
        f_min,
        f_max,
        backend,
        tol,
        max_rounds,
        modes=modes,
        slips=slips,
        torque_maps=torque_maps,
        max_torque=max_torque,
        guess=guess,
    )


@dataclass(frozen=True)
class SpatialSegmentForces(SegmentForces):
    """Refined spatial contact forces at every step of a segment: the planar
    :class:`~reconfig.forces.segment_forces.SegmentForces` with :class:`ConeSolution` steps, so
    ``forces`` is (K+1, n, 3) ``(f_x, f_y, f_z)`` per step and contact (contact frames, N)."""

    @property
    def cone_violations(self) -> np.ndarray:
        """(K+1,) worst friction-law violation per step (exact cone, sliding ray), N."""
        return np.array([s.cone_violation for s in self.steps])

    @property
    def friction_violations(self) -> np.ndarray:
        return self.cone_violations


def _stepped(value, name: str, shape: tuple) -> np.ndarray:
    array = np.asarray(value, np.float64)
    if array.shape != shape:
        raise ReconfigError(f"{name} has shape {array.shape}; expected {shape}")
    return array


def refine_spatial_segment(
    G_steps,
    w_ext_steps,
    mu,
    modes_steps,
    slip_steps,
    f_min: float,
    f_max: float,
    backend: str | QPBackend = NATIVE_PROXSUITE,
    torque_maps=None,
    max_torque=None,
    tol: float = 1e-9,
    target_margin: float = 0.0,
) -> SpatialSegmentForces:
    """:func:`refine_spatial_forces` at every step of a segment, at the largest common
    friction margin up to ``target_margin`` that each step allows (the holding contacts'
    cones shrunk to ``(1 - s) mu``; :func:`reconfig.forces.holding_margin.solve_with_margin`;
    0, the default, is the plain problem).

    ``G_steps`` (K+1, 6, 3n); ``w_ext_steps`` (K+1, 6); ``mu`` (n,); ``modes_steps`` (K+1, n);
    ``slip_steps`` (K+1, n, 2); ``torque_maps`` (K+1, n, L, 3) with ``max_torque`` (n, L) per agent,
    or in the joint form (K+1, n, J, 3) with (J,) for joints several contacts load
    (``reconfig.forces.cone_qp.solve_cone_qp``), or neither. One backend object serves every step.
    Shapes are checked before any solve; every step is solved, and ``status`` and ``reason`` name
    the first step that is not solved. Each solve first polishes the last exact answer (the previous
    step's: neighbouring steps mostly share their active set).
    """
    mu = np.asarray(mu, np.float64)
    if mu.ndim != 1:
        raise ReconfigError(f"mu has shape {mu.shape}; expected (n,)")
    n = mu.shape[0]
    G_steps = np.asarray(G_steps, np.float64)
    if G_steps.ndim != 3 or G_steps.shape[1:] != (6, 3 * n) or G_steps.shape[0] < 1:
        raise ReconfigError(
            f"G_steps has shape {G_steps.shape}; expected (K+1, 6, {3 * n}) with K+1 >= 1"
        )
    steps = G_steps.shape[0]
    w_ext_steps = _stepped(w_ext_steps, "w_ext_steps", (steps, 6))
    modes_steps = _stepped(modes_steps, "modes_steps", (steps, n))
    slip_steps = _stepped(slip_steps, "slip_steps", (steps, n, 2))
    if (torque_maps is None) != (max_torque is None):
        raise ReconfigError("give both torque_maps and max_torque, or neither")
    if torque_maps is not None:
        max_torque = np.asarray(max_torque, np.float64)
        if max_torque.ndim not in (1, 2) or (max_torque.ndim == 2 and max_torque.shape[0] != n):
            raise ReconfigError(
                f"max_torque has shape {max_torque.shape}; expected ({n}, L) or (J,)"
            )
        shape = (steps, n, max_torque.shape[-1], 3)
        torque_maps = _stepped(torque_maps, "torque_maps", shape)
    target_margin = check_target_margin(target_margin)
    qp = make_backend(backend)
    last_exact = None  # the last polished forces: the next solve polishes them first

    def solve(k, step_mu):
        nonlocal last_exact
        maps = None if torque_maps is None else torque_maps[k]
        args = (G_steps[k], w_ext_steps[k], step_mu, modes_steps[k], slip_steps[k])
        solution = refine_spatial_forces(
            *args, f_min, f_max, qp, maps, max_torque, tol, guess=last_exact
        )
        if solution.solved and solution.polished:
            last_exact = solution.forces
        return solution

    solutions = solve_steps_with_margin(solve, mu, modes_steps, target_margin)
    return SpatialSegmentForces.from_steps(solutions, lambda s: s.reason)


def spatial_force_closure(G, mu, tol: float = 1e-9, max_rounds: int = 100) -> ForceClosure:
    """Rank and exact-cone force-closure margin of spatial frictional point contacts.

    ``G`` (6, 3n), ``mu`` (n,). The margin is the largest ``d`` (N per N of mean normal
    force) such that an internal force (``G f = 0``) with mean normal force 1 N keeps
    distance ``>= d`` from every EXACT cone's surface and from zero normal force:

        maximise d  s.t.  G f = 0,  sum_i (-f_z,i) = n,  -f_z,i >= d,
                          (-mu_i f_z,i - |f_t,i|) / sqrt(1 + mu_i^2) >= d,

    where the second quotient is the Euclidean distance from an interior point to the
    round cone's surface. It is solved as a linear programme by cutting planes:
    ``|f_t|`` is replaced by ``u . f_t`` over a growing set of unit directions ``u``
    (first ``+-x, +-y``), and the tangent direction of every contact that breaks the
    round constraint by more than ``tol`` is added, until none does. The margin
    returned is the one the final internal force actually achieves (its smallest
    distance, computed with the round cone), so it never overstates the LP optimum and
    is within about ``tol`` of it (still a valid, achieved margin if ``max_rounds`` LPs
    do not converge). ``-inf`` when no internal force with positive mean
    squeeze exists. ``closed`` needs rank 6 and margin > 1e-9.
    """
    G = np.asarray(G, np.float64)
    mu = np.asarray(mu, np.float64)
    if mu.ndim != 1 or np.any(mu < 0) or not np.all(np.isfinite(mu)):
        raise ReconfigError(f"mu must be a finite (n,) array >= 0, got {mu}")
    n = mu.shape[0]
    if G.shape != (WRENCH_DIMENSION, 3 * n) or not np.all(np.isfinite(G)):
        raise ReconfigError(f"G has shape {G.shape}; expected finite (6, {3 * n})")
    lever = max(float(np.max(np.abs(G[3:]))), 1e-6)
    G_newtons = np.concatenate([G[:3], G[3:] / lever])
    rank = int(np.linalg.matrix_rank(G_newtons, tol=RANK_TOLERANCE))
    slope = np.sqrt(1.0 + mu**2)
    variables = 3 * n + 1  # (f_1, ..., f_n, d)
    cost = np.zeros(variables)
    cost[-1] = -1.0
    A_eq = np.zeros((WRENCH_DIMENSION + 1, variables))
    A_eq[:WRENCH_DIMENSION, : 3 * n] = G_newtons
    A_eq[WRENCH_DIMENSION, 2 : 3 * n : 3] = -1.0
    b_eq = np.zeros(WRENCH_DIMENSION + 1)
    b_eq[-1] = float(n)
    base_rows = []
    for i in range(n):
        row = np.zeros(variables)
        row[3 * i + 2], row[-1] = 1.0, 1.0  # f_z + d <= 0
        base_rows.append(row)
    directions = [(i, np.array(u)) for i in range(n) for u in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    bounds = [(None, None)] * (3 * n) + [(None, 1.0)]

    for _ in range(int(max_rounds)):
        rows = list(base_rows)
        for i, u in directions:
            row = np.zeros(variables)  # u . f_t + mu f_z + sqrt(1 + mu^2) d <= 0
            row[3 * i : 3 * i + 3] = (u[0], u[1], mu[i])
            row[-1] = slope[i]
            rows.append(row)
        result = scipy.optimize.linprog(
            cost,
            A_ub=np.array(rows),
            b_ub=np.zeros(len(rows)),
            A_eq=A_eq,
            b_eq=b_eq,
            bounds=bounds,
            method="highs",
        )
        if result.status != 0:
            return ForceClosure(rank, float("-inf"), WRENCH_DIMENSION)
        forces, d = result.x[: 3 * n].reshape(n, 3), result.x[-1]
        tangential = np.hypot(forces[:, 0], forces[:, 1])
        excess = tangential - (-mu * forces[:, 2] - slope * d)
        outside = np.flatnonzero(excess > tol)
        if outside.size == 0:
            break
        directions += [(int(i), forces[i, :2] / tangential[i]) for i in outside]
    normal = -forces[:, 2]
    achieved = np.minimum((mu * normal - tangential) / slope, normal)
    return ForceClosure(rank, float(np.min(achieved)), WRENCH_DIMENSION)
