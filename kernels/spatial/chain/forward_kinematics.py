"""Forward kinematics of a robot tree with the states on trailing axes: the chain-minor
form of ``kernels.spatial.robot_tree.link_poses`` (its definition and its test).

A joint's motion is written out so that only its angle varies over the batch: a revolute
joint's local rotation ``origin_R (I + sin(theta) K + (1 - cos(theta)) K^2)`` is
``A + sin(theta) B + (1 - cos(theta)) C`` with the shared products ``A = origin_R``,
``B = origin_R K``, ``C = origin_R K^2``. Links whose whole path from the root is fixed
(a robot's base) keep frames without a batch. Units m, rad; world frame (the root is at
the world origin, as in ``kernels.spatial.robots.link_poses``).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from kernels.lie import se3
from kernels.spatial.chain import vectors as v
from kernels.spatial.robot_tree import PRISMATIC, REVOLUTE, TreeArrays, TreeStructure


def link_frames(
    structure: TreeStructure, arrays: TreeArrays, q: Array
) -> list[tuple[Array, Array]]:
    """Every link's world frame ``(R (3, 3, *batch), p (3, *batch))`` at the joint
    values ``q`` (J, *batch) (a link fixed to the root: ``(3, 3)`` and ``(3,)``)."""
    nb = q.ndim - 1
    dtype = arrays.axes.dtype
    frames: list[tuple[Array, Array]] = []
    batched: list[bool] = []
    for i, (parent, kind, k) in enumerate(
        zip(structure.parents, structure.kinds, structure.joint_index, strict=True)
    ):
        if parent < 0:
            frames.append((jnp.eye(3, dtype=dtype), jnp.zeros(3, dtype)))
            batched.append(False)
            continue
        origin_R, origin_p = arrays.origins[i, :3, :3], arrays.origins[i, :3, 3]
        R_parent, p_parent = frames[parent]
        moving = kind in (REVOLUTE, PRISMATIC) and k >= 0
        if not moving and not batched[parent]:
            frames.append((R_parent @ origin_R, R_parent @ origin_p + p_parent))
            batched.append(False)
            continue
        local_p = v.lift(origin_p, nb)
        if kind == REVOLUTE and k >= 0:
            theta = arrays.multipliers[i] * q[k] + arrays.offsets[i]
            K = se3.hat(arrays.axes[i])
            B = origin_R @ K
            local_R = (
                v.lift(origin_R, nb)
                + jnp.sin(theta) * v.lift(B, nb)
                + (1.0 - jnp.cos(theta)) * v.lift(B @ K, nb)
            )
        elif kind == PRISMATIC and k >= 0:
            theta = arrays.multipliers[i] * q[k] + arrays.offsets[i]
            local_R = v.lift(origin_R, nb)
            local_p = local_p + v.lift(origin_R @ arrays.axes[i], nb) * theta
        else:
            local_R = v.lift(origin_R, nb)
        R_up = R_parent if batched[parent] else v.lift(R_parent, nb)
        p_up = p_parent if batched[parent] else v.lift(p_parent, nb)
        frames.append((v.matmul(R_up, local_R), v.matvec(R_up, local_p) + p_up))
        batched.append(True)
    return frames


def stacked_frames(frames, links: tuple[int, ...], batch: tuple[int, ...]):
    """``(R (3, 3, N, *batch), p (3, N, *batch))``: the frames of ``links`` (N,) stacked
    on a new axis after the components, each broadcast to the ``batch`` shape."""
    nb = len(batch)
    R = [jnp.broadcast_to(v.lift(frames[i][0], nb - frames[i][0].ndim + 2), (3, 3, *batch))
         for i in links]  # fmt: skip
    p = [jnp.broadcast_to(v.lift(frames[i][1], nb - frames[i][1].ndim + 1), (3, *batch))
         for i in links]  # fmt: skip
    return jnp.stack(R, axis=2), jnp.stack(p, axis=1)
