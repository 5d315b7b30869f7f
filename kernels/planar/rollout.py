"""Rollout of a planar relative velocity matrix over one segment (MODEL.md §6).

Given the object's motion between two subgoals (the planar screw from ``T_start`` to
``T_end``, cut into ``K`` steps), the relative velocity matrix ``X`` of shape ``(n, K)``
(each contact's advance along the object's boundary per step, m) and the mode matrix
``modes`` ``(n, K)`` (FIXED, ROLL, SLIDE), a rollout integrates every contact, places
every fingertip, solves every agent's inverse kinematics from its previous
configuration, and measures the geometric constraints of MODEL.md §2 at every step.

Force feasibility and the energy that weighs these residuals belong to the annealer.
Written for one chain: batch chains with ``jax.vmap``. All agents have the same number
of links (their arms are stacked along a leading agent axis).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.lie import se2
from kernels.modes import ROLL
from kernels.planar import arm as planar_arm
from kernels.planar import collision as planar_collision
from kernels.planar import contact as planar_contact
from kernels.planar import shapes


class Segment(NamedTuple):
    """Everything one segment's rollout holds fixed."""

    shape: shapes.Shape  # the object's shape, object frame
    T_start: Array  # (3,) object pose at the segment's start, world
    T_end: Array  # (3,) object pose at its end (the rotation taken as given, not wrapped)
    arms: planar_arm.PlanarArm  # stacked: every field has a leading agent axis (n, ...)
    obstacles: Array  # (M, V, 2) convex CCW obstacle polygons, world; M may be 0


class Rollout(NamedTuple):
    """A rollout's states and geometric residuals; index 0 is the segment's start."""

    poses: Array  # (K+1, 3) object poses
    contacts: planar_contact.ContactState  # fields (K+1, n)
    tip_poses: Array  # (K+1, n, 3) fingertip centre and orientation
    q: Array  # (K+1, n, L) joint angles, rad
    reach_error: Array  # (K+1, n) fingertip centre miss of the IK solution, m
    joint_limit_excess: Array  # (K+1, n) worst joint's excess over its limits, rad
    object_clearance: Array  # (K+1, n) links to object (contact part excluded), m
    obstacle_clearance: Array  # (K+1, n) links and fingertip to obstacles, m (inf: none)
    agent_clearance: Array  # (K+1, n, n) between agents' links and fingertips, m (inf on diagonal)
    object_obstacle_clearance: Array  # (K+1,) object to obstacles, m (inf: none)


def object_poses(T_start: Array, T_end: Array, steps: int) -> Array:
    """(steps+1, 3) object poses along the screw from start to end, equally spaced."""
    fractions = jnp.arange(steps + 1, dtype=T_start.dtype) / steps
    return jax.vmap(lambda f: se2.interpolate(T_start, T_end, f))(fractions)


def _agent_bodies(arm: planar_arm.PlanarArm, q: Array) -> tuple[Array, Array]:
    """Capsule axes (L+1, 2, 2) and radii (L+1,) of an agent's links and fingertip."""
    segments = planar_arm.link_segments(arm, q)
    tip = segments[-1, 1]
    axes = jnp.concatenate([segments, jnp.stack([tip, tip])[None]], axis=0)
    radii = jnp.concatenate(
        [jnp.broadcast_to(arm.link_radius, segments.shape[:1]), arm.tip_radius[None]]
    )
    return axes, radii


def _capsule_sets_distance(axes_a, radii_a, axes_b, radii_b) -> Array:
    """Smallest capsule-capsule distance between two sets of capsules, m."""

    def one(a, ra):
        return jax.vmap(
            lambda b, rb: planar_collision.capsule_capsule_distance(a[0], a[1], ra, b[0], b[1], rb)
        )(axes_b, radii_b)

    return jnp.min(jax.vmap(one)(axes_a, radii_a))


def step_residuals(segment: Segment, T_world_object: Array, q: Array):
    """Geometric residuals of one step: the object at ``T_world_object`` and the agents at
    ``q`` (n, L). Returns (joint-limit excess (n,), object clearance (n,), obstacle
    clearance (n,), agent clearance (n, n), object-obstacle clearance ())."""
    arms = segment.arms
    excess = jax.vmap(lambda arm, qi: jnp.max(planar_arm.joint_limit_excess(arm, qi)))(arms, q)

    def to_object(arm, qi):
        segments = planar_arm.clearance_segments(arm, qi)
        return jnp.min(
            jax.vmap(
                lambda s: planar_collision.capsule_shape_distance(
                    segment.shape, T_world_object, s[0], s[1], arm.link_radius
                )
            )(segments)
        )

    object_clearance = jax.vmap(to_object)(arms, q)
    axes, radii = jax.vmap(_agent_bodies)(arms, q)  # (n, L+1, 2, 2), (n, L+1)
    n = q.shape[0]
    inf = jnp.asarray(jnp.inf, q.dtype)
    if segment.obstacles.shape[0] == 0:
        obstacle_clearance = jnp.full((n,), inf)
        object_obstacle = inf
    else:

        def agent_to_obstacles(agent_axes, agent_radii):
            per_obstacle = jax.vmap(
                lambda v: jnp.min(
                    jax.vmap(
                        lambda s, r: planar_collision.capsule_polygon_distance(v, s[0], s[1], r)
                    )(agent_axes, agent_radii)
                )
            )(segment.obstacles)
            return jnp.min(per_obstacle)

        obstacle_clearance = jax.vmap(agent_to_obstacles)(axes, radii)
        object_obstacle = jnp.min(
            jax.vmap(
                lambda v: planar_collision.shape_polygon_distance(segment.shape, T_world_object, v)
            )(segment.obstacles)
        )
    pairwise = jax.vmap(
        lambda axes_a, radii_a: jax.vmap(
            lambda axes_b, radii_b: _capsule_sets_distance(axes_a, radii_a, axes_b, radii_b)
        )(axes, radii)
    )(axes, radii)
    agent_clearance = jnp.where(jnp.eye(n, dtype=bool), inf, pairwise)
    return excess, object_clearance, obstacle_clearance, agent_clearance, object_obstacle


def fingertip_turn_residuals(
    tip_poses: Array, q: Array, X: Array, modes: Array, tip_radius: Array
) -> tuple[Array, Array]:
    """Two per-step residuals of the fingertip's turn that the joint-step bound cannot
    see, each (K, n), rad, >= 0, indexed by the step's column of ``X``.

    ``tip_poses`` (K+1, n, 3) and ``q`` (K+1, n, L) are a rollout's fingertip targets
    (world, orientation unwrapped: ``theta_o + phi_rel``) and IK solutions; ``X``, ``modes``
    (n, K) the candidate; ``tip_radius`` (n,) m.

    - **lost turns**: ``2 pi |round((dphi_contact - sum(dq)) / 2 pi)|``. The contact state
      fixes the fingertip's world turn ``dphi_contact`` (unwrapped); the arm turns its
      fingertip by ``sum(dq)`` (planar FK: ``phi = theta_base + sum(q)``). The IK meets an
      orientation only modulo 2 pi, so when a step asks for a turn beyond pi the joints
      may take the short way round (by less than ``max_joint_step``) and the two differ
      by whole turns: the joint motion is then not the motion that realises the contact's
      roll. Rounded to whole turns, the residual is exactly 0 for a consistent step, in
      any dtype, and 2 pi per turn lost.
    - **rolling beyond half a turn**: ``relu(|ds_o| / r_f - pi)`` for a rolling contact.
      Rolling moves the contact point on the fingertip disc by ``ds_f = -ds_o``, i.e.
      ``|ds_o| / r_f`` rad of the disc. Sampled states show that angle only modulo 2 pi
      (``reconfig verify`` wraps it into (-pi, pi]), so a roll beyond half a turn cannot
      be told from a shorter roll the other way and no plan can show it. With consistent
      joints this is implied by ``max_joint_step`` (``|dphi| <= L max_joint_step``) only
      while that product stays below pi; this term keeps the bound for any setting.
    """
    contact_turn = jnp.diff(tip_poses[..., 2], axis=0)  # (K, n)
    joint_turn = jnp.diff(jnp.sum(q, axis=-1), axis=0)
    two_pi = 2.0 * math.pi
    lost_turns = two_pi * jnp.abs(jnp.round((contact_turn - joint_turn) / two_pi))
    rolled = jnp.where(modes.T == ROLL, jnp.abs(X.T), 0.0) / tip_radius[None]
    return lost_turns, jax.nn.relu(rolled - math.pi)


def rollout(
    segment: Segment,
    contacts: planar_contact.ContactState,
    q_start: Array,
    X: Array,
    modes: Array,
) -> Rollout:
    """Roll out ``X`` (n, K) and ``modes`` (n, K) from ``contacts`` (fields (n,)) and
    ``q_start`` (n, L) over the segment; see the module docstring."""
    steps = X.shape[1]
    poses = object_poses(segment.T_start, segment.T_end, steps)
    arms = segment.arms

    def place(T, state):
        return jax.vmap(
            lambda r, u, phi: planar_contact.fingertip_pose(
                T, segment.shape, r, planar_contact.ContactState(u, phi)
            )
        )(arms.tip_radius, state.u, state.phi_rel)

    def advance(state, ds, mode):
        return jax.vmap(
            lambda r, u, phi, d, m: planar_contact.advance_contact(
                segment.shape, r, planar_contact.ContactState(u, phi), d, m
            )
        )(arms.tip_radius, state.u, state.phi_rel, ds, mode)

    def solve(tips, q_reference):
        return jax.vmap(planar_arm.inverse_kinematics)(arms, tips, q_reference)

    def step(carry, inputs):
        state, q_previous = carry
        T, ds, mode = inputs
        state = advance(state, ds, mode)
        tips = place(T, state)
        q, reach = solve(tips, q_previous)
        return (state, q), (state, tips, q, reach)

    tips_start = place(poses[0], contacts)
    reach_start = jax.vmap(
        lambda arm, qi, tip: jnp.linalg.norm(planar_arm.tip_pose(arm, qi)[:2] - tip[:2])
    )(arms, q_start, tips_start)
    _, (states, tips, qs, reach) = jax.lax.scan(
        step, (contacts, q_start), (poses[1:], X.T, modes.T)
    )
    states = jax.tree_util.tree_map(
        lambda first, rest: jnp.concatenate([first[None], rest]), contacts, states
    )
    tips = jnp.concatenate([tips_start[None], tips])
    qs = jnp.concatenate([q_start[None], qs])
    reach = jnp.concatenate([reach_start[None], reach])
    residuals = jax.vmap(lambda T, q: step_residuals(segment, T, q))(poses, qs)
    return Rollout(poses, states, tips, qs, reach, *residuals)
