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


def test_the_final_descent_is_whole_blocks_at_zero_temperature():
    T = np.geomspace(1.0, 1e-3, 300)
    # 0.25 of 6 blocks is 1.5, rounded to 2 blocks of 50 iterations.
    cooled = annealing.with_final_descent(T, _with(final_descent=0.25), 50)
    np.testing.assert_array_equal(cooled[:200], T[:200])
    assert np.all(cooled[200:] == 0.0)
    # Never the first block: with one block nothing is left at zero.
    np.testing.assert_array_equal(
        annealing.with_final_descent(T[:50], _with(final_descent=0.9), 50), T[:50]
    )
    assert annealing.final_descent_blocks(_with(final_descent=0.9), 6) == 5
    assert annealing.final_descent_blocks(_with(), 6) == 0
    # The baselines run without it.
    greedy = _with(final_descent=0.25, method="greedy")
    np.testing.assert_array_equal(annealing.with_final_descent(T, greedy, 50), T)
    assert (
        annealing.block_restarts(dataclasses.replace(greedy, restart_stalled=True), 6, -1) is None
    )


def test_stalled_chains_restart_from_the_population_best():
    before = np.array([10.0, 5.0, 4.0, np.inf, 2.0])
    after = np.array([5.0, 4.999, 4.0, np.inf, 1.0])
    # Chain 0 improved, 1 and 2 stalled (under 1%), 3 never had a finite energy, 4 leads.
    np.testing.assert_array_equal(annealing.restart_sources(before, after), [0, 4, 4, 4, 4])
    improving = np.array([4.0, 3.0, 2.0])
    assert annealing.restart_sources(improving, improving / 2) is None
    assert annealing.restart_sources(np.full(3, np.inf), np.full(3, np.inf)) is None


def _chain_minor_chains(rng, C=4):
    """A ChainState-like tuple with chains last: current and best fields apart."""
    from kernels.planar.chain.annealer import ChainState

    K, n = 3, 2
    return ChainState(
        X=rng.normal(size=(K, n, C)),
        modes=rng.integers(0, 3, (K, n, C)),
        energy=rng.uniform(1, 2, C),
        lam=rng.normal(size=(K + 1, 2 * n, C)),
        best_X=rng.normal(size=(K, n, C)),
        best_modes=rng.integers(0, 3, (K, n, C)),
        best_energy=np.array([3.0, 0.5, 2.0, 1.0][:C]),
        accepted=np.arange(C),
        nonfinite=np.zeros(C, int),
    )


def test_chains_continue_from_the_chosen_best_candidates():
    rng = np.random.default_rng(0)
    chains = _chain_minor_chains(rng)
    source = np.array([1, 1, 2, 1])
    moved = annealing.from_best_candidates(chains, source, chain_axis=-1)
    for c, s in enumerate(source):
        np.testing.assert_array_equal(moved.X[..., c], chains.best_X[..., s])
        np.testing.assert_array_equal(moved.modes[..., c], chains.best_modes[..., s])
        np.testing.assert_array_equal(moved.lam[..., c], chains.lam[..., s])
        assert moved.energy[c] == chains.best_energy[s]
    # Each chain keeps its own best and counters.
    np.testing.assert_array_equal(moved.best_X, chains.best_X)
    np.testing.assert_array_equal(moved.best_energy, chains.best_energy)
    np.testing.assert_array_equal(moved.accepted, chains.accepted)
    # Chains first (the spatial layout) gives the same chains.
    leading = type(chains)(*(np.moveaxis(np.asarray(f), -1, 0) for f in chains))
    moved_leading = annealing.from_best_candidates(leading, source, chain_axis=0)
    np.testing.assert_array_equal(np.moveaxis(moved_leading.X, 0, -1), moved.X)


def test_block_restarts_send_chains_back_before_the_descent_and_after_stalls():
    rng = np.random.default_rng(1)
    chains = _chain_minor_chains(rng)
    assert annealing.block_restarts(_with(restart_stalled=False), 6, -1) is None
    between = annealing.block_restarts(
        _with(final_descent=0.34, restart_stalled=False), 6, -1
    )  # 2 blocks
    assert between(chains, 0) is chains
    assert between(chains, 3) is chains
    at_descent = between(chains, 4)  # every chain to its own best
    np.testing.assert_array_equal(at_descent.X, chains.best_X)
    np.testing.assert_array_equal(at_descent.energy, chains.best_energy)
    # Within the descent a stalled chain restarts from the population's best (chain 1).
    in_descent = between(chains, 5)
    np.testing.assert_array_equal(in_descent.X, np.repeat(chains.best_X[..., 1:2], 4, axis=-1))
    restarting = annealing.block_restarts(_with(restart_stalled=True), 6, -1)
    assert restarting(chains, 0) is chains  # the first block: nothing to compare yet
    # Nothing improved over the block: every chain but the leader (chain 1) restarts there.
    again = restarting(chains, 1)
    for c in range(4):
        np.testing.assert_array_equal(again.X[..., c], chains.best_X[..., 1])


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


def test_proposal_adaptation_steps_the_log_factor_by_the_acceptance_error():
    """``ProposalAdaptation``: the factor is multiplied by exp(ADAPT_GAIN (rate - target))
    after each block, rate counted from the chains' acceptance counters, within bounds."""
    adaptation = annealing.ProposalAdaptation.for_settings(
        _with(target_acceptance=0.25, chains=4, block_iterations=10)
    )
    adaptation.start(SimpleNamespace(accepted=np.array([1, 0, 2, 0])))
    # Block 1: 20 of 40 proposals accepted (rate 0.5); block 2: 2 of 40 (0.05).
    adaptation.ran(SimpleNamespace(accepted=np.array([6, 5, 7, 5])))
    first = np.exp(annealing.ADAPT_GAIN * (0.5 - 0.25))
    assert adaptation.factor == pytest.approx(first)
    adaptation.ran(SimpleNamespace(accepted=np.array([7, 5, 8, 5])))
    assert adaptation.factor == pytest.approx(first * np.exp(annealing.ADAPT_GAIN * -0.2))
    assert adaptation.factors == [1.0, pytest.approx(first)]
    for _ in range(100):  # never accepting: down to the lower bound, no further
        adaptation.ran(SimpleNamespace(accepted=np.array([7, 5, 8, 5])))
    assert adaptation.factor == annealing.ADAPT_BOUNDS[0]
    assert annealing.ProposalAdaptation.for_settings(_with()) is None
    greedy = _with(target_acceptance=0.25, method="greedy")
    assert annealing.ProposalAdaptation.for_settings(greedy) is None


def test_a_swap_rate_ladder_widens_gaps_that_swap_often_and_keeps_its_ends():
    """``LadderAdaptation``: 16 chains on 8 rungs (2 groups); an exchange over the even
    gaps (0-1, 2-3, 4-5, 6-7) where gap 0 always swaps and the others never moves the
    log widths by exp(LADDER_GAIN (rate - mean rate)), rescaled to the same span."""
    from kernels.planar.chain.annealer import exchange_partners

    ladder = annealing.LadderAdaptation(16, 1e-4)
    np.testing.assert_allclose(ladder.values, annealing.tempering_ladder(16, 1e-4)[1][:8])
    partner = exchange_partners(16, 8, 0)
    swapped = np.zeros(16, bool)
    swapped[[0, 1, 8, 9]] = True  # both groups' rungs 0 and 1
    ladder.exchanged(partner, swapped)
    rates = np.array([1.0, np.nan, 0.0, np.nan, 0.0, np.nan, 0.0])
    np.testing.assert_array_equal(ladder.swap_rates[-1], rates)
    gap = np.log(1e4) / 7
    widths = np.full(7, gap)
    widths[[0, 2, 4, 6]] *= np.exp(annealing.LADDER_GAIN * (np.array([1.0, 0, 0, 0]) - 0.25))
    widths *= np.log(1e4) / widths.sum()
    np.testing.assert_allclose(ladder.gaps, widths)
    values = ladder.values
    assert values[0] == 1.0 and values[-1] == pytest.approx(1e4)
    assert np.all(np.diff(values) > 0.0)
    np.testing.assert_allclose(ladder.rung_of, np.resize(values, 16))
