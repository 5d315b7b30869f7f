"""Host-side force refinement: the planned motion's contact forces, exactly (MODEL.md §4).

The annealer only checks that forces exist (an NNLS residual over pyramid generators).
Once a motion is chosen, every step of its segment gets its contact forces from a QP:

    minimise 1/2 |f|^2  s.t.  G f = -w_ext, the friction law of each contact's mode,
                              f_min <= -f_n <= f_max, optionally |tau_ij| <= tau_max,ij

(:func:`refine_segment_forces`, planar; the QP is :func:`reconfig.forces.force_qp`). In
the plane the friction cone ``|f_t| <= -mu f_n`` is already linear, so this QP is the
exact-cone problem, with no linearisation. In space the cone is round;
:func:`solve_cone_qp` restores it exactly by cutting planes.

Joint torques: :func:`torque_maps_from` gives, per step and contact, the (L, 2) matrix
from the contact force on the object ``(f_t, f_n)`` to the agent's joint torques.

Backends (:mod:`reconfig.qp_backends`, re-exported here): ``"proxsuite"`` (native
ProxSuite, DAQP second opinion), or any installed qpsolvers backend by name.
Every answer is re-checked whatever the solver says: equilibrium residual <= 1e-8,
friction violation <= 1e-8 N, torque excess <= 1e-8 N m.

Frames and units: SI; ``G`` and ``w_ext`` as in MODEL.md §1 and §4 (the world frame's
axes, moments about the COM); contact forces in their contact frames, on the object.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels import planar_arm, planar_contact
from kernels.se2 import perp
from reconfig.errors import ReconfigError
from reconfig.forces import (
    EQUILIBRIUM_TOLERANCE,
    FRICTION_TOLERANCE,
    ContactForceQP,
    ForceSolution,
)
from reconfig.qp_backends import (
    NATIVE_PROXSUITE,
    ProxSuiteBackend,
    QPBackend,
    QpsolversBackend,
    WithSecondOpinion,
    backend_names,
    make_backend,
)

__all__ = [
    "ConeSolution",
    "ProxSuiteBackend",
    "QPBackend",
    "QpsolversBackend",
    "SegmentForces",
    "WithSecondOpinion",
    "backend_names",
    "make_backend",
    "refine_segment_forces",
    "solve_cone_qp",
    "torque_maps_from",
]

# ------------------------------------------------------------------ input checks


def _array(value, name: str, shape: tuple, finite: bool = True) -> np.ndarray:
    """``value`` as float64 of exactly ``shape`` (``-1`` = any length), else a clear error."""
    array = np.asarray(value, np.float64)
    if array.ndim != len(shape) or any(
        s not in (-1, a) for s, a in zip(shape, array.shape, strict=True)
    ):
        wanted = "(" + ", ".join("any" if s == -1 else str(s) for s in shape) + ")"
        raise ReconfigError(f"{name} has shape {array.shape}; expected {wanted}")
    if finite and not np.all(np.isfinite(array)):
        raise ReconfigError(f"{name} must be finite")
    return array


def _check_normal_bounds(f_min, f_max) -> tuple[float, float]:
    f_min, f_max = float(f_min), float(f_max)
    if not (np.isfinite(f_min) and f_min >= 0.0):
        raise ReconfigError(f"f_min must be a finite number >= 0 N, got {f_min}")
    if not f_max > f_min:
        raise ReconfigError(f"f_max must be > f_min ({f_min} N), got {f_max}")
    return f_min, f_max


def _check_friction(mu) -> np.ndarray:
    mu = _array(mu, "mu", (-1,))
    if np.any(mu < 0):
        raise ReconfigError(f"mu must be >= 0 at every contact, got {mu}")
    return mu


# ------------------------------------------------------------------ joint torques


def _contact_torque_map(arm: planar_arm.PlanarArm, q, point, normal):
    """(L, 2): ``(f_t, f_n)`` on the object at ``point`` -> actuator torques."""
    J = planar_arm.jacobian(arm, q)  # (3, L): the fingertip centre's x, y and phi rows
    centre = planar_arm.tip_pose(arm, q)[:2]
    # The contact point as a material point of the last link: v = v_centre + omega perp(r).
    J_point = J[:2] + perp(point - centre)[:, None] * J[2][None, :]
    frame = jnp.stack([perp(normal), normal], axis=1)  # columns t, n (world)
    return J_point.T @ frame


_TORQUE_MAPS = jax.jit(jax.vmap(_contact_torque_map, in_axes=(None, 0, 0, 0)))


def torque_maps_from(arms, q_steps, contact_points, normals) -> np.ndarray:
    """(K+1, n, L, 2) maps from each contact's force on the object to its agent's
    joint torques, N m per N.

    ``arms``: n :class:`kernels.planar_arm.PlanarArm` (a sequence, or one stacked
    along a leading agent axis), one link count ``L``; ``q_steps`` (K+1, n, L) joint
    angles, rad; ``contact_points`` (K+1, n, 2) world contact points, m, and
    ``normals`` (K+1, n, 2) the object's outward unit normals there (world); the
    contact frame's tangent is ``t = J n`` (MODEL.md §3.1).

    Derivation. Agent ``i`` pushes on the object with ``f = f_t t + f_n n`` (world) at
    the contact point ``c``; the object pushes back on the fingertip with ``-f`` at
    ``c``. ``c`` is taken as a material point of the last link (the force acts at the
    contact, not at the fingertip centre ``p``: a tangential force has a moment
    ``r f_t`` about ``p``), so its velocity Jacobian is ``J_c = J_xy + perp(c - p)
    J_phi``, with ``J_xy`` and ``J_phi`` the position and orientation rows of
    :func:`kernels.planar_arm.jacobian` and ``perp`` the rotation by +90 degrees. By
    virtual work the reaction loads the joints with ``J_c^T (-f)``, and quasi-static
    balance of the (massless, MODEL.md §9) arm needs actuator torques ``tau`` with
    ``tau + J_c^T (-f) = 0``, so

        tau_i = J_c^T [t n] (f_t, f_n) = torque_map[k, i] @ (f_t, f_n),

    the convention of :func:`kernels.planar_arm.joint_torques` for a force on the
    object (positive ``tau_j`` turns joint ``j`` counter-clockwise). The load torque
    ``J_c^T (-f)`` is its negative; a symmetric limit ``|tau_j| <= tau_max`` bounds both.
    """
    if isinstance(arms, planar_arm.PlanarArm) and np.ndim(arms.links) == 2:
        count = np.shape(arms.links)[0]
        arms = [jax.tree_util.tree_map(lambda x, i=i: x[i], arms) for i in range(count)]
    arms = list(arms)
    n = len(arms)
    links = {int(np.shape(a.links)[0]) for a in arms}
    if len(links) != 1:
        raise ReconfigError(f"arms have different link counts {sorted(links)}; need one")
    L = links.pop()
    q_steps = _array(q_steps, "q_steps", (-1, n, L))
    steps = q_steps.shape[0]
    contact_points = _array(contact_points, "contact_points", (steps, n, 2))
    normals = _array(normals, "normals", (steps, n, 2))
    if not np.allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-9):
        raise ReconfigError("normals must be unit vectors")
    maps = np.empty((steps, n, L, 2))
    for i, arm in enumerate(arms):
        arm64 = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), arm)
        maps[:, i] = np.asarray(
            _TORQUE_MAPS(arm64, q_steps[:, i], contact_points[:, i], normals[:, i])
        )
    return maps


# ------------------------------------------------------------------ planar segment


@dataclass(frozen=True)
class SegmentForces:
    """Refined contact forces at every step of a segment."""

    status: str
    """"solved" when every step is; else the status of the first step that is not
    ("infeasible" or "failed", see :class:`reconfig.forces.ForceSolution`)."""
    reason: str
    """"" when solved; else which step failed first and why."""
    steps: tuple[ForceSolution, ...]
    """One solution per step (every step is solved, even after a failure)."""
    first_failure: int | None
    """Index of the first step that is not solved (None when all are)."""

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def forces(self) -> np.ndarray:
        """(K+1, n, 2) ``(f_t, f_n)`` per step and contact, N (object contact frames)."""
        return np.stack([s.forces for s in self.steps])

    @property
    def statuses(self) -> tuple[str, ...]:
        return tuple(s.status for s in self.steps)

    @property
    def equilibrium_residuals(self) -> np.ndarray:
        """(K+1,) |G f + w_ext| per step, N (and N m)."""
        return np.array([s.equilibrium_residual for s in self.steps])

    @property
    def friction_violations(self) -> np.ndarray:
        """(K+1,) worst friction-law or normal-bound violation per step, N."""
        return np.array([s.friction_violation for s in self.steps])

    @property
    def torque_violations(self) -> np.ndarray:
        """(K+1,) worst joint-torque excess per step, N m (0 without limits)."""
        return np.array([s.torque_violation for s in self.steps])

    @property
    def solve_times_s(self) -> np.ndarray:
        """(K+1,) wall time of each step's solve, s."""
        return np.array([s.solve_time_s for s in self.steps])

    @property
    def solvers(self) -> tuple[str, ...]:
        """Which solver produced each step's forces."""
        return tuple(s.solver for s in self.steps)


def refine_segment_forces(
    G_steps,
    w_ext_steps,
    mu,
    modes_steps,
    slip_steps,
    f_min: float,
    f_max: float,
    backend: str | QPBackend = NATIVE_PROXSUITE,
    torque_limits=None,
    torque_maps=None,
) -> SegmentForces:
    """The minimum-norm contact forces at every step of a planar segment.

    ``G_steps`` (K+1, 3, 2n) grasp matrices; ``w_ext_steps`` (K+1, 3) external
    wrenches, N and N m about the COM (world axes); ``mu`` (n,); ``modes_steps``
    (K+1, n) of FIXED, ROLL, SLIDE (:mod:`kernels.planar_contact`); ``slip_steps``
    (K+1, n) the slip sign of each sliding contact (+-1; ignored otherwise);
    ``f_min``, ``f_max`` normal-force bounds, N. ``torque_limits`` (n, L), N m, > 0
    (``inf`` = that joint unlimited) with ``torque_maps`` (K+1, n, L, 2) from
    :func:`torque_maps_from` add ``|tau_ij| <= torque_limits[i, j]``; give both or
    neither. ``backend``: a name (:func:`backend_names`) or a
    :class:`~reconfig.qp_backends.QPBackend`.

    One QP object is reused along the segment and warm-started from the previous
    step. Every step is solved and re-checked; ``status`` and ``reason`` name the first
    step that is not solved. All inputs are checked before any solve.
    """
    mu = _check_friction(mu)
    n = mu.shape[0]
    qp = ContactForceQP(n, backend=backend)  # an unknown backend fails here, first
    G_steps = _array(G_steps, "G_steps", (-1, 3, 2 * n))
    steps = G_steps.shape[0]
    if steps < 1:
        raise ReconfigError("G_steps has no steps; expected (K+1, 3, 2n) with K+1 >= 1")
    w_ext_steps = _array(w_ext_steps, "w_ext_steps", (steps, 3))
    modes_steps = _array(modes_steps, "modes_steps", (steps, n))
    modes = (planar_contact.FIXED, planar_contact.ROLL, planar_contact.SLIDE)
    if not np.all(np.isin(modes_steps, modes)):
        raise ReconfigError(f"modes_steps must hold FIXED, ROLL or SLIDE {modes}")
    modes_steps = modes_steps.astype(np.int64)
    slip_steps = _array(slip_steps, "slip_steps", (steps, n))
    sliding = modes_steps == planar_contact.SLIDE
    if not np.all(np.isin(slip_steps[sliding], (-1.0, 1.0))):
        raise ReconfigError("slip_steps must be +1 or -1 at every sliding contact")
    f_min, f_max = _check_normal_bounds(f_min, f_max)
    if (torque_limits is None) != (torque_maps is None):
        raise ReconfigError("give both torque_limits and torque_maps, or neither")
    if torque_limits is not None:
        torque_limits = _array(torque_limits, "torque_limits", (n, -1), finite=False)
        if np.any(np.isnan(torque_limits)) or np.any(torque_limits <= 0):
            raise ReconfigError(
                "torque_limits must be > 0 N m (inf for an unlimited joint), got "
                f"{torque_limits.tolist()}"
            )
        L = torque_limits.shape[1]
        torque_maps = _array(torque_maps, "torque_maps", (steps, n, L, 2))

    solutions = []
    for k in range(steps):
        maps = None if torque_maps is None else torque_maps[k]
        solutions.append(
            qp.solve(
                G_steps[k],
                w_ext_steps[k],
                mu,
                modes_steps[k],
                slip_steps[k],
                f_min,
                f_max,
                maps,
                None if maps is None else torque_limits,
            )
        )
    failures = [k for k, s in enumerate(solutions) if not s.solved]
    if not failures:
        return SegmentForces("solved", "", tuple(solutions), None)
    first = failures[0]
    bad = solutions[first]
    reason = (
        f"step {first} of {steps} (0-based; {len(failures)} step(s) not solved) is "
        f"{bad.status}: {bad.message}"
    )
    return SegmentForces(bad.status, reason, tuple(solutions), first)


# ------------------------------------------------------------ spatial exact cone

DROP_SLACK = 1e-9
"""A cut with more slack than this (N per N of normal force, at least per 1 N) at the
current answer is dropped before the next round: the answer stays optimal without it,
and many near-parallel cuts would ruin the QP's conditioning."""
ACTIVE_MARGIN = 1e-7
"""N per N: a contact this close to its cone (or to a normal bound) counts as on it when
the polish guesses the active set."""
POLISH_RESIDUAL = 1e-11
"""Largest accepted KKT residual of a polished answer (N, equilibrium scaled to N)."""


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
    (or polishes to the exact optimum)."""
    cuts: int
    """Tangent planes added in all."""
    polished: bool
    """True when ``forces`` is the Newton-polished, KKT-certified exact optimum; False
    when it is a cutting-plane answer (within ``tol`` of the cones)."""
    cone_violation: float
    """max over contacts of ``sqrt(f_x^2 + f_y^2) + mu f_z``, clipped at 0, N."""
    equilibrium_residual: float
    """|G f + w_ext|, N and N m."""
    bound_violation: float
    """Worst excess of ``-f_z`` outside ``[f_min, f_max]``, N."""
    solve_time_s: float
    reason: str = ""
    """"" when solved; else why not."""
    solver: str = ""

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def _cone_excess(forces: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """(n,) ``|f_t| + mu f_z`` per contact, N (> 0 outside the exact cone)."""
    return np.hypot(forces[:, 0], forces[:, 1]) + mu * forces[:, 2]


def _cone_rows(mu, f_min, f_max, cuts):
    """``l <= C f <= u`` for the circumscribed pyramid ``|f_x|, |f_y| <= -mu f_z``, the
    normal bounds and the tangent planes ``d . (f_x, f_y) + mu f_z <= 0`` in ``cuts``."""
    n = mu.shape[0]
    rows, lower, upper = [], [], []

    def row(i, coefficients, lo, hi):
        r = np.zeros(3 * n)
        r[3 * i : 3 * i + 3] = coefficients
        rows.append(r)
        lower.append(lo)
        upper.append(hi)

    for i in range(n):
        for sx, sy in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)):
            row(i, (sx, sy, mu[i]), -np.inf, 0.0)
        row(i, (0.0, 0.0, 1.0), -f_max, -f_min)
    for i, d in cuts:
        row(i, (d[0], d[1], mu[i]), -np.inf, 0.0)
    return np.array(rows), np.array(lower), np.array(upper)


def _polish(forces, A, b, mu, f_min, f_max, tol, iterations=20):
    """The exact-cone optimum near a cutting-plane answer, or None.

    A cutting-plane answer sits on a corner of two cuts, so its tangential direction
    is only known to the angle between them: its forces are within about
    ``sqrt(2 |f| tol)`` of the optimum (1e-4 N for tol 1e-9 and 5 N), although within
    ``tol`` of the cones. Taking the contacts on their cones and the normal bounds that
    the answer touches as the active set, Newton's method on the KKT equations

        f + A^T lam + sum nu_i grad c_i + sum beta_j grad g_j = 0,  A f = b,
        c_i(f) = |f_t,i| + mu_i f_z,i = 0,  g_j(f) = 0 (active normal bounds)

    converges in a few steps. The result is returned only with a KKT certificate
    (residual, every cone within ``tol``, bounds, multipliers ``nu, beta >= 0``), which
    makes it the global optimum of the convex problem; a wrong active-set guess fails
    the certificate and the caller keeps cutting.
    """
    n = mu.shape[0]
    scale = max(1.0, float(np.max(np.abs(forces))))
    margin = ACTIVE_MARGIN * scale
    cone_active = np.flatnonzero(_cone_excess(forces, mu) >= -margin)
    if np.any(np.hypot(forces[cone_active, 0], forces[cone_active, 1]) <= margin):
        return None  # the apex: the cone is not smooth there
    # Normal bounds as g(f) <= 0: f_z + f_min <= 0 (sign +1), -f_z - f_max <= 0 (-1).
    bounds = [(i, 1.0, f_min) for i in range(n) if forces[i, 2] >= -f_min - margin]
    bounds += [(i, -1.0, f_max) for i in range(n) if forces[i, 2] <= -f_max + margin]
    m_eq, m_cone = A.shape[0], cone_active.size
    m = m_eq + m_cone + len(bounds)
    if m > 3 * n:
        return None  # degenerate: more active constraints than unknowns
    f = forces.reshape(-1).copy()

    def constraints(f):
        F = f.reshape(n, 3)
        values = [A @ f - b, _cone_excess(F[cone_active], mu[cone_active])]
        values.append(np.array([s * (F[i, 2] + c) for i, s, c in bounds]))
        J = np.zeros((m, 3 * n))
        J[:m_eq] = A
        curvature = np.zeros((3 * n, 3 * n, m_cone))
        for k, i in enumerate(cone_active):
            t = F[i, :2]
            norm = np.linalg.norm(t)
            d = t / norm
            J[m_eq + k, 3 * i : 3 * i + 3] = (d[0], d[1], mu[i])
            curvature[3 * i : 3 * i + 2, 3 * i : 3 * i + 2, k] = (np.eye(2) - np.outer(d, d)) / norm
        for k, (i, s, _) in enumerate(bounds):
            J[m_eq + m_cone + k, 3 * i + 2] = s
        return np.concatenate(values), J, curvature

    try:
        h, J, curvature = constraints(f)
        y = np.linalg.lstsq(J.T, -f, rcond=None)[0]
        for _ in range(iterations):
            W = np.eye(3 * n) + curvature @ y[m_eq : m_eq + m_cone]
            stationarity = f + J.T @ y
            if max(np.max(np.abs(stationarity)), np.max(np.abs(h))) <= POLISH_RESIDUAL * scale:
                break
            K = np.block([[W, J.T], [J, np.zeros((m, m))]])
            step = np.linalg.solve(K, -np.concatenate([stationarity, h]))
            f, y = f + step[: 3 * n], y + step[3 * n :]
            h, J, curvature = constraints(f)
        else:
            return None
    except np.linalg.LinAlgError:
        return None
    F = f.reshape(n, 3)
    duals_ok = np.all(y[m_eq:] >= -POLISH_RESIDUAL * scale)
    inside = np.all(_cone_excess(F, mu) <= tol)
    in_bounds = np.all(F[:, 2] <= -f_min + tol) and np.all(F[:, 2] >= -f_max - tol)
    return F if duals_ok and inside and in_bounds else None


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
) -> ConeSolution:
    """Minimum-norm forces of spatial point contacts within the EXACT friction cone.

    ``G`` (6, 3n) maps stacked contact forces ``(f_x, f_y, f_z)`` (each in its contact
    frame, z the object's outward normal, forces on the object) to the wrench about the
    COM; ``w_ext`` (6,), N and N m; ``mu`` (n,); ``f_min``, ``f_max``, N. Solves

        minimise 1/2 |f|^2  s.t.  G f = -w_ext,  f_min <= -f_z <= f_max,
                                  sqrt(f_x^2 + f_y^2) <= -mu f_z   (every contact)

    by cutting planes (MODEL.md §4): first with the circumscribed 4-face pyramid
    ``|f_x|, |f_y| <= -mu f_z`` (it contains the cone), then, at every contact whose
    answer lies more than ``tol`` (N) outside the true cone, adding the cone's tangent
    plane ``d . (f_x, f_y) <= -mu f_z`` along the answer's tangential direction ``d``
    and solving again, until every contact is within ``tol`` of its cone or
    ``max_rounds`` QPs have been solved. Each cut removes only forces outside the true
    cone, so an infeasible round proves the exact problem infeasible. Cuts the answer
    no longer touches are dropped (:data:`DROP_SLACK`).

    With ``polish`` (default), every round's answer is also handed to :func:`_polish`:
    a cutting-plane answer's forces are only within about ``sqrt(2 |f| tol)`` of the
    optimum, and Newton's method on the KKT equations of the active set it reveals
    gives the exact optimum, accepted only with a KKT certificate. It usually
    succeeds within 2-4 rounds instead of the 10-17 that pure cuts need for tol 1e-9.
    ``polished`` says which kind of answer came back.

    ``backend`` defaults to DAQP (exact active set, with the tight ``primal_tol`` of
    :mod:`reconfig.qp_backends`): near-parallel cuts make the QPs ill-conditioned, and
    ProxSuite's ``eps_abs = 1e-9`` cannot certify a 1e-9 N cone tolerance. Every answer
    is re-checked: equilibrium residual <= 1e-8, normal bounds within 1e-8 N. The
    torque equation is divided by the largest lever arm in ``G`` (m) before solving
    (see :func:`reconfig.forces.force_qp`); the residual is checked unscaled.

    In the plane the cone ``|f_t| <= -mu f_n`` is already linear and exact: use
    :func:`refine_segment_forces` (or :class:`reconfig.forces.ContactForceQP`), which
    needs no cuts.
    """
    mu = _check_friction(mu)
    n = mu.shape[0]
    G = _array(G, "G", (6, 3 * n))
    w_ext = _array(w_ext, "w_ext", (6,))
    f_min, f_max = _check_normal_bounds(f_min, f_max)
    if not (np.isfinite(tol) and tol > 0):
        raise ReconfigError(f"tol must be a finite number > 0 N, got {tol}")
    if int(max_rounds) < 1:
        raise ReconfigError(f"max_rounds must be >= 1, got {max_rounds}")
    qp = make_backend(backend)

    lever = max(float(np.max(np.abs(G[3:]))), 1e-6)
    scale = np.concatenate([np.ones(3), np.full(3, 1.0 / lever)])
    H, g = np.eye(3 * n), np.zeros(3 * n)
    A, b = scale[:, None] * G, -scale * w_ext
    cuts: list[tuple[int, np.ndarray]] = []
    added = 0
    forces = np.full((n, 3), np.nan)
    start = time.perf_counter()

    def result(status, rounds, reason="", polished=False):
        if np.all(np.isfinite(forces)):
            excess = float(max(np.max(_cone_excess(forces, mu)), 0.0))
            residual = float(np.linalg.norm(G @ forces.reshape(-1) + w_ext))
            bounds = np.maximum(f_min + forces[:, 2], -forces[:, 2] - f_max)
            bound = float(max(np.max(bounds), 0.0))
        else:
            excess = residual = bound = float("inf")
        if status == "solved" and (residual > EQUILIBRIUM_TOLERANCE or bound > FRICTION_TOLERANCE):
            status = "failed"
            reason = (
                f"the answer fails the re-check ({qp.solver}): equilibrium residual "
                f"{residual:.2e}, normal-bound violation {bound:.2e} N"
            )
        elapsed = time.perf_counter() - start
        return ConeSolution(
            status,
            forces,
            rounds,
            added,
            polished,
            excess,
            residual,
            bound,
            elapsed,
            reason,
            qp.solver,
        )

    for rounds in range(1, int(max_rounds) + 1):
        C, lower, upper = _cone_rows(mu, f_min, f_max, cuts)
        x = qp.solve(H, g, A, b, C, lower, upper, warm=False)
        if x is None:
            if qp.status == "infeasible":
                reason = (
                    "no contact forces within the friction cones balance the wrench "
                    f"({qp.solver}: infeasible after {added} cut(s), round {rounds})"
                )
                return result("infeasible", rounds, reason)
            return result("failed", rounds, f"{qp.solver} failed: {qp.detail}")
        forces = x.reshape(n, 3).copy()
        if polish:
            exact = _polish(forces, A, b, mu, f_min, f_max, tol)
            if exact is not None:
                forces = exact
                return result("solved", rounds, polished=True)
        excess = _cone_excess(forces, mu)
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
    worst = int(np.argmax(_cone_excess(forces, mu)))
    reason = (
        f"not converged after {max_rounds} rounds ({added} cuts): contact {worst} is "
        f"{_cone_excess(forces, mu)[worst]:.2e} N outside its friction cone (tol {tol:g} N)"
    )
    return result("failed", int(max_rounds), reason)
