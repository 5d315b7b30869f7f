"""Inverse kinematics of several fingertips on one robot tree, together.

The fingertips of a hand on an arm share the arm's joints, so they are placed by one
damped least squares over the whole joint vector (MODEL.md §9):

    e = stack_t (target_t - p_t(q)),   J = stack_t d p_t / d q     (3T, n)
    q <- clip(q + J^T (J J^T + lambda^2 I)^-1 e, lower, upper)

with ``p_t`` the world position of point ``t`` (a fingertip centre) on its link, warm
started from ``q0`` (the last step's joints), for a fixed number of iterations (static:
jit- and vmap-friendly). Positions only: a spherical fingertip's contact does not depend
on its orientation. SI units, world frame.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.spatial import robot_tree
from kernels.spatial.robot_tree import TreeArrays, TreeStructure


class TipsIK(NamedTuple):
    q: Array  # (n,) joints
    miss: Array  # (T,) m, distance of each point from its target at q


def solve_tips(
    structure: TreeStructure,
    arrays: TreeArrays,
    base: Array,
    q0: Array,
    links: tuple[int, ...],
    points: Array,
    targets: Array,
    lower: Array,
    upper: Array,
    iterations: int = 30,
    damping: float = 1e-3,
) -> TipsIK:
    """Joints placing every point (T, 3) on link ``links[t]`` at ``targets`` (T, 3),
    within ``[lower, upper]`` (n,), from ``q0``; ``damping`` is lambda (m)."""

    def positions(q):
        return robot_tree.link_points(structure, arrays, base, q, links, points).reshape(-1)

    goal = targets.reshape(-1)
    eye = jnp.eye(goal.shape[0], dtype=q0.dtype)

    def step(_, q):
        e = goal - positions(q)
        J = jax.jacfwd(positions)(q)
        dq = J.T @ jnp.linalg.solve(J @ J.T + damping**2 * eye, e)
        return jnp.clip(q + dq, lower, upper)

    q = jax.lax.fori_loop(0, iterations, step, jnp.clip(q0, lower, upper))
    miss = jnp.linalg.norm(
        robot_tree.link_points(structure, arrays, base, q, links, points) - targets, axis=1
    )
    return TipsIK(q=q, miss=miss)
