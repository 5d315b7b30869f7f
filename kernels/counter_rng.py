"""A counter-based random generator for kernels: an integer hash of (seed, counter).

``jax.random`` (threefry) costs far more than the rest of an annealing step on a CPU
(PERFORMANCE.md: about 1e8 numbers/s, the straightforward kernel's bottleneck). Here a
random number is a pure function of a 32-bit seed and a 32-bit counter, hashed by two
rounds of the ``lowbias32`` integer finaliser (Wellons, "Prospecting for hash
functions", 2018): a handful of integer operations per number, vectorised with the
chains. Not cryptographic; plenty for Metropolis sampling. Same seed and counter, same
number, on every backend.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

_GOLDEN = 0x9E3779B9


def _lowbias32(x: Array) -> Array:
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x7FEB352D)
    x = x ^ (x >> 15)
    x = x * jnp.uint32(0x846CA68B)
    return x ^ (x >> 16)


def bits(seed: Array, counter: Array) -> Array:
    """uint32 hash of ``seed`` and ``counter`` (broadcast together)."""
    seed = jnp.asarray(seed).astype(jnp.uint32)
    counter = jnp.asarray(counter).astype(jnp.uint32)
    return _lowbias32(_lowbias32(seed * jnp.uint32(_GOLDEN) + counter) ^ seed)


def uniform(seed: Array, counter: Array, dtype=jnp.float32) -> Array:
    """Uniform on ``(0, 1)`` (never 0, so ``log`` is safe): the top 24 bits, centred."""
    top = (bits(seed, counter) >> 8).astype(dtype)
    return (top + 0.5) * (1.0 / 16777216.0)


def normal(seed: Array, counter: Array, dtype=jnp.float32) -> Array:
    """Standard normal by Box-Muller from the uniforms at ``2 counter`` and ``2 counter + 1``."""
    counter = jnp.asarray(counter).astype(jnp.uint32)
    u1 = uniform(seed, 2 * counter, dtype)
    u2 = uniform(seed, 2 * counter + 1, dtype)
    return jnp.sqrt(-2.0 * jnp.log(u1)) * jnp.cos((2.0 * jnp.pi) * u2)


def integers(seed: Array, counter: Array, high: Array) -> Array:
    """Integers uniform on ``[0, high)`` (int32) by scaling a uniform (bias below 2^-24)."""
    u = uniform(seed, counter, jnp.float32)
    return jnp.minimum((u * high).astype(jnp.int32), jnp.asarray(high, jnp.int32) - 1)
