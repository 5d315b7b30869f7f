"""Planar force refinement on the host: the planned motion's contact forces, exactly
(MODEL.md §4), and the joint-torque maps of planar arms.

The annealer only checks that forces exist (an NNLS residual over pyramid generators).
Once a motion is chosen, every step of its segment gets its contact forces from a QP:

    minimise 1/2 |f|^2  s.t.  G f = -w_ext, the friction law of each contact's mode,
                              f_min <= -f_n <= f_max, optionally |tau_ij| <= tau_max,ij

(:func:`refine_segment_forces`; the QP is :func:`reconfig.forces.contact_forces.force_qp`).
In the plane the friction cone ``|f_t| <= -mu f_n`` is already linear, so this QP is the
exact-cone problem, with no linearisation (in space the cone is round:
:func:`reconfig.forces.cone_qp.solve_cone_qp`).

Joint torques: :func:`torque_maps_from` gives, per step and contact, the (L, 2) matrix
from the contact force on the object ``(f_t, f_n)`` to the agent's joint torques.

Backends: :mod:`reconfig.forces.qp_backends`. Every answer is re-checked whatever the
solver says: equilibrium residual <= 1e-8, friction violation <= 1e-8 N, torque excess
<= 1e-8 N m.

Frames and units: SI; ``G`` and ``w_ext`` as in MODEL.md §1 and §4 (the world frame's
axes, moments about the COM); contact forces in their contact frames, on the object.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie.se2 import perp
from kernels.modes import FIXED, ROLL, SLIDE
from kernels.planar import arm as planar_arm
from reconfig.errors import ReconfigError
from reconfig.forces.contact_forces import ContactForceQP
from reconfig.forces.holding_margin import check_target_margin, solve_steps_with_margin
from reconfig.forces.inputs import check_friction, check_normal_bounds, checked_array
from reconfig.forces.qp_backends import NATIVE_PROXSUITE, QPBackend
from reconfig.forces.segment_forces import SegmentForces

__all__ = ["refine_segment_forces", "torque_maps_from"]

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

    ``arms``: n :class:`kernels.planar.arm.PlanarArm` (a sequence, or one stacked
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
    :func:`kernels.planar.arm.jacobian` and ``perp`` the rotation by +90 degrees. By
    virtual work the reaction loads the joints with ``J_c^T (-f)``, and quasi-static
    balance of the (massless, MODEL.md §9) arm needs actuator torques ``tau`` with
    ``tau + J_c^T (-f) = 0``, so

        tau_i = J_c^T [t n] (f_t, f_n) = torque_map[k, i] @ (f_t, f_n),

    the convention of :func:`kernels.planar.arm.joint_torques` for a force on the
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
    q_steps = checked_array(q_steps, "q_steps", (-1, n, L))
    steps = q_steps.shape[0]
    contact_points = checked_array(contact_points, "contact_points", (steps, n, 2))
    normals = checked_array(normals, "normals", (steps, n, 2))
    if not np.allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-9):
        raise ReconfigError("normals must be unit vectors")
    maps = np.empty((steps, n, L, 2))
    for i, arm in enumerate(arms):
        arm64 = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), arm)
        maps[:, i] = np.asarray(
            _TORQUE_MAPS(arm64, q_steps[:, i], contact_points[:, i], normals[:, i])
        )
    return maps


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
    target_margin: float = 0.0,
) -> SegmentForces:
    """The minimum-norm contact forces at every step of a planar segment, at the largest
    common friction margin up to ``target_margin`` that each step allows.

    ``G_steps`` (K+1, 3, 2n) grasp matrices; ``w_ext_steps`` (K+1, 3) external
    wrenches, N and N m about the COM (world axes); ``mu`` (n,); ``modes_steps``
    (K+1, n) of FIXED, ROLL, SLIDE (:mod:`kernels.planar.contact`); ``slip_steps``
    (K+1, n) the slip sign of each sliding contact (+-1; ignored otherwise);
    ``f_min``, ``f_max`` normal-force bounds, N. ``torque_limits`` (n, L), N m, > 0
    (``inf`` = that joint unlimited) with ``torque_maps`` (K+1, n, L, 2) from
    :func:`torque_maps_from` add ``|tau_ij| <= torque_limits[i, j]``; give both or
    neither. ``backend``: a name (:func:`reconfig.forces.qp_backends.backend_names`) or a
    :class:`~reconfig.forces.qp_backends.QPBackend`.

    ``target_margin`` in [0, 1): the holding (fixed and rolling) contacts' cones are
    shrunk to ``(1 - s) mu`` with ``s`` as large as holds up to it (one QP when the
    target holds, a bisection otherwise: :func:`reconfig.forces.holding_margin.solve_with_margin`);
    each step's solution carries its ``margin``. 0 (default) is the plain problem.

    One QP object is reused along the segment and warm-started from the previous
    solve. Every step is solved and re-checked; ``status`` and ``reason`` name the first
    step that is not solved. All inputs are checked before any solve.
    """
    mu = check_friction(mu)
    n = mu.shape[0]
    qp = ContactForceQP(n, backend=backend)  # an unknown backend fails here, first
    G_steps = checked_array(G_steps, "G_steps", (-1, 3, 2 * n))
    steps = G_steps.shape[0]
    if steps < 1:
        raise ReconfigError("G_steps has no steps; expected (K+1, 3, 2n) with K+1 >= 1")
    w_ext_steps = checked_array(w_ext_steps, "w_ext_steps", (steps, 3))
    modes_steps = checked_array(modes_steps, "modes_steps", (steps, n))
    modes = (FIXED, ROLL, SLIDE)
    if not np.all(np.isin(modes_steps, modes)):
        raise ReconfigError(f"modes_steps must hold FIXED, ROLL or SLIDE {modes}")
    modes_steps = modes_steps.astype(np.int64)
    slip_steps = checked_array(slip_steps, "slip_steps", (steps, n))
    sliding = modes_steps == SLIDE
    if not np.all(np.isin(slip_steps[sliding], (-1.0, 1.0))):
        raise ReconfigError("slip_steps must be +1 or -1 at every sliding contact")
    f_min, f_max = check_normal_bounds(f_min, f_max)
    target_margin = check_target_margin(target_margin)
    if (torque_limits is None) != (torque_maps is None):
        raise ReconfigError("give both torque_limits and torque_maps, or neither")
    if torque_limits is not None:
        torque_limits = checked_array(torque_limits, "torque_limits", (n, -1), finite=False)
        if np.any(np.isnan(torque_limits)) or np.any(torque_limits <= 0):
            raise ReconfigError(
                "torque_limits must be > 0 N m (inf for an unlimited joint), got "
                f"{torque_limits.tolist()}"
            )
        L = torque_limits.shape[1]
        torque_maps = checked_array(torque_maps, "torque_maps", (steps, n, L, 2))

    def solve(k, step_mu):
        maps = None if torque_maps is None else torque_maps[k]
        limits = None if maps is None else torque_limits
        args = (G_steps[k], w_ext_steps[k], step_mu, modes_steps[k], slip_steps[k])
        return qp.solve(*args, f_min, f_max, maps, limits)

    solutions = solve_steps_with_margin(solve, mu, modes_steps, target_margin)
    return SegmentForces.from_steps(solutions, lambda s: s.message)
