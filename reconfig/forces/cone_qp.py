"""The exact-cone contact-force QP of frictional point contacts in space (MODEL.md §4),
dimension-free host code (the round cone only arises in space; in the plane the cone is
linear and :mod:`reconfig.forces.contact_forces` solves it exactly):

    minimise 1/2 |f|^2  s.t.  G f = -w_ext,  f_min <= -f_z <= f_max,
                              sqrt(f_x^2 + f_y^2) <= -mu f_z  (rolling, fixed)
                              f_t = -mu f_z s_hat             (sliding)
                              optionally |tau_ij| <= tau_max,ij

:func:`solve_cone_qp` restores the round cone exactly by cutting planes and a
KKT-certified Newton polish; :class:`ConeSolution` is its answer. Backends: those of
:mod:`reconfig.forces.qp_backends`. Every answer is re-checked whatever the solver says:
equilibrium residual <= 1e-8, friction violation <= 1e-8 N, torque excess <= 1e-8 N m.

Frames and units: SI; ``G`` and ``w_ext`` as in MODEL.md §1 and §4 (the world frame's
axes, moments about the COM); contact forces in their contact frames, on the object.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from kernels.modes import FIXED, ROLL, SLIDE
from reconfig.errors import ReconfigError
from reconfig.forces.contact_forces import (
    EQUILIBRIUM_TOLERANCE,
    FRICTION_TOLERANCE,
    TORQUE_TOLERANCE,
)
from reconfig.forces.inputs import check_friction, check_normal_bounds, checked_array
from reconfig.forces.qp_backends import QPBackend, make_backend

__all__ = [
    "ACTIVE_MARGIN",
    "DROP_SLACK",
    "GUESS_ITERATIONS",
    "POLISH_RESIDUAL",
    "SLIP_UNIT_TOLERANCE",
    "ConeSolution",
    "solve_cone_qp",
]

DROP_SLACK = 1e-9
"""A cut with more slack than this (N per N of normal force, at least per 1 N) at the
current answer is dropped before the next round: the answer stays optimal without it,
and many near-parallel cuts would ruin the QP's conditioning."""
ACTIVE_MARGIN = 1e-7
"""N per N: a contact this close to its cone (or to a normal bound, or a joint to its
torque limit) counts as on it when the polish guesses the active set."""
POLISH_RESIDUAL = 1e-11
"""Largest accepted KKT residual of a polished answer (N, equilibrium scaled to N)."""
GUESS_ITERATIONS = 4
"""Passes of the polish's Newton loop (each tests the KKT residual, then steps) that a
guess may take (:func:`solve_cone_qp`'s ``guess``): from a neighbouring step's optimum
with the same active set it certifies after two or three steps; one that needs more has
another active set, and the cutting planes take over."""
SLIP_UNIT_TOLERANCE = 1e-9
"""Largest accepted ``| |s_hat| - 1 |`` of a sliding contact's slip direction."""


@dataclass(frozen=True)
class ConeSolution:
    """Contact forces of spatial point contacts within the exact friction cone."""

    status: str
    """"solved", "infeasible" (no forces in the cones balance the wrench) or
    "failed" (solver trouble, or not converged within ``max_rounds``)."""
    forces: np.ndarray
    """(n, 3) ``(f_x, f_y, f_z)`` per contact in its contact frame, N (NaN when no QP
    answered); the last round's answer when not solved."""
    rounds: int
    """QP solves done: 1 when the circumscribed pyramid's answer is already in the cone
    (or polishes to the exact optimum); 0 when the given guess polished to it."""
    cuts: int
    """Tangent planes added in all."""
    polished: bool
    """True when ``forces`` is the Newton-polished, KKT-certified exact optimum; False
    when it is a cutting-plane answer (within ``tol`` of the cones)."""
    cone_violation: float
    """Worst friction-law violation over the contacts, N: rolling or fixed contacts
    ``sqrt(f_x^2 + f_y^2) + mu f_z`` clipped at 0; sliding contacts
    ``|f_t + mu f_z s_hat|`` (off the cone boundary or off the slip direction)."""
    equilibrium_residual: float
    """|G f + w_ext|, N and N m."""
    bound_violation: float
    """Worst excess of ``-f_z`` outside ``[f_min, f_max]``, N."""
    solve_time_s: float
    reason: str = ""
    """"" when solved; else why not."""
    solver: str = ""
    torque_violation: float = 0.0
    """Worst excess of a joint torque over its limit, N m (0 without torque limits)."""
    margin: float = 0.0
    """The common friction margin ``s`` of the holding contacts' shrunken cones these
    forces were solved in (:mod:`reconfig.forces.holding_margin`); 0 without one."""

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def _cone_excess(forces: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """(n,) ``|f_t| + mu f_z`` per contact, N (> 0 outside the exact cone)."""
    return np.hypot(forces[:, 0], forces[:, 1]) + mu * forces[:, 2]


def _friction_violation(forces, mu, sliding, slips, only_sliding=False) -> float:
    """Worst friction-law violation, N (see :attr:`ConeSolution.cone_violation`); with
    ``only_sliding``, of the sliding contacts' law alone."""
    inside = ~sliding & (not only_sliding)
    excess = np.where(inside, np.maximum(_cone_excess(forces, mu), 0.0), 0.0)
    off_slip = forces[:, :2] + (mu * forces[:, 2])[:, None] * slips
    law = np.where(sliding, np.linalg.norm(off_slip, axis=1), excess)
    return float(np.max(law, initial=0.0))


def _cone_rows(mu, f_min, f_max, cuts, rolling=None):
    """``l <= C f <= u`` for the circumscribed pyramid ``|f_x|, |f_y| <= -mu f_z`` (only
    at the contacts where ``rolling``, default all), the normal bounds and the tangent
    planes ``d . (f_x, f_y) + mu f_z <= 0`` in ``cuts``."""
    n = mu.shape[0]
    rolling = np.ones(n, bool) if rolling is None else rolling
    rows, lower, upper = [], [], []

    def row(i, coefficients, lo, hi):
        r = np.zeros(3 * n)
        r[3 * i : 3 * i + 3] = coefficients
        rows.append(r)
        lower.append(lo)
        upper.append(hi)

    for i in range(n):
        if rolling[i]:
            for sx, sy in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)):
                row(i, (sx, sy, mu[i]), -np.inf, 0.0)
        row(i, (0.0, 0.0, 1.0), -f_max, -f_min)
    for i, d in cuts:
        row(i, (d[0], d[1], mu[i]), -np.inf, 0.0)
    return np.array(rows), np.array(lower), np.array(upper)


def _sliding_rows(mu, sliding, slips):
    """(2 s, 3n) equality rows ``f_t + mu f_z s_hat = 0`` of the sliding contacts, N."""
    n = mu.shape[0]
    rows = []
    for i in np.flatnonzero(sliding):
        for axis in (0, 1):
            r = np.zeros(3 * n)
            r[3 * i + axis] = 1.0
            r[3 * i + 2] = mu[i] * slips[i, axis]
            rows.append(r)
    return np.array(rows).reshape(-1, 3 * n)


def _torque_rows(torque_maps, max_torque):
    """``R f <= h``: ``+-tau_m <= max_torque[m]`` for every finite limit (``tau_m = sum_i
    torque_maps[i, m] . f_i``), each row divided by its largest coefficient (m) so it
    reads in newtons."""
    n = torque_maps.shape[0]
    rows, limits = [], []
    for m in np.flatnonzero(np.isfinite(max_torque)):
        r = torque_maps[:, m, :].reshape(3 * n)
        scale = np.max(np.abs(r))
        scale = scale if scale > 1e-12 else 1.0
        rows += [r / scale, -r / scale]
        limits += [max_torque[m] / scale] * 2
    return np.array(rows).reshape(-1, 3 * n), np.array(limits)


def _torque_excess(forces, torque_maps, max_torque) -> float:
    """Worst ``|tau_m| - max_torque[m]``, clipped at 0, N m."""
    if torque_maps is None:
        return 0.0
    tau = np.einsum("imk,ik->m", torque_maps, forces)
    return float(max(np.max(np.abs(tau) - max_torque, initial=0.0), 0.0))


def joint_torque_form(torque_maps, max_torque) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent torque maps (n, L, 3) and limits (n, L), agent ``i``'s joints loaded by
    its own force alone, as the joint form (n, n L, 3) and (n L,) whose joint ``m``
    takes ``sum_i maps[i, m] . f_i``."""
    n, L = max_torque.shape
    joint = np.zeros((n, n * L, 3))
    for i in range(n):
        joint[i, i * L : (i + 1) * L] = torque_maps[i]
    return joint, max_torque.reshape(-1)


def _polish(forces, A, b, mu, f_min, f_max, tol, iterations=20, rolling=None, linear=None):
    """The exact-cone optimum near a cutting-plane answer, or None.

    A cutting-plane answer sits on a corner of two cuts, so its tangential direction
    is only known to the angle between them: its forces are within about
    ``sqrt(2 |f| tol)`` of the optimum (1e-4 N for tol 1e-9 and 5 N), although within
    ``tol`` of the cones. Taking the contacts on their cones (only those where
    ``rolling``, default all), the normal bounds and the linear rows ``R f <= h`` of
    ``linear = (R, h)`` (joint torques, in N) that the answer touches as the active
    set, Newton's method on the KKT equations

        f + A^T lam + sum nu_i grad c_i + sum beta_j grad g_j = 0,  A f = b,
        c_i(f) = |f_t,i| + mu_i f_z,i = 0,  g_j(f) = 0 (active linear rows)

    converges in a few steps. The result is returned only with a KKT certificate
    (residual, every cone within ``tol``, bounds and linear rows, multipliers ``nu,
    beta >= 0``), which makes it the global optimum of the convex problem; a wrong
    active-set guess fails the certificate and the caller keeps cutting.
    """
    n = mu.shape[0]
    rolling = np.ones(n, bool) if rolling is None else rolling
    R, h_lin = linear if linear is not None else (np.zeros((0, 3 * n)), np.zeros(0))
    scale = max(1.0, float(np.max(np.abs(forces))))
    margin = ACTIVE_MARGIN * scale
    cone_active = np.flatnonzero((_cone_excess(forces, mu) >= -margin) & rolling)
    if np.any(np.hypot(forces[cone_active, 0], forces[cone_active, 1]) <= margin):
        return None  # the apex: the cone is not smooth there
    # Linear inequalities r . f <= c: normal bounds f_z <= -f_min and -f_z <= f_max,
    # then the given rows.
    bound_rows = np.zeros((2 * n, 3 * n))
    bound_rows[2 * np.arange(n), 3 * np.arange(n) + 2] = 1.0
    bound_rows[2 * np.arange(n) + 1, 3 * np.arange(n) + 2] = -1.0
    lin_rows = np.concatenate([bound_rows, R])
    lin_limits = np.concatenate([np.tile([-f_min, f_max], n), h_lin])
    f = forces.reshape(-1).copy()
    active = np.flatnonzero(lin_rows @ f >= lin_limits - margin)
    B, c = lin_rows[active], lin_limits[active]
    m_eq, m_cone = A.shape[0], cone_active.size
    m = m_eq + m_cone + active.size
    N = 3 * n
    if m > N:
        return None  # degenerate: more active constraints than unknowns
    # The KKT matrix [[W, J^T], [J, 0]]: its equality and active linear rows are fixed;
    # the cone rows and the cone curvature blocks of W change with f.
    K = np.zeros((N + m, N + m))
    K[N : N + m_eq, :N] = A
    K[N + m_eq + m_cone :, :N] = B
    cone_rows = N + m_eq + np.arange(m_cone)
    block = 3 * cone_active[:, None] + np.arange(2)  # (m_cone, 2): f_x, f_y columns

    def update(f):
        """The constraint values at ``f``; fills K's cone rows, returns the 2x2
        curvature blocks ``(I - d d^T) / |f_t|`` of the active cones."""
        F = f.reshape(n, 3)
        t = F[cone_active, :2]
        norm = np.hypot(t[:, 0], t[:, 1])
        d = t / norm[:, None]
        K[cone_rows, :N] = 0.0
        K[cone_rows[:, None], block] = d
        K[cone_rows, 3 * cone_active + 2] = mu[cone_active]
        h = np.concatenate([A @ f - b, norm + mu[cone_active] * F[cone_active, 2], B @ f - c])
        curvature = (np.eye(2)[None] - d[:, :, None] * d[:, None, :]) / norm[:, None, None]
        return h, curvature

    identity = np.eye(N)
    try:
        h, curvature = update(f)
        J = K[N:, :N]
        # The multipliers that best explain f's stationarity: J J^T y = -J f.
        y = np.linalg.solve(J @ J.T, -(J @ f))
        for _ in range(iterations):
            residual = np.concatenate([f + J.T @ y, h])
            if np.abs(residual).max() <= POLISH_RESIDUAL * scale:
                break
            K[:N, :N] = identity
            cone_y = y[m_eq : m_eq + m_cone, None, None]
            K[block[:, :, None], block[:, None, :]] += cone_y * curvature
            K[:N, N:] = J.T
            step = np.linalg.solve(K, -residual)
            f, y = f + step[:N], y + step[N:]
            h, curvature = update(f)
        else:
            return None
    except np.linalg.LinAlgError:
        return None
    F = f.reshape(n, 3)
    duals_ok = np.all(y[m_eq:] >= -POLISH_RESIDUAL * scale)
    inside = np.all(np.where(rolling, _cone_excess(F, mu), 0.0) <= tol)
    within_rows = np.all(lin_rows @ f <= lin_limits + tol)
    return F if duals_ok and inside and within_rows else None


def _check_modes(modes, slips, n):
    """``(modes (n,) int, slips (n, 2), sliding (n,) bool)``; default: all rolling."""
    if modes is None:
        modes = np.full(n, ROLL)
    modes = checked_array(modes, "modes", (n,))
    allowed = (FIXED, ROLL, SLIDE)
    if not np.all(np.isin(modes, allowed)):
        raise ReconfigError(f"modes must hold FIXED, ROLL or SLIDE {allowed}, got {modes}")
    modes = modes.astype(np.int64)
    sliding = modes == SLIDE
    slips = np.zeros((n, 2)) if slips is None else checked_array(slips, "slips", (n, 2))
    lengths = np.linalg.norm(slips[sliding], axis=1)
    if np.any(np.abs(lengths - 1.0) > SLIP_UNIT_TOLERANCE):
        raise ReconfigError(
            "slips must be unit 2-vectors (contact-frame x, y) at every sliding contact, "
            f"got lengths {lengths.tolist()}"
        )
    return modes, slips, sliding


def _check_torques(torque_maps, max_torque, n):
    """``(torque_maps (n, M, 3), max_torque (M,))`` in the joint form (joint ``m`` takes
    ``sum_i torque_maps[i, m] . f_i``; per-agent maps (n, L, 3) with limits (n, L) are
    turned into it), or ``(None, None)``."""
    if (torque_maps is None) != (max_torque is None):
        raise ReconfigError("give both torque_maps and max_torque, or neither")
    if torque_maps is None:
        return None, None
    max_torque = np.asarray(max_torque, np.float64)
    if max_torque.ndim == 2:
        max_torque = checked_array(max_torque, "max_torque", (n, -1), finite=False)
    else:
        max_torque = checked_array(max_torque, "max_torque", (-1,), finite=False)
    if np.any(np.isnan(max_torque)) or np.any(max_torque <= 0):
        raise ReconfigError(
            f"max_torque must be > 0 N m (inf for an unlimited joint), got {max_torque.tolist()}"
        )
    if max_torque.ndim == 2:
        torque_maps = checked_array(torque_maps, "torque_maps", (n, max_torque.shape[1], 3))
        return joint_torque_form(torque_maps, max_torque)
    torque_maps = checked_array(torque_maps, "torque_maps", (n, max_torque.shape[0], 3))
    return torque_maps, max_torque


def solve_cone_qp(
    G,
    w_ext,
    mu,
    f_min: float,
    f_max: float,
    backend: str | QPBackend = "daqp",
    tol: float = 1e-9,
    max_rounds: int = 20,
    polish: bool = True,
    modes=None,
    slips=None,
    torque_maps=None,
    max_torque=None,
    guess=None,
) -> ConeSolution:
    """Minimum-norm forces of spatial point contacts within the EXACT friction cone.

    ``G`` (6, 3n) maps stacked contact forces ``(f_x, f_y, f_z)`` (each in its contact
    frame, z the object's outward normal, forces on the object) to the wrench about the
    COM; ``w_ext`` (6,), N and N m; ``mu`` (n,); ``f_min``, ``f_max``, N. Solves

        minimise 1/2 |f|^2  s.t.  G f = -w_ext,  f_min <= -f_z <= f_max,
                                  sqrt(f_x^2 + f_y^2) <= -mu f_z   (rolling, fixed)
                                  f_t = -mu f_z s_hat              (sliding)
                                  |tau_m| <= max_torque[m]         (optional)

    ``modes`` (n,) of FIXED, ROLL, SLIDE (:mod:`kernels.planar.contact`; default all
    ROLL) with ``slips`` (n, 2) the agent's unit slip direction relative to the object
    at each sliding contact (contact-frame x, y; ignored elsewhere): a sliding contact's
    two linear equalities put its force on the cone along the slip (MODEL.md §2.4).
    ``torque_maps`` (n, L, 3), N m per N, with ``max_torque`` (n, L), N m (> 0, ``inf``
    = unlimited), give both or neither: agent i's joint torques are ``torque_maps[i] @
    f_i``. Or, for joints that several contacts load (fingertips sharing a robot's
    joints), the joint form ``torque_maps`` (n, J, 3) with ``max_torque`` (J,): joint
    ``m``'s torque is ``sum_i torque_maps[i, m] @ f_i``. Each limit row is divided by its
    largest coefficient (m) so it reads in N.

    Cutting planes (MODEL.md §4): first with the circumscribed 4-face pyramid
    ``|f_x|, |f_y| <= -mu f_z`` (it contains the cone), then, at every rolling or fixed
    contact whose answer lies more than ``tol`` (N) outside the true cone, adding the
    cone's tangent plane ``d . (f_x, f_y) <= -mu f_z`` along the answer's tangential
    direction ``d`` and solving again, until every contact is within ``tol`` of its
    cone or ``max_rounds`` QPs have been solved. Each cut removes only forces outside
    the true cone, so an infeasible round proves the exact problem infeasible. Cuts the
    answer no longer touches are dropped (:data:`DROP_SLACK`).

    With ``polish`` (default), every round's answer is also handed to :func:`_polish`:
    a cutting-plane answer's forces are only within about ``sqrt(2 |f| tol)`` of the
    optimum, and Newton's method on the KKT equations of the active set it reveals
    gives the exact optimum, accepted only with a KKT certificate. It usually
    succeeds within 2-4 rounds instead of the 10-17 that pure cuts need for tol 1e-9.
    ``polished`` says which kind of answer came back. A ``guess`` (n, 3), N (a
    neighbouring problem's answer: the previous step's along a segment) is polished
    first, before any QP, for at most :data:`GUESS_ITERATIONS` Newton steps; when it
    certifies, that is the optimum (``rounds`` 0), else the cutting planes start.

    ``backend`` defaults to DAQP (exact active set, with the tight ``primal_tol`` of
    :mod:`reconfig.forces.qp_backends`): near-parallel cuts make the QPs ill-conditioned, and
    ProxSuite's ``eps_abs = 1e-9`` cannot certify a 1e-9 N cone tolerance without the
    polish. Every answer is re-checked: equilibrium residual <= 1e-8, normal bounds and
    the sliding law within 1e-8 N, torques within 1e-8 N m. The torque equation is
    divided by the largest lever arm in ``G`` (m) before solving (see
    :func:`reconfig.forces.contact_forces.force_qp`); the residual is checked unscaled.

    In the plane the cone ``|f_t| <= -mu f_n`` is already linear and exact: use
    :func:`reconfig.planar.forces.refine_segment_forces` (or
    :class:`reconfig.forces.contact_forces.ContactForceQP`), which needs no cuts.
    """
    mu = check_friction(mu)
    n = mu.shape[0]
    G = checked_array(G, "G", (6, 3 * n))
    w_ext = checked_array(w_ext, "w_ext", (6,))
    f_min, f_max = check_normal_bounds(f_min, f_max)
    if not (np.isfinite(tol) and tol > 0):
        raise ReconfigError(f"tol must be a finite number > 0 N, got {tol}")
    if int(max_rounds) < 1:
        raise ReconfigError(f"max_rounds must be >= 1, got {max_rounds}")
    modes, slips, sliding = _check_modes(modes, slips, n)
    rolling = ~sliding
    torque_maps, max_torque = _check_torques(torque_maps, max_torque, n)
    qp = make_backend(backend)

    lever = max(float(np.max(np.abs(G[3:]))), 1e-6)
    scale = np.concatenate([np.ones(3), np.full(3, 1.0 / lever)])
    H, g = np.eye(3 * n), np.zeros(3 * n)
    slide_rows = _sliding_rows(mu, sliding, slips)
    A = np.concatenate([scale[:, None] * G, slide_rows])
    b = np.concatenate([-scale * w_ext, np.zeros(slide_rows.shape[0])])
    if torque_maps is None:
        linear = None
    else:
        linear = _torque_rows(torque_maps, max_torque)
    cuts: list[tuple[int, np.ndarray]] = []
    added = 0
    forces = np.full((n, 3), np.nan)
    start = time.perf_counter()

    def result(status, rounds, reason="", polished=False):
        if np.all(np.isfinite(forces)):
            excess = _friction_violation(forces, mu, sliding, slips)
            residual = float(np.linalg.norm(G @ forces.reshape(-1) + w_ext))
            bounds = np.maximum(f_min + forces[:, 2], -forces[:, 2] - f_max)
            bound = float(max(np.max(bounds), 0.0))
            torque = _torque_excess(forces, torque_maps, max_torque)
            slide_law = _friction_violation(forces, mu, sliding, slips, only_sliding=True)
        else:
            excess = residual = bound = torque = slide_law = float("inf")
        if status == "solved" and (
            residual > EQUILIBRIUM_TOLERANCE
            or bound > FRICTION_TOLERANCE
            or slide_law > FRICTION_TOLERANCE
            or torque > TORQUE_TOLERANCE
        ):
            status = "failed"
            reason = (
                f"the answer fails the re-check ({qp.solver}): equilibrium residual "
                f"{residual:.2e}, normal-bound violation {bound:.2e} N, friction-law "
                f"violation {excess:.2e} N, torque excess {torque:.2e} N m"
            )
        elapsed = time.perf_counter() - start
        return ConeSolution(
            status=status,
            forces=forces,
            rounds=rounds,
            cuts=added,
            polished=polished,
            cone_violation=excess,
            equilibrium_residual=residual,
            bound_violation=bound,
            solve_time_s=elapsed,
            reason=reason,
            solver=qp.solver,
            torque_violation=torque,
        )

    if polish and guess is not None:
        guess = checked_array(guess, "guess", (n, 3))
        exact = _polish(
            guess, A, b, mu, f_min, f_max, tol, GUESS_ITERATIONS, rolling=rolling, linear=linear
        )
        if exact is not None:
            forces = exact
            return result("solved", 0, polished=True)
    for rounds in range(1, int(max_rounds) + 1):
        C, lower, upper = _cone_rows(mu, f_min, f_max, cuts, rolling)
        if linear is not None:
            C = np.concatenate([C, linear[0]])
            lower = np.concatenate([lower, np.full(linear[1].shape, -np.inf)])
            upper = np.concatenate([upper, linear[1]])
        x = qp.solve(H, g, A, b, C, lower, upper, warm=False)
        if x is None:
            if qp.status == "infeasible":
                laws = "friction cones" if linear is None else "friction cones and torque limits"
                reason = (
                    f"no contact forces within the {laws} balance the wrench "
                    f"({qp.solver}: infeasible after {added} cut(s), round {rounds})"
                )
                return result("infeasible", rounds, reason)
            return result("failed", rounds, f"{qp.solver} failed: {qp.detail}")
        forces = x.reshape(n, 3).copy()
        if polish:
            exact = _polish(forces, A, b, mu, f_min, f_max, tol, rolling=rolling, linear=linear)
            if exact is not None:
                forces = exact
                return result("solved", rounds, polished=True)
        excess = np.where(rolling, _cone_excess(forces, mu), -np.inf)
        outside = np.flatnonzero(excess > tol)
        if outside.size == 0:
            return result("solved", rounds)
        kept = []
        for i, d in cuts:
            slack = -(d @ forces[i, :2] + mu[i] * forces[i, 2])
            if slack <= DROP_SLACK * max(1.0, -forces[i, 2]):
                kept.append((i, d))
        cuts = kept
        for i in outside:
            tangential = forces[i, :2]
            cuts.append((int(i), tangential / np.linalg.norm(tangential)))
            added += 1
    excess = np.where(rolling, _cone_excess(forces, mu), -np.inf)
    worst = int(np.argmax(excess))
    reason = (
        f"not converged after {max_rounds} rounds ({added} cuts): contact {worst} is "
        f"{excess[worst]:.2e} N outside its friction cone (tol {tol:g} N)"
    )
    return result("failed", int(max_rounds), reason)
