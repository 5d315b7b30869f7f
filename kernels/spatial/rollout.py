"""Spatial rollout: a relative velocity matrix turned into contact states and joint angles.

For ``n`` agents and ``K`` steps the spatial RVM is ``X`` (n, K, 2) with modes (n, K)
(MODEL.md §6): a rolling step turns the fingertip relative to the object by
``omega dt = (X_0, X_1, 0)`` rad (no spin about the normal), a sliding step moves its
material point by ``v dt = (X_0, X_1)`` m, both in the finger's contact frame ``C_f``; a
fixed step does neither. The object's world poses ``poses`` (K+1, 7) are given (the
subgoal pair, interpolated). Each step integrates Montana's equations
(``kernels.spatial.contact.step``: RK4, re-charting near a chart's pole), places the
fingertip exactly on the object by re-projection (``finger_pose``: contact points
coincide, ``C_f = C_o Q(psi)``, so the contact never drifts), and solves the robots'
damped-least-squares inverse kinematics for every fingertip pose at once
(``kernels.spatial.robots``: fingertips on one robot share its joints), warm-started
from the previous step's joint angles.

One segment per call; ``vmap`` batches chains. dtype-preserving.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.lie import se3
from kernels.modes import ROLL, SLIDE
from kernels.spatial import contact as spatial_contact
from kernels.spatial import robots as kr
from kernels.spatial import surfaces as ss
from kernels.spatial.distance import DistanceGrid

IK_ORIENTATION_WEIGHT = 0.05  # m/rad: a radian of fingertip misalignment weighs as 5 cm


class Obstacles(NamedTuple):
    """Static obstacles in the world frame. Empty kinds hold one far-away dummy, so that
    every minimum is over a non-empty set."""

    box_center: Array  # (B, 3) m
    box_half: Array  # (B, 3) m
    box_R: Array  # (B, 3, 3) box axes in the world
    sphere_center: Array  # (S, 3) m
    sphere_radius: Array  # (S,) m
    grids: tuple[DistanceGrid, ...]  # signed-distance grids of meshes (static count)


class SpatialSegment(NamedTuple):
    """Everything a spatial segment's rollout and energy need, as arrays."""

    poses: Array  # (K+1, 7) object world poses
    robots: kr.Robots  # every agent's robot, one tree; joint vector (J,)
    finger: ss.Sphere  # fingertip surfaces, radius (n,)
    surface: object  # the object's surface (ss.Sphere, ss.Ellipsoid or ss.Cylinder)
    half_length: Array  # () m: a cylinder's half length (contacts must stay within)
    mu: Array  # (n,)
    holding_mu: Array  # (n,) (1 - forces.target_margin) mu: the margin term's pyramids
    w_ext: Array  # (K+1, 6) external wrench about the COM, world: N, N m
    obstacles: Obstacles
    object_points: Array  # (P, 3) points on the object's surface, object frame, m
    clearance: Array  # () m: wanted distance between bodies


class SpatialRollout(NamedTuple):
    """States at every step, index 0 the start."""

    contacts: spatial_contact.ContactState  # fields (K+1, n, ...)
    q: Array  # (K+1, J) rad (m on prismatic joints)
    position_error: Array  # (K+1, n) m: fingertip miss of the IK
    orientation_error: Array  # (K+1, n) rad (about the tangent plane on spin-free tips)
    rolling: Array  # (n, K, 2) the RVM as done: a hand's rolling fingertips as solved


def relative_motion(x: Array, mode: Array) -> tuple[Array, Array]:
    """``(omega (3,), v (2,))`` in ``C_f`` for one step's RVM entry ``x`` (2,)."""
    rolling = (mode == ROLL).astype(x.dtype)
    sliding = (mode == SLIDE).astype(x.dtype)
    zero = jnp.zeros((), x.dtype)
    omega = rolling * jnp.stack([x[0], x[1], zero])
    return omega, sliding * x


def object_frame(T: Array) -> tuple[Array, Array]:
    """``(R_O (3, 3), p_O (3,))`` of a 7-vector pose."""
    return se3.quat_to_matrix(T[3:]), T[:3]


def contact_in_world(surface, state: spatial_contact.ContactState, T: Array):
    """``(point (3,), frame (3, 3))``: the object's contact point and frame ``C_o`` in the
    world, for the object at pose ``T``."""
    R_O, p_O = object_frame(T)
    p, C = spatial_contact.contact_frame(surface, state.u_o, state.chart_o)
    return p_O + R_O @ p, R_O @ C


def slip_in_object_frame(psi: Array, v: Array) -> Array:
    """The agent's slip ``v`` (2,), given in ``C_f``, in ``C_o``'s x, y (``C_f = C_o Q``)."""
    c, s = jnp.cos(psi), jnp.sin(psi)
    return jnp.stack([c * v[0] - s * v[1], -s * v[0] - c * v[1]])


def rolling_rows(finger, states, R_F: Array, p_F: Array, point: Array) -> Array:
    """(n, 6, 2): a fingertip's motion per unit of its rolling ``(w_x, w_y)`` (rad, in its
    contact frame ``C_f``), to first order: a turn about the contact point ``point``
    (n, 3), world, by ``C_f e_j`` (no slip): the centre ``p_F`` moves by ``C_f e_j x
    (p_F - point)``, the tip link turns by ``C_f e_j`` (world)."""
    _, C_f = jax.vmap(lambda f, state: spatial_contact.contact_frame(f, state.u_f, state.chart_f))(
        finger, states
    )
    axes = jnp.einsum("nij,njk->nik", R_F, C_f)[:, :, :2]  # (n, 3, 2) world
    lever = (p_F - point)[:, :, None]
    moves = jnp.cross(axes, jnp.broadcast_to(lever, axes.shape), axisa=1, axisb=1, axisc=1)
    return jnp.concatenate([moves, axes], axis=1)


def read_back_spin(finger, surface, state, R_tip: Array, T: Array):
    """``state`` with ``psi`` read from the fingertip's actual world rotation ``R_tip``:
    the angle with ``C_f = C_o Q(psi)`` of its Gauss frame at ``u_f`` (a spin-free
    fingertip turns about the contact normal as its joints let it)."""
    _, C_o = contact_in_world(surface, state, T)
    _, C_f = spatial_contact.contact_frame(finger, state.u_f, state.chart_f)
    M = C_o.T @ R_tip @ C_f
    return state._replace(psi=jnp.arctan2(-M[0, 1], M[0, 0]))


def rollout(
    segment: SpatialSegment,
    contacts: spatial_contact.ContactState,
    q: Array,
    X: Array,
    modes: Array,
    ik_iterations: int = 6,
    substeps: int = 1,
) -> SpatialRollout:
    """Integrate ``X`` (n, K, 2), ``modes`` (n, K) from ``contacts`` (fields (n, ...)) and
    joint angles ``q`` (J,) along ``segment.poses``.

    A hand's fingertips (``Robots.layout.spin_free``) differ in two ways: their spin
    about the contact normal is free (the inverse kinematics leaves it, and ``psi`` is
    read back from the tip's rotation), and a rolling one's ``X`` entry is only where
    its rolling starts: the inverse kinematics solves the rolling ``(w_x, w_y)`` together
    with the joints (``kernels.spatial.robots.solve_tips``), since a finger of three or
    four joints can roll only as its joints allow. ``rolling`` returns what was done."""
    robots = segment.robots
    spin_free = jnp.asarray(robots.layout.spin_free)
    any_spin_free = any(robots.layout.spin_free)

    def advance(state, x, mode, finger):
        omega, v = relative_motion(x, mode)
        return spatial_contact.step(finger, segment.surface, state, omega, v, 1.0, substeps)

    def place(states_of, x, free, q_previous, T):
        """``(states, q, position_error, orientation_error, z)``: the contact states
        ``states_of(z)`` with each free fingertip's ``z`` solved (``x`` where none is),
        and the joints placing every fingertip on them."""
        R_O, p_O = object_frame(T)

        def finger_poses(states):
            return jax.vmap(
                lambda finger, state: spatial_contact.finger_pose(
                    finger, segment.surface, state, R_O, p_O
                )
            )(segment.finger, states)

        def targets(z):
            states = states_of(z)
            R_F, p_F = finger_poses(states)
            point, C_o = jax.vmap(lambda state: contact_in_world(segment.surface, state, T))(states)
            return kr.TipTargets(
                R_F,
                p_F,
                C_o[:, :, 2],
                rolling_rows(segment.finger, states, R_F, p_F, point),
                states,
            )

        if not any_spin_free:  # every fingertip's pose fixed by its contact state
            states = states_of(x)
            R_F, p_F = finger_poses(states)
            q, miss, turn = kr.inverse_kinematics(
                robots, R_F, p_F, q_previous, ik_iterations,
                orientation_weight=IK_ORIENTATION_WEIGHT,
            )  # fmt: skip
            return states, q, miss, turn, x
        solution = kr.solve_tips(
            robots,
            targets,
            x,
            free,
            q_previous,
            ik_iterations,
            orientation_weight=IK_ORIENTATION_WEIGHT,
            hold_limits=True,
        )
        read = jax.vmap(
            lambda finger, state, R_tip: read_back_spin(finger, segment.surface, state, R_tip, T)
        )(segment.finger, solution.aux, solution.R_tip)
        states = jax.tree_util.tree_map(
            lambda a, b: jnp.where(spin_free.reshape((-1,) + (1,) * (a.ndim - 1)), a, b),
            read,
            solution.aux,
        )
        return states, solution.q, solution.position_error, solution.orientation_error, solution.z

    def step(carry, inputs):
        before, q_previous = carry
        x, mode, T, first = inputs
        free = (spin_free & (mode == ROLL) & ~first).astype(x.dtype)

        def states_of(z):  # the first state is the start itself: no motion into it
            advanced = jax.vmap(advance)(before, z, mode, segment.finger)
            return jax.tree_util.tree_map(lambda a, b: jnp.where(first, a, b), before, advanced)

        placed = place(states_of, x, free, q_previous, T)
        return placed[:2], placed

    # One scan over all K+1 states, the start placed by the same body (so the inverse
    # kinematics is traced and compiled once, not once for the start and once per step).
    n, K = modes.shape
    inputs = (
        jnp.concatenate([jnp.zeros((1, n, 2), X.dtype), jnp.swapaxes(X, 0, 1)]),
        jnp.concatenate([modes.T[:1], modes.T]),
        segment.poses,
        jnp.arange(K + 1) == 0,
    )
    start = (contacts, jnp.asarray(q, robots.arrays.axes.dtype))
    _, (states, qs, misses, turns, done) = jax.lax.scan(step, start, inputs)
    return SpatialRollout(
        contacts=states,
        q=qs,
        position_error=misses,
        orientation_error=turns,
        rolling=jnp.swapaxes(done[1:], 0, 1),
    )
