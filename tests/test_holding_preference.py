"""The pipeline's retry order: a segment is tried with the preferred count of holding
contacts first (``planner.preferred_holding_contacts``) and at ``min_holding_contacts``
only where that fails, before any halving; every attempt but a segment's first runs the
annealer's retry settings (``annealer.retry``)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np

from reconfig.config.settings import AnnealerSettings, PlannerSettings
from reconfig.pipeline import SilentProgress, holding_counts, plan_segments


def test_holding_counts_put_the_preferred_count_first():
    assert holding_counts(PlannerSettings()) == (2,)
    assert holding_counts(PlannerSettings(preferred_holding_contacts=3)) == (3, 2)
    assert holding_counts(PlannerSettings(preferred_holding_contacts=2)) == (2,)
    assert holding_counts(PlannerSettings(preferred_holding_contacts=1)) == (2,)
    assert holding_counts(
        PlannerSettings(min_holding_contacts=0, preferred_holding_contacts=3)
    ) == (3, 0)


def _run(planner: PlannerSettings, admissible_at, annealer=None, settings_seen=None):
    """plan_segments from 0 over the subgoals 1 and 2 (1-D poses) with a fake local
    planner that is admissible only when ``admissible_at(target, min_holding)``; returns
    the attempts' (target, depth, min_holding), the accepted count and the failure, and
    appends each attempt's annealer settings to ``settings_seen``."""
    annealer = annealer or AnnealerSettings(iterations=10)
    scene = SimpleNamespace(planner=planner, annealer=annealer)
    goals = np.array([[0.0], [1.0], [2.0]])
    path = SimpleNamespace(found=True, reason="", expansions=1)

    def local_plan(settings, state, target, min_holding):
        if settings_seen is not None:
            settings_seen.append(settings)
        ok = admissible_at(float(target[0]), min_holding)
        end = SimpleNamespace(pose=np.asarray(target, np.float64))
        return SimpleNamespace(
            admissible=ok,
            reason="" if ok else "no",
            end_state=end if ok else state,
            timings={},
        )

    state = SimpleNamespace(pose=np.array([0.0]))
    timings = dict(search_s=0.0, local_s=0.0, compile_s=0.0)
    _, accepted, attempts, _, _, failure = plan_segments(
        scene,
        state,
        lambda start, blocked: path,
        lambda p, blocked: goals,
        local_plan,
        lambda a, b, f: a + f * (b - a),
        SilentProgress(),
        timings,
    )
    return [(a.target[0], a.depth, a.min_holding) for a in attempts], len(accepted), failure


def test_a_segment_failing_at_the_preferred_count_is_retried_at_the_minimum_before_halving():
    planner = PlannerSettings(min_holding_contacts=2, preferred_holding_contacts=3)
    attempts, accepted, failure = _run(planner, lambda target, holding: target == 1 or holding == 2)
    assert failure == ""
    assert accepted == 2
    assert attempts == [(1.0, 0, 3), (2.0, 0, 3), (2.0, 0, 2)]


def test_without_a_preference_each_segment_is_tried_once_at_the_minimum():
    attempts, accepted, failure = _run(PlannerSettings(), lambda target, holding: True)
    assert (failure, accepted) == ("", 2)
    assert attempts == [(1.0, 0, 2), (2.0, 0, 2)]


def test_a_segment_failing_at_both_counts_is_halved_and_tried_at_both_again():
    planner = PlannerSettings(min_holding_contacts=2, preferred_holding_contacts=3)
    # The segment to 2 fails whole; its first half (to 1.5) is admissible at the minimum.
    attempts, accepted, failure = _run(
        planner, lambda target, holding: target == 1 or (holding == 2 and target != 2)
    )
    assert attempts[:5] == [(1.0, 0, 3), (2.0, 0, 3), (2.0, 0, 2), (1.5, 1, 3), (1.5, 1, 2)]


def test_only_a_segments_first_attempt_runs_the_first_settings_and_every_retry_the_retry_ones():
    planner = PlannerSettings(min_holding_contacts=2, preferred_holding_contacts=3)
    annealer = AnnealerSettings(
        iterations=10,
        cold_share=0.25,
        violation_weight=1.0,
        retry=(("cold_share", 0.75), ("violation_weight", 3.0)),
    )
    seen: list[AnnealerSettings] = []
    attempts, _, _ = _run(
        planner,
        lambda target, holding: target == 1 or (holding == 2 and target != 2),
        annealer,
        seen,
    )
    # (1, 0, 3) and (2, 0, 3) are first attempts; the rest retry (another count, halves).
    first = [depth == 0 and holding == 3 for _, depth, holding in attempts]
    assert first[:5] == [True, True, False, False, False]
    for is_first, settings in zip(first, seen, strict=True):
        expected = (0.25, 1.0) if is_first else (0.75, 3.0)
        assert (settings.cold_share, settings.violation_weight) == expected
        assert settings.restart_stalled == annealer.restart_stalled  # not in the retry table
    # A halving doubles the iterations, first settings or retry alike.
    assert [s.iterations for s in seen[:5]] == [10, 10, 10, 20, 20]
    assert len({s.seed for s in seen}) == len(seen)


def test_an_empty_retry_table_retries_with_the_first_settings():
    annealer = AnnealerSettings(iterations=10, retry=())
    seen: list[AnnealerSettings] = []
    _run(PlannerSettings(), lambda target, holding: target != 2, annealer, seen)
    assert len(seen) > 2
    for settings in seen:
        assert dataclasses.replace(settings, seed=0, iterations=10) == annealer
