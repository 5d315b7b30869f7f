"""The annealing driver both worlds' local planners share (``reconfig.annealing``): the
block loop, the early-stop rule, the schedule, ``T_0`` calibration and the tempering
ladder, against their closed forms."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from reconfig import annealing
from reconfig.config.settings import AnnealerSettings


def _with(**changes) -> AnnealerSettings:
    return dataclasses.replace(AnnealerSettings(), **changes)


def test_driver_blocks_report_progress_and_stop_early():
    """``annealing.anneal_blocks`` reports every block's best, stops when ``stop`` says
    so (never asked after the last block) and keeps every run block's trace."""
    bests = [5.0, 3.0, 1.0, 0.5]

    def step(chains, block):
        return SimpleNamespace(best_energy=np.array([bests[block], 9.0])), block

    calls, asked = [], []

    def stop(chains, seen):
        asked.append(len(seen))
        return seen[-1] <= 1.0

    _, traces = annealing.anneal_blocks(None, 4, step, stop, lambda *a: calls.append(a))
    assert traces == [0, 1, 2] and asked == [1, 2, 3]
    assert calls == [(1, 4, 5.0), (2, 4, 3.0), (3, 4, 1.0)]
    _, traces = annealing.anneal_blocks(None, 4, step, lambda c, s: False)
    assert traces == [0, 1, 2, 3]


def test_driver_early_stop_rule_and_schedule():
    s = _with(stop_energy=0.01, patience_blocks=2)
    never = lambda: pytest.fail("admissibility asked before the best stalled")  # noqa: E731
    assert annealing.should_stop(s, [1.0, 0.005], never)
    assert not annealing.should_stop(s, [1.0, 0.5], never)  # fewer blocks than patience
    assert not annealing.should_stop(s, [1.0, 0.9, 0.5], never)  # still improving
    assert annealing.should_stop(s, [1.0, 0.999, 0.995], lambda: True)
    assert not annealing.should_stop(s, [1.0, 0.999, 0.995], lambda: False)
    assert not annealing.should_stop(_with(patience_blocks=0), [1.0, 1.0, 1.0], never)
    T = annealing.geometric_temperatures(2.0, 1e-3, 5)
    np.testing.assert_allclose(T[[0, -1]], [2.0, 2e-3])
    scales = annealing.proposal_scales(0.01, T / 2.0, 0.5)
    np.testing.assert_allclose(scales[[0, -1]], [0.01, 0.01 * annealing.MIN_SCALE_FRACTION])
    np.testing.assert_allclose(scales[2], 0.01 * np.sqrt(1e-3) ** 0.5)  # halfway: sqrt(T/T0)
    np.testing.assert_allclose(annealing.proposal_scales(0.01, T / 2.0, 0.0), np.full(5, 0.01))
    floored = annealing.proposal_scales(0.01, T / 2.0, 1.0, floor_first=True)
    np.testing.assert_allclose(floored[-1], 0.01 * annealing.MIN_SCALE_FRACTION)
    assert annealing.calibrated_temperature(np.array([-1.0, np.inf, np.nan]), 0.5) is None
    rises = np.array([1.0, 2.0, 3.0, -1.0, np.inf])
    np.testing.assert_allclose(
        annealing.calibrated_temperature(rises, 0.5), 2.0 / -np.log(annealing.INITIAL_ACCEPTANCE)
    )
    # A low quantile ignores the few hard-constraint jumps: nine soft rises and one of 1e3.
    soft_and_hard = np.array([0.1] * 9 + [1e3])
    np.testing.assert_allclose(
        annealing.calibrated_temperature(soft_and_hard, 0.1),
        0.1 / -np.log(annealing.INITIAL_ACCEPTANCE),
    )
    rungs, rung_of = annealing.tempering_ladder(20, 1e-3)
    assert rungs == annealing.TEMPERING_RUNGS and rung_of.shape == (20,)
    np.testing.assert_allclose(rung_of[[0, rungs - 1, rungs]], [1.0, 1e3, 1.0])


def test_cold_factors_spread_the_cold_chains_evenly():
    half = annealing.cold_factors(8, 0.5, 0.01)
    np.testing.assert_allclose(half, [1, 0.01] * 4)  # every second chain
    quarter = annealing.cold_factors(8, 0.25, 0.1)
    assert np.count_nonzero(quarter == 0.1) == 2 and np.all(quarter[quarter != 0.1] == 1.0)
    # Both halves of the start candidates (fixed first, rolling second) get cold chains.
    assert np.any(quarter[:4] == 0.1) and np.any(quarter[4:] == 0.1)
    np.testing.assert_allclose(annealing.cold_factors(5, 0.0, 0.01), np.ones(5))
    np.testing.assert_allclose(annealing.cold_factors(5, 1.0, 0.01), np.full(5, 0.01))


def test_the_host_stepped_block_runs_the_scans_iterations():
    """``annealing.stepped_block`` (the spatial planner's loop: evaluate, then Metropolis
    with the next proposals, two calls per iteration) gives the chains and traces that
    ``kernels.annealer.anneal``'s one scan gives, chain by chain, on an energy with a
    NaN region (never accepted), warm-started weights and per-chain temperatures."""
    import jax
    import jax.numpy as jnp

    from kernels import annealer

    def energy(X, modes, lam):
        e = jnp.sum((X - 0.3) ** 2) + 0.1 * jnp.sum(modes) + 0.01 * lam[0]
        return jnp.where(X[0, 0, 0] > 0.8, jnp.nan, e), lam + 1.0

    C, n, K, B = 5, 3, 4, 12
    rng = np.random.default_rng(3)
    X0 = jnp.asarray(rng.normal(0.0, 0.2, (C, n, K, 2)))
    modes0 = jnp.asarray(rng.integers(0, 3, (C, n, K)), jnp.int32)
    chains = jax.vmap(lambda x, m: annealer.start_chain(energy, x, m, jnp.zeros(2)))(X0, modes0)
    keys = jax.random.split(jax.random.PRNGKey(11), C)
    temperatures = jnp.asarray(np.geomspace(1.0, 1e-3, B)[None] * np.arange(1, C + 1)[:, None])
    scales = jnp.asarray(np.linspace(0.2, 0.05, B))
    flip, min_holding = 0.3, 1

    def anneal(chain, key, T):
        return annealer.anneal(energy, chain, key, T, scales, flip, 2, min_holding)

    expected, expected_trace = jax.jit(jax.vmap(anneal))(chains, keys, temperatures)

    propose_keys, accept_keys = jax.vmap(lambda k: annealer.iteration_keys(k, B))(keys)
    proposals = jax.jit(
        jax.vmap(
            lambda x, m, k, scale: annealer.propose(k, x, m, scale, flip, 2, min_holding),
            in_axes=(0, 0, 0, None),
        )
    )
    metropolis = jax.vmap(annealer.metropolis)

    @jax.jit
    def advance(chains, X, modes, energy, lam, accept_keys, T, keys, scale):
        chains, e = metropolis(chains, X, modes, energy, lam, accept_keys, T)
        return chains, e, *proposals(chains.X, chains.modes, keys, scale)

    stepped, trace = annealing.stepped_block(
        chains,
        propose_keys,
        accept_keys,
        temperatures,
        scales,
        lambda c, k, scale: proposals(c.X, c.modes, k, scale),
        jax.jit(jax.vmap(energy)),
        advance,
    )
    assert trace.shape == (C, B)
    np.testing.assert_allclose(trace, expected_trace, rtol=1e-12)
    for got, want in zip(stepped, expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12)
    assert 0 < int(jnp.sum(stepped.accepted)) < C * B  # some accepted, some refused
