"""Dense quadratic-programme backends behind one small interface.

Every QP in reconfig has the form

    minimise    1/2 x^T H x + g^T x
    subject to  A x = b
                lower <= C x <= upper

where entries of ``lower`` / ``upper`` may be ``-inf`` / ``+inf`` (no bound) and a row
with ``lower == upper`` is an equality. A backend's :meth:`QPBackend.solve` returns the
solver's ``x``, or ``None`` when it found none (infeasible, or a failure without an
iterate). After each call ``status`` (``"solved"``, ``"infeasible"`` or ``"failed"``),
``detail`` (the solver's own words), ``solver`` (who produced ``x``) and
``last_iterate`` describe it. Never trust ``x`` blindly: callers re-check the answer
(``reconfig.forces.contact_forces.check_forces``), as PERFORMANCE.md asks.

Backends:

- :class:`ProxSuiteBackend`: ProxSuite's native dense QP object, created once per
  problem size and updated in place, with PERFORMANCE.md's settings.
- :class:`QpsolversBackend`: any solver ``qpsolvers`` has installed (``daqp``,
  ``piqp``, ``quadprog``, ...), by name. quadprog is GPL: a test oracle only.
- :class:`WithSecondOpinion`: a primary backend whose every non-"solved" verdict is
  decided again by a second one. :func:`make_backend` ``("proxsuite")`` is ProxSuite
  with DAQP as the second opinion, because ProxSuite's infeasibility test calls about
  1 in 150 feasible contact-force problems infeasible (PERFORMANCE.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import proxsuite
import qpsolvers

from reconfig.errors import ReconfigError

NATIVE_PROXSUITE = "proxsuite"
"""The backend name of ProxSuite's native dense solver (with a DAQP second opinion)."""

# Accuracy for qpsolvers backends whose defaults are looser than the 1e-8 N post-check.
# DAQP accepts an inactive constraint violated by up to primal_tol (1e-6 by default):
# near-parallel cutting planes (the exact cone's) then stall 1e-7 N outside the cone.
_DEFAULT_OPTIONS = {
    "daqp": {"primal_tol": 1e-12, "eq_reduction": 1},
    "piqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "polish": True, "max_iter": 100_000},
    "clarabel": {"tol_feas": 1e-10, "tol_gap_abs": 1e-10, "tol_gap_rel": 0.0},
}

_Output = proxsuite.proxqp.QPSolverOutput
_Guess = proxsuite.proxqp.InitialGuess


def backend_names() -> list[str]:
    """Every name :func:`make_backend` accepts here: ``"proxsuite"`` (native) and the
    qpsolvers backends installed in this environment."""
    return [NATIVE_PROXSUITE, *qpsolvers.available_solvers]


def _unknown_backend(name) -> ReconfigError:
    allowed = ", ".join(repr(n) for n in backend_names())
    return ReconfigError(f"unknown QP backend {name!r}; allowed: {allowed}")


def check_problem(H, g, A, b, C, lower, upper):
    """The QP's arrays as float64, with shapes checked (ReconfigError naming the first
    wrong one); ``A`` may have zero rows, and so may ``C``."""
    H, g, A, b, C, lower, upper = (np.asarray(x, np.float64) for x in (H, g, A, b, C, lower, upper))
    n = H.shape[0] if H.ndim == 2 else -1
    m_eq = A.shape[0] if A.ndim == 2 else -1
    m_in = C.shape[0] if C.ndim == 2 else -1
    for label, array, shape in (
        ("H", H, (n, n)),
        ("g", g, (n,)),
        ("A", A, (m_eq, n)),
        ("b", b, (m_eq,)),
        ("C", C, (m_in, n)),
        ("lower", lower, (m_in,)),
        ("upper", upper, (m_in,)),
    ):
        if array.shape != shape or -1 in shape:
            wanted = "a square (n, n) matrix" if label == "H" else str(shape)
            raise ReconfigError(f"QP: {label} has shape {array.shape}; expected {wanted}")
    if not lower.size:
        return H, g, A, b, C, lower, upper
    if not (lower <= upper).all():  # also catches NaN
        raise ReconfigError("QP: bounds must be numbers with lower <= upper")
    return H, g, A, b, C, lower, upper


class QPBackend(ABC):
    """A dense QP solver: ``solve`` returns ``x`` or ``None``; the attributes describe
    the last call (see the module docstring)."""

    name: str = "?"

    def __init__(self) -> None:
        self.status = "failed"
        self.detail = "not run"
        self.solver = self.name
        self.last_iterate: np.ndarray | None = None

    @abstractmethod
    def solve(self, H, g, A, b, C, lower, upper, warm: bool = False) -> np.ndarray | None:
        """Solve the QP; ``warm`` asks to start from the previous call's answer (a
        backend that cannot warm-start ignores it)."""

    def _report(self, status: str, detail: str, x: np.ndarray | None) -> np.ndarray | None:
        self.status, self.detail, self.solver = status, detail, self.name
        self.last_iterate = x
        return x if status != "infeasible" else None


class ProxSuiteBackend(QPBackend):
    """ProxSuite's dense QP, one object reused while the problem size stays the same.

    Settings of PERFORMANCE.md: ``eps_abs`` (default 1e-9), ``eps_rel = 0``,
    ``eps_primal_inf = eps_dual_inf = 1e-6``, no preconditioner. The first solve of a
    size runs ``init`` (ProxSuite's default equality-constrained initial guess); later
    ones ``update`` the object in place and start from the previous result when
    ``warm``, else from the same equality-constrained guess as a fresh object (cold).
    A new size replaces the object. Infeasible answers return ``None``; any other
    non-solved status (maximum iterations, ...) returns the last iterate with
    ``status == "failed"``.
    """

    name = NATIVE_PROXSUITE

    def __init__(self, eps_abs: float = 1e-9, max_iter: int = 10_000, eps_inf: float = 1e-6):
        if not (eps_abs > 0 and eps_inf > 0):
            raise ReconfigError(
                f"ProxSuite: eps_abs and eps_inf must be > 0, got {eps_abs}, {eps_inf}"
            )
        if int(max_iter) < 1:
            raise ReconfigError(f"ProxSuite: max_iter must be >= 1, got {max_iter}")
        super().__init__()
        self.eps_abs, self.max_iter, self.eps_inf = float(eps_abs), int(max_iter), float(eps_inf)
        self._qp = None
        self._dims: tuple[int, int, int] | None = None

    def _new_object(self, dims):
        qp = proxsuite.proxqp.dense.QP(*dims)
        s = qp.settings
        s.eps_abs = self.eps_abs
        s.eps_rel = 0.0
        s.eps_primal_inf = self.eps_inf
        s.eps_dual_inf = self.eps_inf
        s.max_iter = self.max_iter
        s.verbose = False
        return qp

    def solve(self, H, g, A, b, C, lower, upper, warm: bool = False):
        H, g, A, b, C, lower, upper = check_problem(H, g, A, b, C, lower, upper)
        dims = (H.shape[0], A.shape[0], C.shape[0])
        try:
            if dims != self._dims:
                self._qp, self._dims = self._new_object(dims), dims
                self._qp.init(H, g, A, b, C, lower, upper, compute_preconditioner=False)
            else:
                self._qp.settings.initial_guess = (
                    _Guess.WARM_START_WITH_PREVIOUS_RESULT
                    if warm
                    else _Guess.EQUALITY_CONSTRAINED_INITIAL_GUESS
                )
                self._qp.update(H, g, A, b, C, lower, upper, update_preconditioner=False)
            self._qp.solve()
        except Exception as error:  # ProxSuite raises plain RuntimeErrors
            self._dims = None  # start afresh next time
            return self._report("failed", f"ProxSuite raised: {error}", None)
        x = np.array(self._qp.results.x, np.float64)  # copy: ProxSuite reuses its buffer
        status = self._qp.results.info.status
        if status == _Output.PROXQP_SOLVED:
            return self._report("solved", status.name, x)
        if status in (_Output.PROXQP_PRIMAL_INFEASIBLE, _Output.PROXQP_DUAL_INFEASIBLE):
            return self._report("infeasible", status.name, x)
        return self._report("failed", status.name, x)


class QpsolversBackend(QPBackend):
    """Any solver installed for ``qpsolvers``, by name; no warm start.

    ``lower <= C x <= upper`` is split into ``G x <= h`` (finite bounds only, each side
    its own row) and equal bounds become equalities appended to ``A x = b``. Extra
    keyword ``options`` go to the solver; DAQP and the iterative ones (piqp, proxqp, osqp,
    clarabel) default to tolerances tight enough for the 1e-8 post-check. A solver that
    finds no solution is reported ``"infeasible"``; one that raises, ``"failed"``.
    """

    def __init__(self, name: str, **options):
        if not isinstance(name, str) or name not in qpsolvers.available_solvers:
            raise _unknown_backend(name)
        super().__init__()
        self.name = self.solver = name
        self.options = {**_DEFAULT_OPTIONS.get(name, {}), **options}

    def solve(self, H, g, A, b, C, lower, upper, warm: bool = False):
        H, g, A, b, C, lower, upper = check_problem(H, g, A, b, C, lower, upper)
        equal = lower == upper
        has_upper = np.isfinite(upper) & ~equal
        has_lower = np.isfinite(lower) & ~equal
        A_all = np.concatenate([A, C[equal]])
        b_all = np.concatenate([b, upper[equal]])
        G_in = np.concatenate([C[has_upper], -C[has_lower]])
        h_in = np.concatenate([upper[has_upper], -lower[has_lower]])
        problem = qpsolvers.Problem(
            H,
            g,
            G_in if G_in.shape[0] else None,
            h_in if G_in.shape[0] else None,
            A_all if A_all.shape[0] else None,
            b_all if A_all.shape[0] else None,
        )
        try:
            solution = qpsolvers.solve_problem(problem, solver=self.name, **self.options)
        except Exception as error:  # a backend failure is a failed solve, never a crash
            return self._report("failed", f"{self.name} raised: {error}", None)
        if not solution.found or solution.x is None:
            flag = (solution.extras or {}).get("exitflag", (solution.extras or {}).get("status"))
            detail = "no solution found" + (f" ({flag})" if flag is not None else "")
            return self._report("infeasible", detail, None)
        return self._report("solved", "solved", np.asarray(solution.x, np.float64))


class WithSecondOpinion(QPBackend):
    """``primary``, and whenever it does not report "solved", ``second`` decides.

    ``solver`` names who produced the answer, e.g. ``"daqp (proxsuite:
    PROXQP_PRIMAL_INFEASIBLE)"``; when both fail, ``detail`` quotes both.
    """

    def __init__(self, primary: QPBackend, second: QPBackend):
        super().__init__()
        self.primary, self.second = primary, second
        self.name = self.solver = primary.name

    def solve(self, H, g, A, b, C, lower, upper, warm: bool = False):
        x = self.primary.solve(H, g, A, b, C, lower, upper, warm)
        first = self.primary
        if first.status == "solved":
            return self._report("solved", first.detail, x)
        y = self.second.solve(H, g, A, b, C, lower, upper, warm)
        detail = f"{first.name}: {first.detail}; {self.second.name}: {self.second.detail}"
        result = self._report(self.second.status, detail, y)
        self.solver = f"{self.second.name} ({first.name}: {first.detail})"
        if y is None:
            self.last_iterate = first.last_iterate
        return result


def make_backend(
    backend: str | QPBackend, eps_abs: float = 1e-9, max_iter: int = 10_000
) -> QPBackend:
    """A backend from its name, or ``backend`` itself when it already is one.

    ``"proxsuite"``: :class:`ProxSuiteBackend` (``eps_abs``, ``max_iter``) with a DAQP
    second opinion; any other name: :class:`QpsolversBackend`. An unknown name raises
    :class:`ReconfigError` listing the allowed ones.
    """
    if isinstance(backend, QPBackend):
        return backend
    if backend == NATIVE_PROXSUITE:
        second = "daqp" if "daqp" in qpsolvers.available_solvers else None
        native = ProxSuiteBackend(eps_abs, max_iter)
        return WithSecondOpinion(native, QpsolversBackend(second)) if second else native
    if isinstance(backend, str) and backend in qpsolvers.available_solvers:
        return QpsolversBackend(backend)
    raise _unknown_backend(backend)
