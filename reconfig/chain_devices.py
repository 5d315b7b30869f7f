"""Annealing chains split over every JAX device (dimension free).

Each chain's arithmetic is independent of the others'. The planar chain kernel gives
the same numbers bit for bit on any device count (``tests/app/test_devices.py``: the
same seed, the same plan); the spatial kernel's energies agree to rounding (about 1e-11
relative: XLA compiles a half batch's small matrix products differently,
``tests/spatial/test_spatial_devices.py``), so a seed's spatial plan can differ where a
Metropolis test falls within that of its threshold. On a CPU, JAX shows one device
unless ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` is set before it starts
(``reconfig`` commands set it to the core count: ``reconfig.app.runtime.use_every_core``).
The planar chain kernel keeps its chains on the last axis, the spatial kernel
(``vmap``) on the first.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def chain_mesh(chains: int, devices=None):
    """A one-axis device mesh ("chains") over ``devices`` (default every JAX device) when
    the chains split evenly over them, else None (one device)."""
    devices = jax.devices() if devices is None else list(devices)
    if len(devices) == 1 or chains % len(devices):
        return None
    return Mesh(np.array(devices), ("chains",))


class ChainDevices:
    """Where a planner's arrays live: chain arrays split along their chain axis
    (``chain_axis`` 0 or -1) over :func:`chain_mesh`, the rest copied to every device;
    both no-ops on one device. Applied to every argument before each compiled call, so
    the executables always see the layout they were compiled for."""

    def __init__(self, chains: int, chain_axis: int, devices=None):
        if chain_axis not in (0, -1):
            raise ValueError(f"chain_axis must be 0 or -1, got {chain_axis}")
        self.mesh = chain_mesh(chains, devices)
        self.chain_axis = chain_axis
        self._shardings: dict[int, NamedSharding] = {}  # by array rank

    @property
    def count(self) -> int:
        """How many devices the chains are split over."""
        return 1 if self.mesh is None else self.mesh.devices.size

    def by_chain(self, tree):
        """``tree``'s arrays split along their chain axis over every device (an array
        already split so is passed as it is: the planners call this on every argument
        of every call)."""
        if self.mesh is None:
            return tree
        return jax.tree_util.tree_map(self._split, tree)

    def replicated(self, tree):
        """``tree`` copied to every device."""
        if self.mesh is None:
            return tree
        sharding = NamedSharding(self.mesh, PartitionSpec())
        return jax.tree_util.tree_map(lambda x: _placed(x, sharding), tree)

    def _split(self, x):
        ndim = np.ndim(x)
        sharding = self._shardings.get(ndim)
        if sharding is None:
            rest = [None] * (ndim - 1)
            spec = ["chains", *rest] if self.chain_axis == 0 else [*rest, "chains"]
            sharding = self._shardings[ndim] = NamedSharding(self.mesh, PartitionSpec(*spec))
        return _placed(x, sharding)


def _placed(x, sharding):
    """``x`` on ``sharding``: as it is when it is there already."""
    if isinstance(x, jax.Array) and x.sharding == sharding:
        return x
    return jax.device_put(jnp.asarray(x), sharding)
