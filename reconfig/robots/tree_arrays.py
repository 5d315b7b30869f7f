"""A :class:`~reconfig.robots.urdf_tree.RobotTree` as the tree kernel's inputs."""

from __future__ import annotations

import jax.numpy as jnp

from kernels.spatial.robot_tree import FIXED, PRISMATIC, REVOLUTE, TreeArrays, TreeStructure
from reconfig.robots.urdf_tree import RobotTree

KIND = {"fixed": FIXED, "revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}


def tree_structure(tree: RobotTree) -> TreeStructure:
    """The static, hashable part (parents, joint kinds, driving entries of q)."""
    return TreeStructure(
        parents=tuple(tree.parents),
        kinds=tuple(KIND[t] for t in tree.joint_types),
        joint_index=tuple(tree.joint_index),
    )


def tree_arrays(tree: RobotTree, dtype=None) -> TreeArrays:
    """The array part, cast to ``dtype`` (default: jnp's float)."""
    dtype = jnp.result_type(float) if dtype is None else dtype
    return TreeArrays(
        origins=jnp.asarray(tree.origins, dtype),
        axes=jnp.asarray(tree.axes, dtype),
        multipliers=jnp.asarray(tree.multipliers, dtype),
        offsets=jnp.asarray(tree.offsets, dtype),
    )
