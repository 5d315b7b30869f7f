"""Contact forces on the host: the force QP (ProxSuite) and the force-closure margin.

Planar contact forces are ``(f_t, f_n)`` per contact in the object's contact frame
(forces on the object, ``f_n <= 0`` pushes inward). The planar friction cone is already
linear, so the QP here is exact (MODEL.md §2, §4):

    minimise    1/2 |f|^2
    subject to  G f = -w_ext                                  (equilibrium)
                roll, fixed:  |f_t| <= -mu f_n                 (friction cone)
                slide:        f_t = -mu f_n * slip_sign        (on the cone, along the slip)
                f_min <= -f_n <= f_max                         (normal force bounds)

One :class:`ContactForceQP` per contact count keeps a ProxSuite dense QP object whose
structure never changes (a sliding contact's equality is an inequality row with equal
bounds), so a path of problems reuses it and warm-starts from the previous answer.
Whatever ProxSuite reports, the answer is re-checked (``equilibrium_residual``,
``friction_violation``) before it is called solved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import jax
import numpy as np
import proxsuite
import qpsolvers
import scipy.optimize

from kernels import planar_contact
from reconfig.errors import ReconfigError

EQUILIBRIUM_TOLERANCE = 1e-8  # N (and N m): accepted |G f + w_ext|
FRICTION_TOLERANCE = 1e-8  # N: accepted friction-law violation
ROWS_PER_CONTACT = 3


@dataclass(frozen=True)
class ForceSolution:
    """The result of a contact-force solve; ``status`` says whether to trust it."""

    status: str
    """"solved", "infeasible" (no admissible forces) or "failed" (solver trouble)."""
    forces: np.ndarray
    """(n, 2) ``(f_t, f_n)`` per contact, N; the solver's last iterate when not solved."""
    equilibrium_residual: float
    """|G f + w_ext|, N and N m."""
    friction_violation: float
    """Worst friction-law or normal-bound violation over the contacts, N."""
    solve_time_s: float
    message: str = ""
    solver: str = "proxsuite"
    """Which solver produced ``forces``."""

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
        sliding = modes[i] == planar_contact.SLIDE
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
    law = _FRICTION_VIOLATIONS(
        forces, np.asarray(mu, np.float64), np.asarray(modes), np.asarray(slip_signs, np.float64)
    )
    bounds = np.maximum(np.maximum(f_min + forces[:, 1], -forces[:, 1] - f_max), 0.0)
    return equilibrium, float(max(np.max(np.asarray(law)), np.max(bounds), 0.0))


_FRICTION_VIOLATIONS = jax.jit(jax.vmap(planar_contact.friction_violation))


class ContactForceQP:
    """A reusable ProxSuite dense QP for ``n`` planar contacts (settings of
    PERFORMANCE.md: tight ``eps_abs``, no preconditioner, warm start along a path)."""

    def __init__(self, n_contacts: int, eps_abs: float = 1e-9, max_iter: int = 10_000):
        self.n = n_contacts
        self.eps_abs = eps_abs
        self._qp = proxsuite.proxqp.dense.QP(2 * n_contacts, 3, ROWS_PER_CONTACT * n_contacts)
        s = self._qp.settings
        s.eps_abs = eps_abs
        s.eps_rel = 0.0
        s.eps_primal_inf = 1e-6
        s.eps_dual_inf = 1e-6
        s.max_iter = max_iter
        s.verbose = False
        self._initialised = False

    def solve(self, G, w_ext, mu, modes, slip_signs, f_min, f_max) -> ForceSolution:
        G = np.asarray(G, np.float64)
        w_ext = np.asarray(w_ext, np.float64)
        if G.shape != (3, 2 * self.n):
            raise ReconfigError(f"grasp matrix has shape {G.shape}; expected (3, {2 * self.n})")
        C, lower, upper = friction_rows(mu, modes, slip_signs, f_min, f_max)
        H = np.eye(2 * self.n)
        g = np.zeros(2 * self.n)
        # Torque rows are forces times a lever arm of centimetres: without a preconditioner
        # ProxSuite then declares feasible grasps infeasible. Divide the torque equation by
        # the largest lever arm so both equations are in newtons.
        lever = max(float(np.max(np.abs(G[2]))), 1e-6)
        scale = np.array([1.0, 1.0, 1.0 / lever])
        A, b = scale[:, None] * G, -scale * w_ext
        start = time.perf_counter()
        try:
            if not self._initialised:
                self._qp.init(H, g, A, b, C, lower, upper, compute_preconditioner=False)
                self._initialised = True
            else:
                self._qp.settings.initial_guess = (
                    proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                )
                self._qp.update(H, g, A, b, C, lower, upper, update_preconditioner=False)
            self._qp.solve()
        except Exception as error:  # ProxSuite raises plain RuntimeErrors
            raise ReconfigError(f"the contact-force QP could not be solved: {error}") from error
        x = np.array(self._qp.results.x, np.float64)  # copy: ProxSuite reuses its buffer
        status = self._qp.results.info.status
        solver = "proxsuite"
        if status != Output.PROXQP_SOLVED:
            # ProxSuite's infeasibility test (eps_primal_inf = 1e-6) calls about 1 in 150
            # feasible grasps infeasible, and tighter settings run to max_iter on truly
            # infeasible ones. An exact active-set solve (DAQP, ~15 us) decides instead.
            second = _solve_active_set(H, g, A, b, C, lower, upper)
            if second is not None:
                x, solver = second, "daqp (proxsuite: " + status.name + ")"
        elapsed = time.perf_counter() - start
        mu, modes, slip_signs = np.asarray(mu), np.asarray(modes), np.asarray(slip_signs)
        equilibrium, violation = check_forces(G, w_ext, x, mu, modes, slip_signs, f_min, f_max)
        ok = equilibrium <= EQUILIBRIUM_TOLERANCE and violation <= FRICTION_TOLERANCE
        if ok:
            verdict, message = "solved", ""
        elif status in (Output.PROXQP_SOLVED, *INFEASIBLE):
            verdict = "infeasible"
            message = (
                "no contact forces satisfy equilibrium and friction "
                f"(equilibrium residual {equilibrium:.2e}, friction violation {violation:.2e})"
            )
        else:
            verdict, message = "failed", f"ProxSuite stopped with status {status.name}"
        return ForceSolution(
            verdict, x.reshape(-1, 2), equilibrium, violation, elapsed, message, solver
        )


Output = proxsuite.proxqp.QPSolverOutput
INFEASIBLE = (Output.PROXQP_PRIMAL_INFEASIBLE, Output.PROXQP_DUAL_INFEASIBLE)


def _solve_active_set(H, g, A, b, C, lower, upper):
    """The same QP by DAQP through qpsolvers (``l <= C x <= u`` split into ``G x <= h``);
    None when DAQP finds it infeasible."""
    has_upper, has_lower = np.isfinite(upper), np.isfinite(lower)
    G_in = np.concatenate([C[has_upper], -C[has_lower]])
    h_in = np.concatenate([upper[has_upper], -lower[has_lower]])
    try:
        return qpsolvers.solve_qp(H, g, G_in, h_in, A, b, solver="daqp")
    except Exception as error:  # a backend failure is a failed solve, never a crash
        raise ReconfigError(f"the contact-force QP could not be solved by DAQP: {error}") from error


def solve_contact_forces(G, w_ext, mu, modes, slip_signs, f_min, f_max, eps_abs=1e-9):
    """One-off contact-force solve (see :class:`ContactForceQP`)."""
    n = len(mu)
    return ContactForceQP(n, eps_abs).solve(G, w_ext, mu, modes, slip_signs, f_min, f_max)


@dataclass(frozen=True)
class ForceClosure:
    """Force-closure quality of a set of frictional point contacts."""

    rank: int
    """Rank of the grasp matrix (3 needed)."""
    margin: float
    """Largest distance (N) that an internal force with mean normal force 1 N can keep
    from every friction-cone edge and from zero normal force; > 0 with full rank means
    force closure. Dimensionless in effect: N per N of mean squeeze."""

    @property
    def closed(self) -> bool:
        return self.rank == 3 and self.margin > 1e-9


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
