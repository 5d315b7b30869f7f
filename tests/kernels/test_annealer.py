"""The annealing kernel: Metropolis correctness, determinism, no recompiles, NaN safety,
and better than random selection at equal evaluations."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels import annealer

TARGET = jnp.asarray([[0.01, -0.02, 0.03, 0.0], [0.02, 0.02, -0.01, 0.01]])


def toy_energy(X, modes, lam):
    """Quadratic in X around TARGET, plus a cost per non-rolling mode (roll = 1)."""
    return 1e4 * jnp.sum((X - TARGET) ** 2) + 0.5 * jnp.sum(modes != 1), lam


@partial(jax.jit, static_argnames=("energy", "iterations"))
def run(energy, key, T0, iterations, scale=0.01, flip=0.1):
    chain = annealer.start_chain(energy, jnp.zeros((2, 4)), jnp.zeros((2, 4), int), jnp.zeros(4))
    temperatures = annealer.geometric_temperatures(T0, 1e-3, iterations)
    scales = scale * jnp.sqrt(temperatures / T0)
    return annealer.anneal(energy, chain, key, temperatures, scales, flip)


def test_metropolis_samples_the_boltzmann_distribution():
    """With an energy of the mode alone and uniform mode redraws (a symmetric proposal),
    the chain's long-run mode frequencies are exp(-E/T) / Z."""
    levels = jnp.asarray([0.0, 0.4, 1.0])

    def energy(X, modes, lam):
        return levels[modes[0, 0]], lam

    chain = annealer.start_chain(energy, jnp.zeros((1, 1)), jnp.zeros((1, 1), int), jnp.zeros(2))
    T = 0.5
    iterations = 40_000
    temps = jnp.full(iterations, T)
    _, trace = jax.jit(partial(annealer.anneal, energy, width=1))(
        chain, jax.random.key(3), temps, jnp.zeros(iterations), 1.0
    )
    counts = np.array([np.mean(np.isclose(np.asarray(trace), e)) for e in np.asarray(levels)])
    expected = np.exp(-np.asarray(levels) / T)
    np.testing.assert_allclose(counts, expected / expected.sum(), atol=0.02)


def test_same_seed_same_result_and_other_seed_differs():
    a, trace_a = run(toy_energy, jax.random.key(0), 1.0, 300)
    b, trace_b = run(toy_energy, jax.random.key(0), 1.0, 300)
    c, _ = run(toy_energy, jax.random.key(1), 1.0, 300)
    np.testing.assert_array_equal(trace_a, trace_b)
    np.testing.assert_array_equal(a.best_X, b.best_X)
    assert not np.array_equal(a.best_X, c.best_X)


def test_changing_temperatures_does_not_recompile():
    traces = []

    def counting_energy(X, modes, lam):
        traces.append(1)
        return toy_energy(X, modes, lam)

    for T0 in (0.5, 1.0, 2.0):
        run(counting_energy, jax.random.key(0), T0, 50)
    first = len(traces)
    assert first > 0
    for T0 in (3.0, 7.0):
        run(counting_energy, jax.random.key(0), T0, 50)
    assert len(traces) == first


def test_greedy_never_goes_uphill_and_best_is_tracked():
    chain = annealer.start_chain(
        toy_energy, jnp.zeros((2, 4)), jnp.zeros((2, 4), int), jnp.zeros(4)
    )
    zeros = jnp.zeros(200)
    final, trace = annealer.anneal(
        toy_energy, chain, jax.random.key(5), zeros, jnp.full(200, 0.005), 0.1
    )
    trace = np.asarray(trace)
    assert np.all(np.diff(trace) <= 0)
    assert float(final.best_energy) == trace.min()
    assert float(toy_energy(final.best_X, final.best_modes, None)[0]) == float(final.best_energy)


def test_nan_energies_are_never_accepted():
    def energy(X, modes, lam):
        e, lam = toy_energy(X, modes, lam)
        return jnp.where(X[0, 0] > 0.005, jnp.nan, e), lam  # a NaN region next to the target

    final, trace = run(energy, jax.random.key(2), 1.0, 500)
    assert np.all(np.isfinite(np.asarray(trace)))
    assert float(final.X[0, 0]) <= 0.005


def test_annealing_beats_random_selection_at_equal_evaluations():
    iterations, chains = 1000, 8
    keys = jax.random.split(jax.random.key(11), chains)
    T0 = annealer.initial_temperature(
        toy_energy,
        annealer.start_chain(toy_energy, jnp.zeros((2, 4)), jnp.zeros((2, 4), int), jnp.zeros(4)),
        jax.random.key(4),
        jnp.asarray(0.01),
        jnp.asarray(0.1),
    )
    finals, _ = jax.vmap(lambda k: run(toy_energy, k, T0, iterations))(keys)
    annealed = float(jnp.min(finals.best_energy))
    # Random selection: the best of as many independent random draws.
    k_x, k_m = jax.random.split(jax.random.key(12))
    draws = iterations * chains
    X = 0.03 * jax.random.normal(k_x, (draws, 2, 4))
    modes = jax.random.randint(k_m, (draws, 2, 4), 0, 3)
    random_best = float(jnp.min(jax.vmap(lambda x, m: toy_energy(x, m, None)[0])(X, modes)))
    assert annealed < 0.25 * random_best


@pytest.mark.slow  # anneals a whole shipped scene
def test_anneals_the_planar_energy_of_a_shipped_scene():
    """The kernel composes with the real energy under vmap over chains: every chain ends
    no worse than it started, and the traces are finite."""
    from kernels.energy_weights import default_weights
    from kernels.planar import energy as planar_energy
    from tests.planar.test_planar_energy import setup

    scene, segment, model, contacts, q0 = setup("three-arms-ellipse")
    weights = default_weights(jnp.float64)
    n, K = 3, 4

    energy = planar_energy.annealer_energy(
        segment, model, weights, contacts, q0, force_iterations=20
    )

    def one(key):
        chain = annealer.start_chain(
            energy, jnp.zeros((n, K)), jnp.ones((n, K), int), jnp.zeros(2 * n)
        )
        temperatures = annealer.geometric_temperatures(jnp.asarray(1.0), 1e-3, 30)
        return annealer.anneal(energy, chain, key, temperatures, jnp.full(30, 0.002), 0.05)

    start = float(jax.jit(energy)(jnp.zeros((n, K)), jnp.ones((n, K), int), jnp.zeros(2 * n))[0])
    finals, traces = jax.jit(jax.vmap(one))(jax.random.split(jax.random.key(0), 4))
    assert np.all(np.isfinite(np.asarray(traces)))
    assert np.all(np.asarray(finals.best_energy) <= start + 1e-12)


def test_replica_exchange_keeps_each_temperature_boltzmann():
    """Three replicas at different temperatures over mode-only energies, with Metropolis
    moves and swaps alternating: each replica's mode frequencies are its own Boltzmann
    distribution (a wrong swap rule biases them)."""
    levels = jnp.asarray([0.0, 0.5, 1.2])

    def energy(X, modes, lam):
        return levels[modes[0, 0]], lam

    temperatures = jnp.asarray([0.3, 0.7, 1.5])
    start = annealer.start_chain(energy, jnp.zeros((1, 1)), jnp.zeros((1, 1), int), jnp.zeros(2))
    chains = jax.tree_util.tree_map(lambda x: jnp.stack([x] * 3), start)

    def sweep(chains, inputs):
        key, it = inputs
        k_move, k_swap = jax.random.split(key)
        moved, _ = jax.vmap(
            lambda c, k, T: annealer.anneal(energy, c, k, T[None], jnp.zeros(1), 1.0, width=1)
        )(chains, jax.random.split(k_move, 3), temperatures)
        swapped = annealer.replica_exchange(moved, temperatures, k_swap, it % 2)
        return swapped, swapped.modes[:, 0, 0]

    iterations = 30_000
    keys = jax.random.split(jax.random.key(8), iterations)
    _, modes = jax.jit(lambda c: jax.lax.scan(sweep, c, (keys, jnp.arange(iterations))))(chains)
    modes = np.asarray(modes)
    for r, T in enumerate(np.asarray(temperatures)):
        expected = np.exp(-np.asarray(levels) / T)
        counts = np.bincount(modes[:, r], minlength=3) / iterations
        np.testing.assert_allclose(counts, expected / expected.sum(), atol=0.02)


def test_replica_exchange_swaps_states_between_neighbours_only():
    levels = jnp.asarray([0.0, 0.5, 1.2])
    chains = annealer.Chain(
        X=jnp.arange(4.0).reshape(4, 1, 1),
        modes=jnp.asarray([2, 1, 0, 2]).reshape(4, 1, 1),
        energy=levels[jnp.asarray([2, 1, 0, 2])],
        lam=jnp.zeros((4, 2)),
        best_X=jnp.zeros((4, 1, 1)),
        best_modes=jnp.zeros((4, 1, 1), int),
        best_energy=jnp.zeros(4),
        accepted=jnp.zeros(4, jnp.int32),
    )
    # Infinitely cold left replica, hot right one: a lower energy on the right always
    # moves left; the pairing with offset 1 leaves replica 0 and 3 alone.
    temperatures = jnp.asarray([1e-6, 1.0, 2.0, 4.0])
    swapped = annealer.replica_exchange(chains, temperatures, jax.random.key(0), 1)
    np.testing.assert_array_equal(np.asarray(swapped.X).ravel(), [0.0, 2.0, 1.0, 3.0])
    np.testing.assert_array_equal(swapped.best_energy, chains.best_energy)


def test_random_selection_returns_the_best_draw():
    X, modes, best, energies = jax.jit(
        partial(annealer.random_selection, toy_energy, shape=(2, 4), draws=500)
    )(jax.random.key(1), scale=jnp.asarray(0.03), lam=jnp.zeros(4))
    assert float(best) == float(jnp.min(energies))
    # Eager and jitted float32 sums may differ in the last bit.
    assert float(toy_energy(X, modes, None)[0]) == pytest.approx(float(best), rel=1e-6)
    assert energies.shape == (500,)


def test_int32_modes_keep_their_dtype_under_x64():
    """Mode redraws take the modes' dtype (a scan carry must keep its type)."""
    with jax.enable_x64(True):
        chain = annealer.start_chain(
            toy_energy,
            jnp.zeros((2, 4), jnp.float32),
            jnp.zeros((2, 4), jnp.int32),
            jnp.zeros(4, jnp.float32),
        )
        final, _ = annealer.anneal(
            toy_energy, chain, jax.random.key(0), jnp.ones(5), jnp.full(5, 0.01), 0.5
        )
    assert final.modes.dtype == jnp.int32
