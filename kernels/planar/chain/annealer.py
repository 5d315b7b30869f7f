"""Simulated annealing of many chains in one kernel, chains on the minor axis (MODEL.md §7).

The fast counterpart of ``kernels.annealer`` (one chain, batched by ``vmap``): the same
proposal (one agent's block of ``width`` consecutive steps gets Gaussian noise, each
entry of the block redraws its mode with probability ``flip_probability``, keeping at
least ``min_holding`` contacts holding in every step), Metropolis
acceptance and best-so-far bookkeeping, but over ``C`` chains at once with
``chain_energy``'s layout, and random numbers from ``counter_rng`` (a pure function of
the seed, the iteration and the chain: same seed, same result).

``anneal_block`` fuses a fixed number of iterations (one loop); temperatures and
proposal scales are traced arrays, so a new schedule or weight does not recompile.
A chain's temperature at an iteration is ``temperatures[iteration] * ladder[chain]``:
a ladder of ones is plain annealing, a geometric ladder is parallel tempering (with
:func:`replica_exchange` between blocks), zeros are greedy descent.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels import counter_rng
from kernels.energy_weights import EnergyWeights
from kernels.modes import MODE_COUNT, ROLL, keep_holding
from kernels.planar.chain import energy as chain_energy
from kernels.planar.chain.energy import ChainProblem

# Random streams of one iteration (each its own seed; the counter is the chain).
_AGENT, _FIRST, _ACCEPT, _NOISE, _FLIP, _MODE = range(6)
_PER_ENTRY = 8  # stream stride per block entry for the noise, flip and mode streams


class ChainState(NamedTuple):
    """Every chain's state; candidates are (K, n, C), scalars (C,)."""

    X: Array
    modes: Array  # int32
    energy: Array
    lam: Array  # (K+1, 2n, C) NNLS weights at every step, to warm-start
    best_X: Array
    best_modes: Array
    best_energy: Array
    accepted: Array  # int32, accepted proposals
    nonfinite: Array  # int32, proposals whose energy was NaN or infinite (never accepted)


class EnergyOptions(NamedTuple):
    """Static accuracy settings of the energy (changing them recompiles)."""

    force_iterations: int = 10
    clearance_iterations: int = 12
    substeps: int = 1


def evaluate(problem, weights, X, modes, lam, options: EnergyOptions) -> chain_energy.ChainTerms:
    return chain_energy.chain_energy(problem, weights, X, modes, lam, *options)


def start(problem, weights, X, modes, lam, options: EnergyOptions) -> ChainState:
    """Chains at ``X``, ``modes`` (K, n, C) with their energies evaluated."""
    terms = evaluate(problem, weights, X, modes, lam, options)
    energy = jnp.where(jnp.isfinite(terms.energy), terms.energy, jnp.inf)
    zero = jnp.zeros(energy.shape, jnp.int32)
    return ChainState(X, modes, energy, terms.lam, X, modes, energy, zero, zero)


def _stream(seed: Array, iteration: Array, stream: int) -> Array:
    return counter_rng.bits(counter_rng.bits(seed, iteration), stream)


def propose(
    seed: Array,
    iteration: Array,
    X: Array,
    modes: Array,
    scale: Array,
    flip_probability: Array,
    width: int,
    min_holding: Array | int = 0,
) -> tuple[Array, Array]:
    """Every chain's proposal at ``iteration``: perturb one random agent's block of
    ``width`` steps by ``scale`` (m) Gaussian noise, flipping modes at random (a flip
    that would leave a step fewer than ``min_holding`` holding contacts is not taken)."""
    K, n, C = X.shape
    width = min(width, K)
    chain = jnp.arange(C, dtype=jnp.uint32)
    agent = counter_rng.integers(_stream(seed, iteration, _AGENT), chain, n)
    first = counter_rng.integers(_stream(seed, iteration, _FIRST), chain, K - width + 1)
    steps = jnp.arange(K)[:, None]
    noise = jnp.zeros((K, C), X.dtype)
    flip = jnp.zeros((K, C), bool)
    redrawn = jnp.zeros((K, C), modes.dtype)
    for j in range(width):
        here = steps == first[None] + j
        offset = _PER_ENTRY * (j + 1)
        z = counter_rng.normal(_stream(seed, iteration, _NOISE + offset), chain, X.dtype)
        u = counter_rng.uniform(_stream(seed, iteration, _FLIP + offset), chain, X.dtype)
        m = counter_rng.integers(_stream(seed, iteration, _MODE + offset), chain, MODE_COUNT)
        noise = jnp.where(here, z[None], noise)
        flip = jnp.where(here, (u < flip_probability)[None], flip)
        redrawn = jnp.where(here, m.astype(modes.dtype)[None], redrawn)
    mine = (jnp.arange(n)[:, None] == agent[None])[None]  # (1, n, C)
    X_new = X + jnp.where(mine, scale * noise[:, None], 0.0)
    modes_new = jnp.where(mine & flip[:, None], redrawn[:, None], modes)
    return X_new, keep_holding(modes_new, modes, min_holding, agent_axis=1)


def anneal_block(
    problem: ChainProblem,
    weights: EnergyWeights,
    state: ChainState,
    seed: Array,
    first_iteration: Array,
    temperatures: Array,
    ladder: Array,
    scales: Array,
    flip_probability: Array,
    min_holding: Array,
    width: int,
    options: EnergyOptions,
    active: Array | None = None,
) -> tuple[ChainState, Array]:
    """``len(temperatures)`` Metropolis iterations of every chain, or only the first
    ``active`` of them (a traced count: the same executable runs a block's first
    iteration alone, as the ``T_0`` calibration does). ``temperatures`` and ``scales``
    (B,) are per iteration, ``ladder`` (C,) per chain. Returns the state and the trace:
    every chain's energy after each iteration, (B, C), the last one repeated after
    ``active``."""

    def step(state: ChainState, inputs):
        iteration, T, scale = inputs
        X_new, modes_new = propose(
            seed, iteration, state.X, state.modes, scale, flip_probability, width, min_holding
        )
        terms = evaluate(problem, weights, X_new, modes_new, state.lam, options)
        e_new = terms.energy
        u = counter_rng.uniform(_stream(seed, iteration, _ACCEPT), jnp.arange(e_new.shape[0]))
        # Metropolis: accept when u < exp(-(e_new - e) / T); T = 0 accepts only descents.
        accept = jnp.isfinite(e_new) & (
            jnp.log(u).astype(e_new.dtype) * (T * ladder) < state.energy - e_new
        )
        X = jnp.where(accept[None, None], X_new, state.X)
        modes = jnp.where(accept[None, None], modes_new, state.modes)
        energy = jnp.where(accept, e_new, state.energy)
        lam = jnp.where(accept[None, None], terms.lam, state.lam)
        better = energy < state.best_energy
        state = ChainState(
            X,
            modes,
            energy,
            lam,
            jnp.where(better[None, None], X, state.best_X),
            jnp.where(better[None, None], modes, state.best_modes),
            jnp.where(better, energy, state.best_energy),
            state.accepted + accept.astype(jnp.int32),
            state.nonfinite + (~jnp.isfinite(e_new)).astype(jnp.int32),
        )
        return state, energy

    B = temperatures.shape[0]
    iterations = first_iteration + jnp.arange(B, dtype=jnp.int32)
    if active is None:
        return jax.lax.scan(step, state, (iterations, temperatures, scales))

    def body(i, carry):
        state, trace = carry
        state, energy = step(state, (iterations[i], temperatures[i], scales[i]))
        return state, trace.at[i].set(energy)

    trace = jnp.zeros((B,) + state.energy.shape, state.energy.dtype)
    state, trace = jax.lax.fori_loop(0, jnp.minimum(active, B), body, (state, trace))
    ran = jnp.arange(B)[:, None] < active
    return state, jnp.where(ran, trace, state.energy[None])


def exchange_partners(chains: int, rungs: int, offset: int) -> np.ndarray:
    """Static partner index of each chain for a replica-exchange sweep: chains are
    ``chains // rungs`` groups of ``rungs`` consecutive temperatures; within a group the
    pairs ``(r, r + 1)`` with ``r = offset, offset + 2, ...`` are candidates to swap."""
    index = np.arange(chains)
    rung = index % rungs
    left = ((rung - offset) % 2 == 0) & (rung + 1 < rungs)
    right = ((rung - offset) % 2 == 1) & (rung >= 1)
    return np.where(left, index + 1, np.where(right, index - 1, index))


def replica_exchange(
    state: ChainState, temperatures: Array, partner: Array, seed: Array, sweep: Array
) -> ChainState:
    """Parallel tempering's swap move: each candidate pair swaps states with probability
    ``min(1, exp((E_i - E_j)(1/T_i - 1/T_j)))`` (keeps every rung's Boltzmann distribution
    stationary). ``temperatures`` (C,) are the chains' current ones; best-so-far fields
    stay with their chain."""
    return replica_exchange_swaps(state, temperatures, partner, seed, sweep)[0]


def replica_exchange_swaps(
    state: ChainState, temperatures: Array, partner: Array, seed: Array, sweep: Array
) -> tuple[ChainState, Array]:
    """:func:`replica_exchange` and which chains swapped, (C,) bool (both of a pair)."""
    C = state.energy.shape[0]
    index = jnp.arange(C)
    beta = 1.0 / temperatures
    log_ratio = (state.energy - state.energy[partner]) * (beta - beta[partner])
    u = counter_rng.uniform(counter_rng.bits(seed, 0x7FFFFFFF - sweep), index)
    left = jnp.minimum(index, partner)  # one decision per pair, made by its left member
    swap = (jnp.log(u[left]) < log_ratio[left]) & (partner != index)
    swap = swap & jnp.isfinite(state.energy) & jnp.isfinite(state.energy[partner])
    source = jnp.where(swap, partner, index)
    swapped = state._replace(
        X=state.X[:, :, source],
        modes=state.modes[:, :, source],
        energy=state.energy[source],
        lam=state.lam[:, :, source],
    )
    return swapped, swap


def random_candidates(
    seed: Array,
    draw: Array,
    shape: tuple[int, int, int],
    scale: Array,
    dtype,
    min_holding: Array | int = 0,
):
    """Random candidates for random selection: ``X`` Gaussian of standard deviation
    ``scale`` (m), modes uniform (a step left fewer than ``min_holding`` holding contacts
    rolls everywhere); ``shape`` is (K, n, C) and ``draw`` numbers the batch."""
    K, n, C = shape
    counter = jnp.arange(K * n * C, dtype=jnp.uint32).reshape(K, n, C)
    X = scale * counter_rng.normal(counter_rng.bits(seed, 2 * draw), counter, dtype)
    modes = counter_rng.integers(counter_rng.bits(seed, 2 * draw + 1), counter, MODE_COUNT)
    return X, keep_holding(modes, jnp.full_like(modes, ROLL), min_holding, agent_axis=1)
