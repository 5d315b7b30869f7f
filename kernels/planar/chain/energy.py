"""The annealer's energy for many chains at once, chains on the minor axis.

The same energy as ``planar_energy.candidate_energy`` (MODEL.md §7: the rollout of
``planar_rollout``, the NNLS force check of ``force_feasibility``, the same terms and
weights), restructured for throughput (PERFORMANCE.md): every array has the chains as
its last axis, all geometry is the scalar code of ``chain_geometry``, the NNLS and its
mat-vecs are unrolled, and the object's motion and external wrench, which every chain
shares, are computed once per segment (:func:`chain_problem`).

Two numerical choices differ from the readable energy, both bounded and tested:

- the links' clearance to the object and to obstacles comes from the separating-axis
  search of ``chain_geometry.segment_convex_distance`` (``clearance_iterations`` golden
  steps) instead of a golden search over signed distances, and never overestimates;
- an ellipse's contact parameter advances by ``substeps`` RK4 steps per step (one step
  of a centimetre misses the arc length by under 2e-7 m, four by under 1e-9 m).

Restriction: every agent is a 3R arm (the closed-form IK); all agents share a link count.

Layout: a candidate is ``X`` (K, n, C) contact advances (m) and ``modes`` (K, n, C) per
step, agent and chain; NNLS weights are (K+1, 2n, C), one warm start per state.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.energy_weights import EnergyParts, EnergyWeights, weighted_energy
from kernels.modes import FIXED, ROLL, SLIDE
from kernels.planar import collision as planar_collision
from kernels.planar import contact as planar_contact
from kernels.planar import energy as planar_energy
from kernels.planar import rollout as planar_rollout
from kernels.planar.chain import geometry as cg
from kernels.planar.energy import ForceModel
from kernels.planar.shapes import Shape


class ChainProblem(NamedTuple):
    """One segment as the chain kernel sees it: everything the chains share."""

    shape: Shape  # object frame
    poses: Array  # (K+1, 3) object poses along the segment, world
    targets: Array  # (K+1, 3) NNLS targets: -w_ext with the torque row divided by the lever
    object_obstacle: Array  # (K+1,) object-obstacle clearance, m (inf: no obstacles)
    base: Array  # (n, 3) arm bases, world
    links: Array  # (n, 3) link lengths, m
    joint_limits: Array  # (n, 3, 2) rad
    tip_radius: Array  # (n,) m
    link_radius: Array  # (n,) m
    mu: Array  # (n,) agents' friction coefficients
    holding_mu: Array  # (n,) the margin term's cones, (1 - target_margin) mu
    com_object: Array  # (2,) m, object frame
    inv_lever: Array  # () 1/m, torque-row scale
    weight_floor: Array  # () N
    obstacles: Array  # (M, V, 2) world, CCW; M may be 0
    u_start: Array  # (n,) contact parameters at the segment's start
    phi_start: Array  # (n,) fingertip orientations relative to the object, rad
    q_start: Array  # (n, 3) joint angles at the start, rad


class ChainTerms(NamedTuple):
    """Every chain's energy and its parts, each (C,) summed over steps as in
    ``EnergyTerms``, and the NNLS weights of every state."""

    energy: Array
    reach: Array
    joint_limits: Array
    penetration: Array
    force: Array
    sliding: Array
    smoothness: Array
    clearance_shortfall: Array
    joint_margin_shortfall: Array
    quality: Array
    friction_margin: Array
    lam: Array  # (K+1, 2n, C) NNLS weights at every step (to warm-start the next proposal)


def chain_problem(
    segment: planar_rollout.Segment,
    model: ForceModel,
    contacts: planar_contact.ContactState,
    q_start: Array,
    steps: int,
) -> ChainProblem:
    """The shared part of a segment of ``steps`` steps (run once per segment)."""
    arms = segment.arms
    if arms.links.shape[-1] != 3:
        raise ValueError(
            f"the chain kernel needs 3-link arms (closed-form IK); got {arms.links.shape[-1]}"
        )
    poses = planar_rollout.object_poses(segment.T_start, segment.T_end, steps)
    w_ext = planar_energy.external_wrenches(poses, model)
    inv_lever = 1.0 / model.lever
    scale = jnp.stack([jnp.ones_like(inv_lever), jnp.ones_like(inv_lever), inv_lever])
    if segment.obstacles.shape[0] == 0:
        object_obstacle = jnp.full((steps + 1,), jnp.inf, poses.dtype)
    else:
        object_obstacle = jax.vmap(
            lambda T: jnp.min(
                jax.vmap(lambda v: planar_collision.shape_polygon_distance(segment.shape, T, v))(
                    segment.obstacles
                )
            )
        )(poses)
    return ChainProblem(
        shape=segment.shape,
        poses=poses,
        targets=-w_ext * scale,
        object_obstacle=object_obstacle,
        base=arms.base,
        links=arms.links,
        joint_limits=arms.joint_limits,
        tip_radius=arms.tip_radius,
        link_radius=arms.link_radius,
        mu=model.mu,
        holding_mu=model.holding_mu,
        com_object=model.com_object,
        inv_lever=inv_lever,
        weight_floor=model.weight_floor,
        obstacles=segment.obstacles,
        u_start=contacts.u,
        phi_start=contacts.phi_rel,
        q_start=q_start,
    )


# ------------------------------------------------------------------- force check


def nnls(W: Array, b: Array, lam: Array, floor: Array, iterations: int) -> tuple[Array, Array]:
    """``force_feasibility.nnls_residual`` in scalars: ``W`` (3, m, ...), ``b`` (3, ...),
    ``lam`` (m, ...) with trailing batch axes. Returns ``(lam, residual (...))``.

    The iterations are a ``fori_loop`` over lists of batch arrays: unrolled, XLA fuses the
    whole chain of iterations into one expression and recomputes shared parts, which costs
    exponentially in the iteration count (a 3-iteration unroll ran 10x slower than a loop).
    """
    rows, m = W.shape[0], W.shape[1]
    w = [[W[i, j] for j in range(m)] for i in range(rows)]
    target = [b[i] for i in range(rows)]
    lipschitz = sum(w[i][j] * w[i][j] for i in range(rows) for j in range(m))
    step = 1.0 / jnp.maximum(lipschitz, jnp.finfo(W.dtype).tiny)

    def residual(x):
        return [sum(w[i][j] * x[j] for j in range(m)) - target[i] for i in range(rows)]

    def body(_, carry):
        lam, y, t = carry
        r = residual(y)
        lam_next = tuple(
            jnp.maximum(y[j] - step * sum(w[i][j] * r[i] for i in range(rows)), floor)
            for j in range(m)
        )
        t_next = 0.5 * (1.0 + jnp.sqrt(1.0 + 4.0 * t * t))
        momentum = (t - 1.0) / t_next
        y = tuple(a + momentum * (a - a_old) for a, a_old in zip(lam_next, lam, strict=True))
        return lam_next, y, t_next

    start = tuple(jnp.maximum(lam[j], floor) for j in range(m))
    one = jnp.ones((), W.dtype)
    lam, _, _ = jax.lax.fori_loop(0, iterations, body, (start, start, one))
    r = residual(lam)
    return jnp.stack(lam), jnp.sqrt(sum(ri * ri for ri in r))


def _generator_matrix(problem, T, px, py, nx, ny, mode, slip, holding) -> Array:
    """(3, 2n, C) wrench per unit generator weight (``force_feasibility.generator_matrix``),
    the holding contacts' cones of slope ``holding`` (n,)."""
    c, s = jnp.cos(T[2]), jnp.sin(T[2])
    comx, comy = cg.rotate(c, s, problem.com_object[0], problem.com_object[1])
    rx, ry = px - (T[0] + comx), py - (T[1] + comy)  # contact points from the COM, world
    tx, ty = -ny, nx
    torque_t = (rx * ty - ry * tx) * problem.inv_lever
    torque_n = (rx * ny - ry * nx) * problem.inv_lever
    mu, holding = problem.mu[:, None], holding[:, None]
    sliding = (mode == SLIDE) & (slip != 0)  # a slide that does not slip holds
    first = jnp.where(sliding, mu * slip, holding)
    second = jnp.where(sliding, mu * slip, -holding)
    columns = []
    for e_t in (first, second):  # generator (e_t, -1) in the contact frame (t, n)
        columns.append(
            jnp.stack([e_t * tx - nx, e_t * ty - ny, e_t * torque_t - torque_n])  # (3, n, C)
        )
    # Column order 2i + j (contact i, generator j), as in force_feasibility.
    return jnp.stack(columns, axis=2).reshape(3, -1, mode.shape[-1])


# ------------------------------------------------------------------------ one state


class _StateTerms(NamedTuple):
    reach: Array
    joint_limits: Array
    penetration: Array
    force: Array
    friction_margin: Array
    clearance_shortfall: Array
    joint_margin_shortfall: Array
    lam: Array
    W: Array  # (3, 2n, C) in the shrunken cones (the end-of-segment quality term's)


def _arm_triples(problem):
    base = tuple(problem.base[:, j][:, None] for j in range(3))
    links = tuple(problem.links[:, j][:, None] for j in range(3))
    return base, links


class _StateInputs(NamedTuple):
    """One state as :func:`_state_terms` sees it."""

    T: Array  # (3,) object pose, world
    b: Array  # (3,) NNLS target (the torque row divided by the lever)
    object_obstacle: Array  # () object-obstacle clearance, m
    local: tuple  # contact points and normals (px, py, nx, ny), object frame, each (n, C)
    q: tuple  # joint angles, a triple of (n, C), rad
    tip_x: Array  # (n, C) fingertip target centres, world, m
    tip_y: Array  # (n, C)
    mode: Array  # (n, C) mode of the motion leaving the state
    slip: Array  # (n, C) slip sign of the motion leaving the state
    lam: Array  # (2n, C) NNLS warm start


def _state_terms(
    problem, weights, state: _StateInputs, force_iterations, clearance_iterations
) -> _StateTerms:
    """Residuals of one state (see :class:`_StateInputs`)."""
    T, b, object_obstacle, local, q, tip_x, tip_y, mode, slip, lam = state
    relu = jax.nn.relu
    base, links = _arm_triples(problem)
    joints, _ = cg.forward_kinematics(base, links, q)
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = joints
    reach = jnp.sum(jnp.sqrt((x3 - tip_x) ** 2 + (y3 - tip_y) ** 2), axis=0)

    lower = problem.joint_limits[:, :, 0]
    upper = problem.joint_limits[:, :, 1]
    excess = margin = None
    for j in range(3):
        lo, hi = lower[:, j][:, None], upper[:, j][:, None]
        e = relu(lo - q[j]) + relu(q[j] - hi)
        m = jnp.minimum(q[j] - lo, hi - q[j])
        excess = e if excess is None else jnp.maximum(excess, e)
        margin = m if margin is None else jnp.minimum(margin, m)
    joint_limits = jnp.sum(excess, axis=0)
    joint_margin = jnp.sum(relu(weights.joint_margin_threshold - margin), axis=0)

    # Links against the object (the last link's end inside the fingertip dropped).
    c, s = jnp.cos(T[2]), jnp.sin(T[2])
    keep = relu(links[2] - problem.tip_radius[:, None]) / links[2]
    x3c, y3c = x2 + keep * (x3 - x2), y2 + keep * (y3 - y2)

    def to_object(x, y):
        return cg.rotate(c, -s, x - T[0], y - T[1])

    starts = [to_object(x0, y0), to_object(x1, y1), to_object(x2, y2)]
    ends = [to_object(x1, y1), to_object(x2, y2), to_object(x3c, y3c)]
    ax, ay = jnp.stack([p[0] for p in starts]), jnp.stack([p[1] for p in starts])
    bx, by = jnp.stack([p[0] for p in ends]), jnp.stack([p[1] for p in ends])
    link_object = cg.segment_shape_distance(problem.shape, ax, ay, bx, by, clearance_iterations)
    object_clearance = jnp.min(link_object, axis=0) - problem.link_radius[:, None]  # (n, C)

    # Bodies: three link capsules and the fingertip disc, (4, n, C), radii (4, n, 1).
    body_ax = jnp.stack([x0, x1, x2, x3])
    body_ay = jnp.stack([y0, y1, y2, y3])
    body_bx = jnp.stack([x1, x2, x3, x3])
    body_by = jnp.stack([y1, y2, y3, y3])
    lr, tr = problem.link_radius[:, None], problem.tip_radius[:, None]
    radii = jnp.stack([lr, lr, lr, tr])

    penetration = jnp.sum(relu(-object_clearance), axis=0) + relu(-object_obstacle)
    shortfall = jnp.sum(relu(weights.clearance_margin - object_clearance), axis=0)
    if problem.obstacles.shape[0] > 0:
        obstacle_clearance = None
        for m in range(problem.obstacles.shape[0]):
            vertices = problem.obstacles[m]
            centre = jnp.mean(vertices, axis=0)
            relative = vertices - centre
            d = cg.segment_convex_distance(
                lambda nx, ny, v=relative: cg.polygon_support(v, nx, ny),
                body_ax - centre[0],
                body_ay - centre[1],
                body_bx - centre[0],
                body_by - centre[1],
                clearance_iterations,
            )
            d = jnp.min(d - radii, axis=0)
            obstacle_clearance = (
                d if obstacle_clearance is None else jnp.minimum(obstacle_clearance, d)
            )
        penetration = penetration + jnp.sum(relu(-obstacle_clearance), axis=0)
        shortfall = shortfall + jnp.sum(relu(weights.clearance_margin - obstacle_clearance), 0)

    n = q[0].shape[0]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    if pairs:
        ia = [i for i, _ in pairs for _ in range(16)]
        ja = [j for _, j in pairs for _ in range(16)]
        ka = [k for _ in pairs for k in range(4) for _ in range(4)]
        la = [m for _ in pairs for _ in range(4) for m in range(4)]

        def pick(field, bodies, agents):
            return jnp.stack([field[k, a] for k, a in zip(bodies, agents, strict=True)])

        d = cg.segment_distance(
            pick(body_ax, ka, ia),
            pick(body_ay, ka, ia),
            pick(body_bx, ka, ia),
            pick(body_by, ka, ia),
            pick(body_ax, la, ja),
            pick(body_ay, la, ja),
            pick(body_bx, la, ja),
            pick(body_by, la, ja),
        )
        d = d - pick(radii, ka, ia) - pick(radii, la, ja)
        agent_clearance = jnp.min(d.reshape(len(pairs), 16, -1), axis=1)  # (P, C)
        penetration = penetration + jnp.sum(relu(-agent_clearance), axis=0)
        shortfall = shortfall + jnp.sum(relu(weights.clearance_margin - agent_clearance), 0)

    # Force feasibility at the contacts.
    px, py, nx, ny = local
    wpx, wpy = cg.rotate(c, s, px, py)
    wnx, wny = cg.rotate(c, s, nx, ny)
    # Hard: equilibrium within the full cones. Soft: within the holding contacts'
    # shrunken cones (the margin the refinement aims at), from the hard weights.
    wx, wy = wpx + T[0], wpy + T[1]
    W = _generator_matrix(problem, T, wx, wy, wnx, wny, mode, slip, problem.mu)
    lam, force = nnls(W, b[:, None], lam, problem.weight_floor, force_iterations)
    W_hold = _generator_matrix(problem, T, wx, wy, wnx, wny, mode, slip, problem.holding_mu)
    _, margin = nnls(W_hold, b[:, None], lam, problem.weight_floor, force_iterations)
    return _StateTerms(
        reach, joint_limits, penetration, force, margin, shortfall, joint_margin, lam, W_hold
    )


def _tip_targets(problem, T, local, phi):
    """World fingertip centres and orientations for contacts at object-frame boundary
    points and normals ``local`` and relative orientations ``phi`` (n, C)."""
    c, s = jnp.cos(T[2]), jnp.sin(T[2])
    px, py, nx, ny = local
    r = problem.tip_radius[:, None]
    x, y = cg.rotate(c, s, px + r * nx, py + r * ny)
    return x + T[0], y + T[1], T[2] + phi


# ------------------------------------------------------------------------- energy


def chain_energy(
    problem: ChainProblem,
    weights: EnergyWeights,
    X: Array,
    modes: Array,
    lam_start: Array,
    force_iterations: int = 10,
    clearance_iterations: int = 12,
    substeps: int = 1,
) -> ChainTerms:
    """Energies of ``C`` candidates ``X``, ``modes`` (K, n, C). ``lam_start``
    (K+1, 2n, C) warm-starts every step's NNLS of every chain (the chain's weights for
    its current candidate: a proposal changes the states a little, so few iterations
    finish the solve)."""
    K, n, C = X.shape
    dtype = X.dtype
    # Mode and slip of the motion leaving each state (the last state repeats the last).
    leaving_modes = jnp.concatenate([modes, modes[-1:]], axis=0)
    leaving_slips = jnp.sign(jnp.concatenate([X, X[-1:]], axis=0))
    kwargs = dict(force_iterations=force_iterations, clearance_iterations=clearance_iterations)

    u0 = jnp.broadcast_to(problem.u_start[:, None], (n, C)).astype(dtype)
    phi0 = jnp.broadcast_to(problem.phi_start[:, None], (n, C)).astype(dtype)
    q0 = tuple(jnp.broadcast_to(problem.q_start[:, j][:, None], (n, C)) for j in range(3))
    T0 = problem.poses[0]
    local0 = cg.boundary(problem.shape, u0)
    tx, ty, _ = _tip_targets(problem, T0, local0, phi0)
    first = _state_terms(
        problem,
        weights,
        _StateInputs(
            T0,
            problem.targets[0],
            problem.object_obstacle[0],
            local0,
            q0,
            tx,
            ty,
            leaving_modes[0],
            leaving_slips[0],
            lam_start[0],
        ),
        **kwargs,
    )
    base, links = _arm_triples(problem)
    r = problem.tip_radius[:, None]

    def step(carry, inputs):
        u, psi, phi, q = carry
        T, dtheta, b, clearance, ds, mode, mode_out, slip_out, lam = inputs
        moving = (mode != FIXED).astype(dtype)
        rolling = (mode == ROLL).astype(dtype)
        ds = moving * ds
        u_new = cg.advance(problem.shape, u, ds, substeps)
        psi_new = cg.normal_angle(problem.shape, u_new)
        phi_new = phi + rolling * (ds / r + cg.wrap(psi_new - psi))
        local = cg.boundary(problem.shape, u_new)
        tx, ty, tphi = _tip_targets(problem, T, local, phi_new)
        q_new = cg.inverse_kinematics_3r(base, links, tx, ty, tphi, q)
        step_excess = None  # each agent's worst joint turning more than joint_step
        for j in range(3):
            e = jax.nn.relu(jnp.abs(q_new[j] - q[j]) - weights.joint_step)
            step_excess = e if step_excess is None else jnp.maximum(step_excess, e)
        # ``planar_rollout.fingertip_turn_residuals``: the whole turns the IK loses when it
        # meets the fingertip's orientation modulo 2 pi (world turn of the contact state,
        # unwrapped, against the FK turn sum(dq)), and a roll beyond half a fingertip turn.
        contact_turn = dtheta + (phi_new - phi)
        joint_turn = (q_new[0] + q_new[1] + q_new[2]) - (q[0] + q[1] + q[2])
        lost_turns = cg.TWO_PI * jnp.abs(jnp.round((contact_turn - joint_turn) / cg.TWO_PI))
        roll_excess = jax.nn.relu(rolling * jnp.abs(ds) / r - math.pi)
        step_excess = step_excess + lost_turns + roll_excess
        terms = _state_terms(
            problem,
            weights,
            _StateInputs(T, b, clearance, local, q_new, tx, ty, mode_out, slip_out, lam),
            **kwargs,
        )
        per_step = (
            terms.reach,
            terms.joint_limits + jnp.sum(step_excess, axis=0),
            terms.penetration,
            terms.force,
            terms.friction_margin,
            terms.clearance_shortfall,
            terms.joint_margin_shortfall,
        )
        return (u_new, psi_new, phi_new, q_new), (per_step, terms.lam, terms.W)

    inputs = (
        problem.poses[1:],
        jnp.diff(problem.poses[:, 2]),
        problem.targets[1:],
        problem.object_obstacle[1:],
        X,
        modes,
        leaving_modes[1:],
        leaving_slips[1:],
        lam_start[1:],
    )
    psi0 = cg.normal_angle(problem.shape, u0)
    _, (per_step, lams, Ws) = jax.lax.scan(step, (u0, psi0, phi0, q0), inputs)
    lam_end = lams[-1]
    reach, joint_limits, penetration, force, friction_margin, shortfall, joint_margin = (
        jnp.sum(v, axis=0) + v0
        for v, v0 in zip(
            per_step,
            (
                first.reach,
                first.joint_limits,
                first.penetration,
                first.force,
                first.friction_margin,
                first.clearance_shortfall,
                first.joint_margin_shortfall,
            ),
            strict=True,
        )
    )
    # End-of-segment grasp quality: six disturbances, from the last step's weights.
    disturbed = planar_energy.disturbance_targets(problem.targets[-1], weights.disturbance)
    W_end = Ws[-1][:, :, None, :]  # (3, 2n, 1, C)
    lam6 = jnp.broadcast_to(lam_end[:, None, :], (2 * n, 6, C))
    _, residuals = nnls(
        W_end, disturbed.T[:, :, None], lam6, problem.weight_floor, force_iterations
    )
    quality = jnp.sum(residuals, axis=0)

    sliding = jnp.sum(jnp.where(modes == SLIDE, jnp.abs(X), 0.0), axis=(0, 1))
    smoothness = jnp.sum(jnp.diff(X, axis=0) ** 2, axis=(0, 1))
    parts = EnergyParts(
        reach,
        joint_limits,
        penetration,
        force,
        sliding,
        smoothness,
        shortfall,
        joint_margin,
        quality,
        friction_margin,
    )
    lam = jnp.concatenate([first.lam[None], lams], axis=0)
    return ChainTerms(weighted_energy(weights, parts), *parts, lam)
