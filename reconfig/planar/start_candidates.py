"""Starting candidates for the annealer's chains besides "every contact fixed".

With every contact fixed, the fingertips ride along with the object: over a turn of the
object the arms must swing round with it. The opposite extreme keeps every fingertip
where it is in the world: each contact rolls so that the object's outward normal at the
contact keeps its world direction, as a finger pressing on a turning object from a still
hand would. Half of the chains start there (see ``LocalPlanner``); the annealing then
searches between and around the two.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from kernels.planar import shapes as planar_shapes

SAMPLES = 2048  # boundary samples, evenly spaced in arc length
ARC_WEIGHT = 1.0  # rad per m: among equal normals (flat edges), prefer the nearest point


def _samples(shape):
    perimeter = planar_shapes.perimeter(shape)
    s = jnp.arange(SAMPLES) * perimeter / SAMPLES
    u = jax.vmap(lambda si: planar_shapes.parameter_at_arc_length(shape, si))(s)
    normals = jax.vmap(lambda ui: planar_shapes.boundary(shape, ui).normal)(u)
    return perimeter, s, jnp.arctan2(normals[:, 1], normals[:, 0])


_SAMPLES = jax.jit(_samples)


def world_still_rolling(shape, poses: np.ndarray, u_start: np.ndarray) -> np.ndarray:
    """(n, K) contact advances (m, along the object boundary) that keep each contact's
    normal at its start direction in the world while the object moves through ``poses``
    (K+1, 3); ``u_start`` (n,) the contacts' boundary parameters at ``poses[0]``."""
    perimeter, s, angles = (np.asarray(a, np.float64) for a in _SAMPLES(shape))
    poses = np.asarray(poses, np.float64)
    n, K = len(u_start), len(poses) - 1
    X = np.zeros((n, K))
    for i, u0 in enumerate(np.asarray(u_start, np.float64)):
        s_now = float(planar_shapes.arc_length(shape, jnp.asarray(u0))) % perimeter
        normal = planar_shapes.boundary(shape, jnp.asarray(u0)).normal
        world = poses[0, 2] + float(np.arctan2(normal[1], normal[0]))
        for k in range(1, K + 1):
            wanted = world - poses[k, 2]
            turn = np.abs(np.angle(np.exp(1j * (angles - wanted))))
            offset = (s - s_now + perimeter / 2) % perimeter - perimeter / 2
            j = int(np.argmin(turn + ARC_WEIGHT * np.abs(offset)))
            X[i, k - 1] = offset[j]
            s_now = (s_now + offset[j]) % perimeter
    return X
