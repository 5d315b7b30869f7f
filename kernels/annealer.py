"""Simulated annealing over relative velocity matrices, one chain (MODEL.md §7).

A chain holds a candidate ``X`` (n, K), its modes (n, K), its energy and the NNLS
weights that warm-start its force checks. A proposal perturbs one agent's block of
``width`` consecutive steps with Gaussian noise and, with probability
``flip_probability`` per entry of the block, redraws the mode (keeping at least
``min_holding`` contacts holding in every step: :func:`kernels.modes.keep_holding`);
Metropolis accepts it with probability ``min(1, exp(-dE / T))``. ``anneal`` runs a fixed
number of iterations (one ``lax.scan``) at the given temperatures and records the energy
after each; the same iterations can be driven from the host, one compiled energy
evaluation at a time (:func:`iteration_keys`, :func:`propose`, :func:`metropolis`: the
spatial planner's ``reconfig.annealing.stepped_block``).

The energy is any function ``energy(X, modes, lambda_start) -> (energy, lambda)``; the
driver closes it over the segment and batches chains with ``vmap``. Shapes and loop
counts are static; temperatures, scales and probabilities are traced.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.modes import MODE_COUNT, ROLL, keep_holding


class Chain(NamedTuple):
    """One annealing chain's state."""

    X: Array  # (n, K) contact advances per step, m (spatial: (n, K, 2))
    modes: Array  # (n, K) int
    energy: Array  # ()
    lam: Array  # (2n,) NNLS weights of the first step, to warm-start
    best_X: Array  # (n, K) best candidate seen
    best_modes: Array  # (n, K)
    best_energy: Array  # ()
    accepted: Array  # () number of accepted proposals


Energy = Callable[[Array, Array, Array], tuple[Array, Array]]


def start_chain(energy: Energy, X: Array, modes: Array, lam: Array) -> Chain:
    """A chain at ``(X, modes)`` with its energy evaluated."""
    e, lam = energy(X, modes, lam)
    return Chain(X, modes, e, lam, X, modes, e, jnp.zeros((), jnp.int32))


def propose(
    key: Array,
    X: Array,
    modes: Array,
    scale: Array,
    flip_probability: Array,
    width: int,
    min_holding: Array | int = 0,
) -> tuple[Array, Array]:
    """Perturb one random agent's block of ``width`` consecutive steps. ``X`` is (n, K)
    (planar: one advance per step) or (n, K, d) (spatial: a d-vector per step); a
    redrawn mode that would leave a step fewer than ``min_holding`` holding contacts is
    not taken."""
    n, K = modes.shape
    k_agent, k_start, k_noise, k_flip, k_mode = jax.random.split(key, 5)
    agent = jax.random.randint(k_agent, (), 0, n)
    first = jax.random.randint(k_start, (), 0, max(K - width, 0) + 1)
    steps = jnp.arange(K)
    block = (
        (jnp.arange(n)[:, None] == agent) & (steps[None] >= first) & (steps[None] < first + width)
    )
    noise = scale * jax.random.normal(k_noise, X.shape, X.dtype)
    block_x = block.reshape(block.shape + (1,) * (X.ndim - 2))
    X_new = jnp.where(block_x, X + noise, X)
    flip = block & (jax.random.uniform(k_flip, modes.shape) < flip_probability)
    redrawn = jax.random.randint(k_mode, modes.shape, 0, MODE_COUNT, dtype=modes.dtype)
    new_modes = jnp.where(flip, redrawn, modes)
    return X_new, keep_holding(new_modes, modes, min_holding, agent_axis=0)


def iteration_keys(key: Array, iterations: int) -> tuple[Array, Array]:
    """(propose keys, accept keys), each (iterations, 2): the keys :func:`anneal` uses
    for each iteration's proposal and Metropolis test."""
    keys = jax.vmap(jax.random.split)(jax.random.split(key, iterations))
    return keys[:, 0], keys[:, 1]


def metropolis(
    chain: Chain, X_new: Array, modes_new: Array, e_new: Array, lam_new: Array, key: Array, T
) -> tuple[Chain, Array]:
    """The Metropolis test of the proposal ``(X_new, modes_new)`` of energy ``e_new`` (and
    NNLS weights ``lam_new``) at temperature ``T``, with ``key``: (the chain after it,
    its energy). A NaN or infinite energy is never accepted."""
    finite = jnp.isfinite(e_new)
    log_u = jnp.log(jax.random.uniform(key, (), chain.energy.dtype))
    accept = finite & (log_u * T < chain.energy - e_new)
    X = jnp.where(accept, X_new, chain.X)
    modes = jnp.where(accept, modes_new, chain.modes)
    e = jnp.where(accept, e_new, chain.energy)
    lam = jnp.where(accept, lam_new, chain.lam)
    better = e < chain.best_energy
    chain = Chain(
        X,
        modes,
        e,
        lam,
        jnp.where(better, X, chain.best_X),
        jnp.where(better, modes, chain.best_modes),
        jnp.where(better, e, chain.best_energy),
        chain.accepted + accept.astype(jnp.int32),
    )
    return chain, e


def anneal(
    energy: Energy,
    chain: Chain,
    key: Array,
    temperatures: Array,
    scales: Array,
    flip_probability: Array,
    width: int = 2,
    min_holding: Array | int = 0,
) -> tuple[Chain, Array]:
    """Run ``len(temperatures)`` Metropolis iterations; returns the chain and its energy
    after each iteration (the trace)."""

    def step(chain: Chain, inputs):
        k_propose, k_accept, T, scale = inputs
        X_new, modes_new = propose(
            k_propose, chain.X, chain.modes, scale, flip_probability, width, min_holding
        )
        e_new, lam_new = energy(X_new, modes_new, chain.lam)
        return metropolis(chain, X_new, modes_new, e_new, lam_new, k_accept, T)

    propose_keys, accept_keys = iteration_keys(key, temperatures.shape[0])
    return jax.lax.scan(step, chain, (propose_keys, accept_keys, temperatures, scales))


def geometric_temperatures(T0: Array, final_ratio: Array, iterations: int) -> Array:
    """(iterations,) temperatures falling geometrically from ``T0`` to ``T0 * final_ratio``."""
    fraction = jnp.arange(iterations, dtype=jnp.result_type(T0)) / max(iterations - 1, 1)
    return T0 * final_ratio**fraction


def initial_temperature(
    energy: Energy,
    chain: Chain,
    key: Array,
    scale: Array,
    flip_probability: Array,
    samples: int = 32,
    acceptance: float = 0.8,
    width: int = 2,
    min_holding: Array | int = 0,
) -> Array:
    """``T_0`` that accepts ``acceptance`` of the uphill moves seen from the start:
    ``-mean(uphill dE) / ln(acceptance)`` over ``samples`` proposals."""

    def delta(k):
        X, modes = propose(k, chain.X, chain.modes, scale, flip_probability, width, min_holding)
        e, _ = energy(X, modes, chain.lam)
        return e - chain.energy

    d = jax.vmap(delta)(jax.random.split(key, samples))
    uphill = jnp.isfinite(d) & (d > 0)
    mean_uphill = jnp.sum(jnp.where(uphill, d, 0.0)) / jnp.maximum(jnp.sum(uphill), 1)
    return jnp.maximum(mean_uphill, jnp.finfo(d.dtype).tiny) / -jnp.log(acceptance)


def replica_exchange(chains: Chain, temperatures: Array, key: Array, offset: int) -> Chain:
    """Parallel tempering's swap move over a batch of chains (leading axis ``R``) that run
    at ``temperatures`` (R,), sorted. Pairs ``(i, i + 1)`` for ``i = offset, offset + 2, ...``
    swap their states with probability ``min(1, exp((E_i - E_j)(1/T_i - 1/T_j)))``, which
    keeps every replica's Boltzmann distribution stationary; alternate ``offset`` 0 and 1.
    The best-so-far fields stay with their chain."""
    R = temperatures.shape[0]
    index = jnp.arange(R)
    is_left = ((index - offset) % 2 == 0) & (index + 1 < R)
    partner = jnp.where(
        is_left, index + 1, jnp.where(((index - offset) % 2 == 1) & (index >= 1), index - 1, index)
    )
    beta = 1.0 / temperatures
    log_ratio = (chains.energy - chains.energy[partner]) * (beta - beta[partner])
    u = jax.random.uniform(key, (R,), chains.energy.dtype)
    # One decision per pair, made by its left member and shared with the right one.
    left = jnp.where(is_left, index, partner)
    swap = (jnp.log(u[left]) < log_ratio[left]) & (partner != index)
    swap = swap & jnp.isfinite(chains.energy[partner])
    source = jnp.where(swap, partner, index)

    def take(field):
        return field[source]

    return chains._replace(
        X=take(chains.X),
        modes=take(chains.modes),
        energy=take(chains.energy),
        lam=take(chains.lam),
    )


def random_selection(
    energy: Energy,
    key: Array,
    shape: tuple[int, ...],
    draws: int,
    scale: Array,
    lam: Array,
    min_holding: Array | int = 0,
) -> tuple[Array, Array, Array, Array]:
    """The prior art's baseline: the best of ``draws`` random candidates (``X`` Gaussian of
    standard deviation ``scale``, modes uniform; a step left fewer than ``min_holding``
    holding contacts rolls everywhere). Returns ``(X, modes, energy, energies)``."""
    k_x, k_m = jax.random.split(key)
    X = scale * jax.random.normal(k_x, (draws, *shape), jnp.result_type(scale, float))
    modes = jax.random.randint(k_m, (draws, *shape[:2]), 0, MODE_COUNT)
    modes = keep_holding(modes, jnp.full_like(modes, ROLL), min_holding, agent_axis=1)

    def one(_, inputs):
        x, m = inputs
        e, _ = energy(x, m, lam)
        return None, jnp.where(jnp.isfinite(e), e, jnp.inf)

    _, energies = jax.lax.scan(one, None, (X, modes))
    best = jnp.argmin(energies)
    return X[best], modes[best], energies[best], energies
