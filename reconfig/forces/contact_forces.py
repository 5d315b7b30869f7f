"""Contact forces on the host: the force QP (ProxSuite) and the force-closure margin.

Planar contact forces are ``(f_t, f_n)`` per contact in the object's contact frame
(forces on the object, ``f_n <= 0`` pushes inward). The planar friction cone is already
linear, so the QP here is exact (MODEL.md §2, §4):

    minimise    1/2 |f|^2
    subject to  G f = -w_ext                                  (equilibrium)
                roll, fixed:  |f_t| <= -mu f_n                 (friction cone)
                slide:        f_t = -mu f_n * slip_sign        (on the cone, along the slip)
                f_min <= -f_n <= f_max                         (normal force bounds)
                optionally |tau_ij| <= tau_max,ij              (joint-torque limits)

:func:`force_qp` writes it out; one :class:`ContactForceQP` per contact count solves it
with a backend of :mod:`reconfig.forces.qp_backends` (by default a ProxSuite dense QP object
whose structure never changes: a sliding contact's equality is an inequality row with
equal bounds), so a path of problems reuses it and warm-starts from the previous
answer. Whatever the solver reports, the answer is re-checked (``equilibrium_residual``,
``friction_violation``, ``torque_violation``) before it is called solved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from kernels.modes import SLIDE
from reconfig.errors import ReconfigError
from reconfig.forces.qp_backends import NATIVE_PROXSUITE, QPBackend, make_backend

EQUILIBRIUM_TOLERANCE = 1e-8  # N (and N m): accepted |G f + w_ext|
FRICTION_TOLERANCE = 1e-8  # N: accepted friction-law violation
TORQUE_TOLERANCE = 1e-8  # N m: accepted excess of a joint torque over its limit
ROWS_PER_CONTACT = 3


@dataclass(frozen=True)
class ForceSolution:
    """The result of a contact-force solve; ``status`` says whether to trust it."""

    status: str
    """"solved", "infeasible" (no admissible forces) or "failed" (solver trouble)."""
    forces: np.ndarray
    """(n, 2) ``(f_t, f_n)`` per contact, N; the solver's last iterate when not solved
    (NaN when the solver returned none)."""
    equilibrium_residual: float
    """|G f + w_ext|, N and N m."""
    friction_violation: float
    """Worst friction-law or normal-bound violation over the contacts, N."""
    solve_time_s: float
    message: str = ""
    solver: str = "proxsuite"
    """Which solver produced ``forces``."""
    torque_violation: float = 0.0
    """Worst excess of a joint torque over its limit, N m (0 without torque limits)."""
    margin: float = 0.0
    """The common friction margin ``s`` of the holding contacts' shrunken cones these
    forces were solved in (:mod:`reconfig.forces.holding_margin`); 0 without one."""

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def friction_rows(mu, modes, slip_signs, f_min, f_max):
    """Inequality rows ``l <= C f <= u`` of the friction law and normal-force bounds.

    Three rows per contact in a fixed layout, so the QP's structure does not depend on
    the modes: ``[1, mu]`` and ``[-1, mu]`` (cone edges; for sliding the first becomes
    the equality ``f_t + mu slip f_n = 0``) and ``f_n`` in ``[-f_max, -f_min]``.
    """
    mu = np.asarray(mu, np.float64)
    modes = np.asarray(modes)
    slip_signs = np.asarray(slip_signs, np.float64)
    n = mu.shape[0]
    C = np.zeros((ROWS_PER_CONTACT * n, 2 * n))
    lower = np.full(ROWS_PER_CONTACT * n, -np.inf)
    upper = np.zeros(ROWS_PER_CONTACT * n)
    for i in range(n):
        r, c = ROWS_PER_CONTACT * i, 2 * i
        sliding = modes[i] == SLIDE
        C[r, c : c + 2] = (1.0, mu[i] * slip_signs[i]) if sliding else (1.0, mu[i])
        lower[r] = 0.0 if sliding else -np.inf
        C[r + 1, c : c + 2] = (-1.0, mu[i])
        C[r + 2, c + 1] = 1.0
        lower[r + 2], upper[r + 2] = -f_max, -f_min
    return C, lower, upper


def check_forces(G, w_ext, forces, mu, modes, slip_signs, f_min, f_max):
    """``(equilibrium_residual, worst friction/bound violation)`` of given forces."""
    forces = np.asarray(forces, np.float64).reshape(-1, 2)
    equilibrium = float(np.linalg.norm(G @ forces.reshape(-1) + w_ext))
    law = friction_violations(forces, mu, modes, slip_signs)
    bounds = np.maximum(np.maximum(f_min + forces[:, 1], -forces[:, 1] - f_max), 0.0)
    return equilibrium, float(max(np.max(law), np.max(bounds), 0.0))


def friction_violations(forces, mu, modes, slip_signs) -> np.ndarray:
    """(n,) :func:`kernels.planar.contact.friction_violation` of each contact force
    ``(f_t, f_n)`` (n, 2), N, in NumPy: the host checks one step at a time, where a
    jitted call's dispatch would cost more than the QP."""
    f_t, f_n = forces[:, 0], forces[:, 1]
    mu, slip_signs = np.asarray(mu, np.float64), np.asarray(slip_signs, np.float64)
    sliding = (np.asarray(modes) == SLIDE) & (slip_signs != 0)
    inside_cone = np.maximum(np.abs(f_t) + mu * f_n, 0.0)
    on_boundary = np.abs(f_t + mu * f_n * slip_signs)
    return np.where(sliding, on_boundary, inside_cone) + np.maximum(f_n, 0.0)


def force_qp(G, w_ext, mu, modes, slip_signs, f_min, f_max, torque_map=None, torque_limit=None):
    """The contact-force QP ``(H, g, A, b, C, lower, upper)`` of the module docstring.

    ``G`` (3, 2n), ``w_ext`` (3,). The torque equation is divided by the largest lever
    arm in ``G`` (m) so both equations are in newtons: without a preconditioner ProxSuite
    otherwise calls feasible grasps infeasible. Rows of ``C``: :func:`friction_rows`,
    then, when ``torque_map`` (n, L, 2) and ``torque_limit`` (n, L) are given, one row
    per joint ``-limit <= tau_ij <= limit`` with ``tau_i = torque_map[i] @ f_i`` (N m;
    an infinite limit leaves the row unbounded), each divided by its largest coefficient
    (m) so it too reads in newtons.
    """
    G = np.asarray(G, np.float64)
    w_ext = np.asarray(w_ext, np.float64)
    n = G.shape[1] // 2
    C, lower, upper = friction_rows(mu, modes, slip_signs, f_min, f_max)
    if torque_map is not None:
        torque_map = np.asarray(torque_map, np.float64)
        limit = np.asarray(torque_limit, np.float64)
        links = torque_map.shape[1]
        rows = np.zeros((n * links, 2 * n))
        for i in range(n):
            rows[i * links : (i + 1) * links, 2 * i : 2 * i + 2] = torque_map[i]
        scale = np.max(np.abs(rows), axis=1)
        scale = np.where(scale > 1e-12, scale, 1.0)
        bound = limit.reshape(-1) / scale
        C = np.concatenate([C, rows / scale[:, None]])
        lower = np.concatenate([lower, -bound])
        upper = np.concatenate([upper, bound])
    lever = max(float(np.max(np.abs(G[2]))), 1e-6)
    scale = np.array([1.0, 1.0, 1.0 / lever])
    return np.eye(2 * n), np.zeros(2 * n), scale[:, None] * G, -scale * w_ext, C, lower, upper


def torque_violation(forces, torque_map, torque_limit) -> float:
    """Worst excess of ``|tau_ij|`` over its limit, N m (0 within limits): ``forces``
    (n, 2), ``torque_map`` (n, L, 2), ``torque_limit`` (n, L)."""
    forces = np.asarray(forces, np.float64).reshape(-1, 2)
    tau = np.einsum("ilk,ik->il", np.asarray(torque_map, np.float64), forces)
    return float(max(np.max(np.abs(tau) - np.asarray(torque_limit, np.float64)), 0.0))


class ContactForceQP:
    """A reusable contact-force QP for ``n`` planar contacts.

    ``backend`` is a name for :func:`reconfig.forces.qp_backends.make_backend` (default
    ``"proxsuite"``: ProxSuite's dense QP object with PERFORMANCE.md's settings, tight
    ``eps_abs``, no preconditioner, and DAQP deciding whenever ProxSuite does not report
    solved) or a :class:`~reconfig.forces.qp_backends.QPBackend`. Along a path of problems the
    backend's QP object is reused and, with ``warm_start``, starts from the previous
    answer. Every answer is re-checked (equilibrium, friction, bounds, torque limits).
    """

    def __init__(
        self,
        n_contacts: int,
        eps_abs: float = 1e-9,
        max_iter: int = 10_000,
        backend: str | QPBackend = NATIVE_PROXSUITE,
        warm_start: bool = True,
    ):
        self.n = n_contacts
        self.eps_abs = eps_abs
        self.backend = make_backend(backend, eps_abs, max_iter)
        self.warm_start = warm_start
        self._solves = 0

    def solve(
        self,
        G,
        w_ext,
        mu,
        modes,
        slip_signs,
        f_min,
        f_max,
        torque_map=None,
        torque_limit=None,
    ) -> ForceSolution:
        """Forces for one problem; ``torque_map`` (n, L, 2) and ``torque_limit`` (n, L)
        (N m per N, N m) add joint-torque limits (see :func:`force_qp`)."""
        G = np.asarray(G, np.float64)
        w_ext = np.asarray(w_ext, np.float64)
        if G.shape != (3, 2 * self.n):
            raise ReconfigError(f"grasp matrix has shape {G.shape}; expected (3, {2 * self.n})")
        if (torque_map is None) != (torque_limit is None):
            raise ReconfigError("give both torque_map and torque_limit, or neither")
        problem = force_qp(G, w_ext, mu, modes, slip_signs, f_min, f_max, torque_map, torque_limit)
        start = time.perf_counter()
        x = self.backend.solve(*problem, warm=self.warm_start and self._solves > 0)
        self._solves += 1
        elapsed = time.perf_counter() - start
        backend = self.backend
        if x is None:
            x = backend.last_iterate
        mu, modes, slip_signs = np.asarray(mu), np.asarray(modes), np.asarray(slip_signs)
        if x is None:
            x = np.full(2 * self.n, np.nan)
            equilibrium = violation = torques = float("inf")
        else:
            equilibrium, violation = check_forces(G, w_ext, x, mu, modes, slip_signs, f_min, f_max)
            torques = 0.0 if torque_map is None else torque_violation(x, torque_map, torque_limit)
        ok = (
            equilibrium <= EQUILIBRIUM_TOLERANCE
            and violation <= FRICTION_TOLERANCE
            and torques <= TORQUE_TOLERANCE
        )
        if ok:
            verdict, message = "solved", ""
        elif backend.status in ("solved", "infeasible"):
            laws = "equilibrium and friction"
            if torque_map is not None:
                laws = "equilibrium, friction and the joint-torque limits"
            verdict = "infeasible"
            message = (
                f"no contact forces satisfy {laws} ({backend.solver}: {backend.status}; "
                f"equilibrium residual {equilibrium:.2e}, friction violation {violation:.2e}"
                + ("" if torque_map is None else f", torque excess {torques:.2e} N m")
                + ")"
            )
        else:
            verdict, message = "failed", f"{backend.solver} stopped: {backend.detail}"
        return ForceSolution(
            verdict,
            np.asarray(x, np.float64).reshape(-1, 2),
            equilibrium,
            violation,
            elapsed,
            message,
            backend.solver,
            torques,
        )


def solve_contact_forces(G, w_ext, mu, modes, slip_signs, f_min, f_max, eps_abs=1e-9):
    """One-off contact-force solve (see :class:`ContactForceQP`)."""
    n = len(mu)
    return ContactForceQP(n, eps_abs).solve(G, w_ext, mu, modes, slip_signs, f_min, f_max)


@dataclass(frozen=True)
class ForceClosure:
    """Force-closure quality of a set of frictional point contacts."""

    rank: int
    """Rank of the grasp matrix (``wrench_dimension`` needed)."""
    margin: float
    """Largest distance (N) that an internal force with mean normal force 1 N can keep
    from every friction-cone edge and from zero normal force; > 0 with full rank means
    force closure. Dimensionless in effect: N per N of mean squeeze."""
    wrench_dimension: int = 3
    """Rows of the grasp matrix: 3 in the plane (default), 6 in space."""

    @property
    def closed(self) -> bool:
        return self.rank == self.wrench_dimension and self.margin > 1e-9


def force_closure(G, mu) -> ForceClosure:
    """Force-closure margin by a linear programme (host only; about a millisecond).

    maximise d  s.t.  G f = 0,  (-mu_i f_n,i -+ f_t,i) / sqrt(1 + mu_i^2) >= d,
    -f_n,i >= d,  sum(-f_n) = n,  d <= 1.
    """
    G = np.asarray(G, np.float64)
    mu = np.asarray(mu, np.float64)
    n = mu.shape[0]
    rank = int(np.linalg.matrix_rank(G, tol=1e-9))
    # Variables x = (f_1t, f_1n, ..., f_nt, f_nn, d); minimise -d.
    cost = np.zeros(2 * n + 1)
    cost[-1] = -1.0
    A_ub, b_ub = [], []
    for i in range(n):
        scale = 1.0 / np.sqrt(1.0 + mu[i] ** 2)
        for sign in (1.0, -1.0):
            row = np.zeros(2 * n + 1)
            row[2 * i] = sign * scale  # d - (-mu f_n - sign f_t) * scale <= 0
            row[2 * i + 1] = mu[i] * scale
            row[-1] = 1.0
            A_ub.append(row)
            b_ub.append(0.0)
        row = np.zeros(2 * n + 1)
        row[2 * i + 1] = 1.0  # f_n + d <= 0
        row[-1] = 1.0
        A_ub.append(row)
        b_ub.append(0.0)
    A_eq = np.zeros((4, 2 * n + 1))
    A_eq[:3, : 2 * n] = G
    A_eq[3, 1 : 2 * n : 2] = -1.0
    b_eq = np.array([0.0, 0.0, 0.0, float(n)])
    bounds = [(None, None)] * (2 * n) + [(None, 1.0)]
    result = scipy.optimize.linprog(
        cost,
        A_ub=np.array(A_ub),
        b_ub=np.array(b_ub),
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs",
    )
    margin = float(result.x[-1]) if result.status == 0 else float("-inf")
    return ForceClosure(rank, margin)
