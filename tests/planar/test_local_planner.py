"""The local planner end to end on the three-arm example (small, fixed-seed runs)."""

from functools import cache

import numpy as np
import pytest

import reconfig  # noqa: F401
from kernels.energy_weights import default_weights
from kernels.modes import FIXED, ROLL, SLIDE
from kernels.planar import energy as planar_energy
from reconfig import annealing
from reconfig.annealing import EXECUTABLES
from reconfig.config.loading import load_scene
from reconfig.config.settings import AnnealerSettings
from reconfig.errors import ReconfigError
from reconfig.holding_contacts import holding_violation
from reconfig.planar import local_planner
from reconfig.planar.local_planner import LocalPlanner, LocalState
from tests.paths import ROOT

EXAMPLE = ROOT / "examples" / "three-arms-ellipse.toml"
# Early stopping off: these tests check what a fixed budget of iterations gives.
SETTINGS = AnnealerSettings(
    chains=64,
    iterations=150,
    block_iterations=50,
    steps_per_segment=6,
    stop_energy=0.0,
    patience_blocks=0,
)
STEP = np.array([0.01, 0.0, 0.1])


@cache
def scene_and_state():
    scene = load_scene(EXAMPLE)
    return scene, LocalState.initial(scene)


@cache
def planned(seed=0, baselines=False, tempering=False, initial_temperature=0.0):
    scene, state = scene_and_state()
    settings = AnnealerSettings(
        **{
            **SETTINGS.__dict__,
            "seed": seed,
            "parallel_tempering": tempering,
            "initial_temperature": initial_temperature,
        }
    )
    return LocalPlanner(scene, settings).plan(state, state.pose + STEP, baselines=baselines)


def test_finds_an_admissible_motion_with_refined_forces():
    result = planned(baselines=True)
    assert result.admissible, result.reason
    assert result.X.shape == (3, SETTINGS.steps_per_segment)
    assert result.traces.shape == (150, 64)
    forces = result.forces.forces  # (K+1, n, 2)
    # Equilibrium recomputed here from the rollout's poses and contacts.
    scene, _ = scene_and_state()
    from reconfig.planar import model as geometry

    model = geometry.force_model(scene)
    shape = geometry.object_shape(scene.object.shape)
    w_ext = np.asarray(planar_energy.external_wrenches(result.rollout.poses, model))
    for k, T in enumerate(result.rollout.poses):
        total = np.zeros(3)
        for i in range(3):
            point, normal, tangent = geometry.contact_frame(
                T, shape, result.rollout.contacts.u[k, i]
            )
            f = forces[k, i, 0] * tangent + forces[k, i, 1] * normal
            r = point - T[:2]  # the ellipse's COM is its centre
            total += np.array([f[0], f[1], r[0] * f[1] - r[1] * f[0]])
            mu = scene.agents[i].friction
            assert forces[k, i, 1] <= -scene.forces.min_normal_force + 1e-9
            assert abs(forces[k, i, 0]) <= -mu * forces[k, i, 1] + 1e-8
        np.testing.assert_allclose(total + w_ext[k], 0.0, atol=1e-8)
    # The end state continues from the rollout's last step.
    np.testing.assert_allclose(result.end_state.q, result.rollout.q[-1])
    assert (
        result.timings["anneal_s"] > 0 and result.timings["total_s"] >= result.timings["anneal_s"]
    )


def test_annealing_beats_random_selection_at_equal_evaluations():
    result = planned(baselines=True)
    b = result.baselines
    assert b.random_energies.shape == (150 * 64,)
    assert result.traces.min() < 0.5 * b.random_energies.min()
    assert b.greedy_traces.shape == result.traces.shape


def test_same_seed_same_result_and_another_seed_differs():
    scene, state = scene_and_state()
    first = planned(seed=5)
    again = LocalPlanner(scene, AnnealerSettings(**{**SETTINGS.__dict__, "seed": 5})).plan(
        state, state.pose + STEP
    )
    np.testing.assert_array_equal(first.traces, again.traces)
    np.testing.assert_array_equal(first.X, again.X)
    other = planned(seed=6)
    assert not np.array_equal(first.traces, other.traces)


def test_temperatures_weights_and_targets_do_not_recompile():
    scene, state = scene_and_state()
    planned()  # compiled here (or by an earlier test)
    before = EXECUTABLES.compile_count
    planned(initial_temperature=3.0)
    hotter = planned(initial_temperature=30.0)
    weights = default_weights()._replace(sliding=np.float32(5.0))
    LocalPlanner(scene, SETTINGS, weights=weights).plan(state, state.pose + 0.5 * STEP)
    assert EXECUTABLES.compile_count == before
    np.testing.assert_allclose(hotter.temperatures[0], 30.0)


def test_parallel_tempering_runs_a_ladder():
    result = planned(tempering=True)
    assert result.traces.shape == (150, 64)
    assert np.isfinite(result.energy)
    plain = planned()
    assert not np.array_equal(result.traces, plain.traces)
    ratio = SETTINGS.final_temperature_ratio
    np.testing.assert_allclose(result.tempering_rungs, annealing.tempering_ladder(8, ratio)[1])
    assert plain.tempering_rungs.size == 0


def test_a_swap_rate_ladder_moves_its_rungs_between_fixed_ends():
    """``tempering_ladder = "swap_rates"``: after the exchanges the rungs are no longer
    geometric, still rise from 1 to 1 / final_temperature_ratio, and the search differs
    from the fixed ladder's."""
    scene, state = scene_and_state()
    settings = _with(parallel_tempering=True, tempering_ladder="swap_rates")
    moved = LocalPlanner(scene, settings).plan(state, state.pose + STEP)
    fixed = planned(tempering=True)
    rungs, geometric = moved.tempering_rungs, fixed.tempering_rungs
    assert rungs[0] == 1.0 and rungs[-1] == pytest.approx(1.0 / SETTINGS.final_temperature_ratio)
    assert np.all(np.diff(rungs) > 0.0)
    assert not np.allclose(rungs, geometric)
    assert not np.array_equal(moved.traces, fixed.traces)


def test_unreachable_target_is_inadmissible_with_a_reason():
    scene, state = scene_and_state()
    result = LocalPlanner(scene, SETTINGS).plan(state, state.pose + np.array([0.4, 0.0, 0.0]))
    assert result.status == "inadmissible"
    assert "reach" in result.reason and "step" in result.reason
    assert result.forces is None
    assert result.traces.shape == (150, 64)  # what was reached is kept


def test_bad_target_is_rejected_before_any_work():
    scene, state = scene_and_state()
    with pytest.raises(ReconfigError, match="target pose"):
        LocalPlanner(scene, SETTINGS).plan(state, [0.0, 0.0])
    with pytest.raises(ReconfigError, match="target pose"):
        LocalPlanner(scene, SETTINGS).plan(state, [0.0, np.nan, 0.0])


def test_modes_are_canonical():
    result = planned()
    assert set(np.unique(result.modes)) <= {
        FIXED,
        ROLL,
        SLIDE,
    }
    sliding = result.modes == SLIDE
    assert np.all(result.X[sliding] != 0.0)


def test_unknown_force_solver_is_rejected_before_any_work():
    import dataclasses

    scene, _ = scene_and_state()
    bad = dataclasses.replace(scene, forces=dataclasses.replace(scene.forces, solver="gurobo"))
    with pytest.raises(ReconfigError, match="forces.solver.*allowed"):
        LocalPlanner(bad, SETTINGS)


def test_baselines_return_their_judged_best_candidates():
    b = planned(baselines=True).baselines
    for found, best in ((b.random_result, b.random_energies.min()), (b.greedy_result, None)):
        assert found.status in ("admissible", "inadmissible")
        assert (found.reason == "") == found.admissible
        assert found.X.shape == found.modes.shape == (3, SETTINGS.steps_per_segment)
        assert np.isfinite(found.energy)
        if best is not None:
            assert found.kernel_energy == best
    np.testing.assert_allclose(b.greedy_result.kernel_energy, b.greedy_traces.min(), rtol=1e-6)


def test_annealing_stops_early_once_nothing_is_left_to_find():
    """Holding still (target = start) is solved by the start itself: with the default
    ``stop_energy`` the run ends after its first block, admissible; with early stopping
    off it runs every iteration."""
    scene, state = scene_and_state()
    eager = AnnealerSettings(**{**SETTINGS.__dict__, "stop_energy": 0.01, "patience_blocks": 2})
    result = LocalPlanner(scene, eager).plan(state, state.pose)
    assert result.admissible, result.reason
    assert result.traces.shape == (50, 64) and result.temperatures.shape == (50,)
    full = LocalPlanner(scene, SETTINGS).plan(state, state.pose)
    assert full.traces.shape == (150, 64)


def _with(**changes) -> AnnealerSettings:
    return AnnealerSettings(**{**SETTINGS.__dict__, **changes})


def test_greedy_method_only_ever_descends():
    scene, state = scene_and_state()
    result = LocalPlanner(scene, _with(method="greedy")).plan(state, state.pose + STEP)
    assert np.all(result.temperatures == 0.0)
    traces = np.asarray(result.traces, np.float64)
    assert traces.shape == (150, 64)
    assert np.all(np.diff(traces, axis=0) <= 0.0)  # T = 0: an uphill move is never taken
    annealed = planned()
    assert np.any(np.diff(np.asarray(annealed.traces, np.float64), axis=0) > 0.0)


def test_the_final_descent_starts_from_each_chains_best_and_only_descends():
    """A hot constant schedule (chains far from their bests) with its last block a final
    descent: every chain starts it at or below the lowest energy it had reached, and never
    rises in it."""
    scene, state = scene_and_state()
    settings = _with(initial_temperature=1e4, final_temperature_ratio=1.0, final_descent=0.34)
    result = LocalPlanner(scene, settings).plan(state, state.pose + STEP)
    assert np.all(result.temperatures[:100] == 1e4) and np.all(result.temperatures[100:] == 0)
    traces = np.asarray(result.traces, np.float64)
    assert np.all(traces[100] <= np.min(traces[:100], axis=0))
    assert np.all(np.diff(traces[100:], axis=0) <= 0.0)
    # Hot, the chains had wandered above their bests before the descent began.
    assert np.mean(traces[99] > np.min(traces[:99], axis=0)) > 0.5


def test_stalled_chains_restart_from_the_population_best():
    """Nearly at T = 0, with restarts: after the first block the chains that stalled
    continue from the population's best, so more chains start the second block at or below
    the lowest energy any chain had reached than without (there: only those whose own
    descent had reached it, the fixed-contact starts being one candidate)."""
    scene, state = scene_and_state()
    results = {
        restart: LocalPlanner(
            scene,
            _with(initial_temperature=1e-9, final_temperature_ratio=1.0, restart_stalled=restart),
        ).plan(state, state.pose + STEP)
        for restart in (False, True)
    }
    at_or_below_best = {}
    for restart, result in results.items():
        traces = np.asarray(result.traces, np.float64)
        at_or_below_best[restart] = np.sum(traces[50] <= np.min(traces[:50]))
    assert at_or_below_best[True] > at_or_below_best[False]
    assert at_or_below_best[True] == SETTINGS.chains  # here every chain but the leader stalls


def test_adaptive_proposals_grow_when_most_are_accepted_and_shrink_when_few_are():
    """``target_acceptance``: on a schedule that is hot throughout, most proposals but not
    all are accepted, so below a target of 0.999 the scales' factor shrinks block after
    block, and above one of 0.001 it grows; without a target every block runs at 1."""
    scene, state = scene_and_state()
    hot = dict(initial_temperature=1e3, final_temperature_ratio=1.0, restart_stalled=False)
    factors = {
        target: LocalPlanner(scene, _with(**hot, target_acceptance=target))
        .plan(state, state.pose + STEP)
        .proposal_factors
        for target in (0.0, 0.001, 0.999)
    }
    np.testing.assert_array_equal(factors[0.0], np.ones(3))
    assert factors[0.001][0] == 1.0 and np.all(np.diff(factors[0.001]) > 0)
    assert factors[0.999][0] == 1.0 and np.all(np.diff(factors[0.999]) < 0)


def test_random_method_is_the_random_selection_baseline():
    """``method = "random"`` picks the same draw as the baseline random selection (same
    seed, same counters) and reports every draw's energy as its traces."""
    scene, state = scene_and_state()
    result = LocalPlanner(scene, _with(method="random")).plan(state, state.pose + STEP)
    baseline = planned(baselines=True).baselines
    assert result.traces.shape == (150, 64)
    np.testing.assert_array_equal(np.ravel(result.traces), baseline.random_energies)
    assert result.kernel_energy == np.min(baseline.random_energies)
    np.testing.assert_array_equal(result.X, baseline.random_result.X)
    np.testing.assert_array_equal(result.modes, baseline.random_result.modes)
    assert result.status == baseline.random_result.status
    assert result.acceptance == 0.0 and np.all(result.temperatures == 0.0)


def test_chains_with_nan_energies_are_never_accepted_and_are_reported(monkeypatch):
    """Four chains start from NaN advances: every proposal of theirs has a NaN energy.
    None is ever accepted, none is chosen, and the result counts them (without the
    restarts, which would move those chains to the population's best)."""
    scene, state = scene_and_state()
    start_candidates = LocalPlanner._start_candidates

    def poisoned(self, segment, poses, state, C):
        X0 = start_candidates(self, segment, poses, state, C)
        X0[:, :, :4] = np.nan
        return X0

    monkeypatch.setattr(LocalPlanner, "_start_candidates", poisoned)
    result = LocalPlanner(scene, _with(restart_stalled=False)).plan(state, state.pose + STEP)
    traces = np.asarray(result.traces, np.float64)
    assert np.all(np.isinf(traces[:, :4]))  # their energy stays "never accepted"
    assert np.all(np.isfinite(traces[:, 4:]))
    assert result.best_chain >= 4 and np.all(np.isfinite(result.X))
    assert result.nonfinite_chains == 4
    assert result.nonfinite_proposals == 4 * traces.shape[0]
    assert np.isfinite(result.energy)


def test_a_nan_residual_in_the_judgement_is_a_violation():
    from types import SimpleNamespace

    K, n = 4, 3
    clean = SimpleNamespace(
        q=np.zeros((K + 1, n, 3)),
        reach_error=np.zeros((K + 1, n)),
        joint_limit_excess=np.zeros((K + 1, n)),
        object_clearance=np.ones((K + 1, n)),
        obstacle_clearance=np.ones((K + 1, n)),
        agent_clearance=np.where(np.eye(n, dtype=bool), np.inf, 1.0)[None].repeat(K + 1, 0),
        object_obstacle_clearance=np.ones(K + 1),
    )
    clean.tip_poses = np.zeros((K + 1, n, 3))
    names = ["a", "b", "c"]
    X, modes, radii = np.zeros((n, K)), np.full((n, K), ROLL), np.full(n, 0.01)

    def violation(rollout):
        return local_planner._geometric_violation(rollout, names, 0.5, X, modes, radii)

    assert violation(clean) == ""
    for field, index in [
        ("reach_error", (2, 1)),
        ("q", (3, 0, 1)),
        ("object_clearance", (1, 2)),
        ("agent_clearance", (2, 0, 1)),
        ("object_obstacle_clearance", (4,)),
        ("tip_poses", (3, 2, 2)),
    ]:
        values = getattr(clean, field).copy()
        values[index] = np.nan
        broken = SimpleNamespace(**{**clean.__dict__, field: values})
        assert violation(broken), field
    X[1, 2] = np.nan
    assert violation(clean)


def test_every_search_keeps_two_contacts_holding_in_every_step():
    """``planner.min_holding_contacts`` (2): the annealer's, greedy descent's and random
    selection's chosen motions hold at least two of the three contacts in every step,
    counted here."""
    result = planned(baselines=True)
    b = result.baselines
    for modes in (result.modes, b.greedy_result.modes, b.random_result.modes):
        assert np.all((np.asarray(modes) != SLIDE).sum(axis=0) >= 2), modes


def test_a_min_holding_argument_is_the_count_proposed_and_judged(monkeypatch):
    """``plan(..., min_holding=3)`` asks more than the scene's 2: the judgement checks 3
    (recorded by a spy around the real check), and the annealer's chosen motion holds
    all three contacts in every step (counted here)."""
    scene, state = scene_and_state()
    assert scene.planner.min_holding_contacts == 2
    judged = []

    def spy(modes, need):
        judged.append(need)
        return holding_violation(modes, need)

    monkeypatch.setattr(local_planner, "holding_violation", spy)
    result = LocalPlanner(scene, SETTINGS).plan(state, state.pose + STEP, min_holding=3)
    assert judged and set(judged) == {3}
    assert np.all(np.asarray(result.modes) != SLIDE), result.modes
