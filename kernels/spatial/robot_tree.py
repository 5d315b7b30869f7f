"""Forward kinematics of a robot's kinematic tree (URDF joints); its Jacobians are
``kernels.spatial.robots``' (analytic, per fingertip).

A tree of ``L`` links in tree order (every parent before its children, link 0 the root)
is split in two:

- :class:`TreeStructure`, static and hashable: each link's parent and joint type, and
  the entry of ``q`` that drives its joint. Functions close over it, so ``jax.jit``
  unrolls the tree once per robot;
- :class:`TreeArrays`, arrays: each joint's origin in its parent link's frame (4x4),
  unit axis, and mimic multiplier and offset.

Link ``i``'s pose is ``T_world_i = T_world_parent(i) @ origin_i @ M_i(q)``, with
``M_i`` a rotation by ``theta = multiplier_i q[k_i] + offset_i`` rad about ``axis_i``
(revolute, continuous), a translation by ``theta`` m along it (prismatic), or the
identity (fixed). The root is at the robot's ``base`` pose ``(x, y, z, qw, qx, qy, qz)``.
SI units, world frame; dtype-preserving; one configuration per call (batch with vmap).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from kernels.lie import se3

FIXED, REVOLUTE, PRISMATIC = 0, 1, 2
"""Joint kinds (a continuous joint is revolute without limits)."""


class TreeStructure(NamedTuple):
    """The static part of a tree: tuples of Python ints, one entry per link."""

    parents: tuple[int, ...]  # -1 for the root
    kinds: tuple[int, ...]  # FIXED, REVOLUTE or PRISMATIC
    joint_index: tuple[int, ...]  # entry of q driving the joint; -1 when fixed


class TreeArrays(NamedTuple):
    """The array part of a tree (L links)."""

    origins: Array  # (L, 4, 4) joint origin in the parent link's frame
    axes: Array  # (L, 3) unit joint axes in the joint frame
    multipliers: Array  # (L,)
    offsets: Array  # (L,) rad or m


def axis_rotation(axis: Array, angle: Array) -> Array:
    """(3, 3) rotation by ``angle`` rad about unit ``axis`` (Rodrigues)."""
    K = se3.hat(axis)
    return jnp.eye(3, dtype=axis.dtype) + jnp.sin(angle) * K + (1 - jnp.cos(angle)) * (K @ K)


def _rotate(A: Array, B: Array) -> Array:
    """``A @ B`` for 3 x 3 ``A`` and 3 x k ``B``, as a broadcast sum: under ``vmap`` a
    batched ``dot`` of tiny matrices costs about twice as much on a CPU."""
    return jnp.sum(A[:, :, None] * B[None, :, :], axis=1)


def link_poses(structure: TreeStructure, arrays: TreeArrays, base: Array, q: Array) -> Array:
    """(L, 4, 4) world pose of every link at joint vector ``q`` (n,).

    Composed as rotations and translations (``T_parent @ origin @ M``: a revolute
    joint's motion only turns, a prismatic one's only shifts along its axis)."""
    root = se3.matrix(base)
    rotations, positions = [], []
    for i, (parent, kind, k) in enumerate(
        zip(structure.parents, structure.kinds, structure.joint_index, strict=True)
    ):
        if parent < 0:
            rotations.append(root[:3, :3])
            positions.append(root[:3, 3])
            continue
        theta = (
            arrays.multipliers[i] * q[k] + arrays.offsets[i]
            if k >= 0
            else jnp.zeros((), arrays.axes.dtype)
        )
        origin_R, origin_p = arrays.origins[i, :3, :3], arrays.origins[i, :3, 3]
        if kind == REVOLUTE:
            local_R = _rotate(origin_R, axis_rotation(arrays.axes[i], theta))
            local_p = origin_p
        elif kind == PRISMATIC:
            local_R = origin_R
            local_p = origin_p + origin_R @ (arrays.axes[i] * theta)
        else:
            local_R, local_p = origin_R, origin_p
        R_parent = rotations[parent]
        rotations.append(_rotate(R_parent, local_R))
        positions.append(R_parent @ local_p + positions[parent])
    top = jnp.concatenate([jnp.stack(rotations), jnp.stack(positions)[:, :, None]], axis=2)
    bottom = jnp.broadcast_to(
        jnp.array([0.0, 0.0, 0.0, 1.0], arrays.axes.dtype), (len(rotations), 1, 4)
    )
    return jnp.concatenate([top, bottom], axis=1)


def link_point(
    structure: TreeStructure, arrays: TreeArrays, base: Array, q: Array, link: int, point: Array
) -> Array:
    """(3,) world position of ``point`` (3,) m, given in link ``link``'s frame."""
    T = link_poses(structure, arrays, base, q)[link]
    return T[:3, :3] @ point + T[:3, 3]


def link_points(
    structure: TreeStructure,
    arrays: TreeArrays,
    base: Array,
    q: Array,
    links: tuple[int, ...],
    points: Array,
) -> Array:
    """(T, 3) world positions of ``points`` (T, 3) m, point ``t`` in link ``links[t]``'s
    frame."""
    poses = link_poses(structure, arrays, base, q)
    return jnp.stack(
        [poses[link, :3, :3] @ points[t] + poses[link, :3, 3] for t, link in enumerate(links)]
    )
