"""The pipeline's holding preference (``planner.preferred_holding_contacts``): a segment is
tried with the preferred count of holding contacts first and at ``min_holding_contacts``
only where that fails, before any halving."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np

from reconfig.config.settings import PlannerSettings
from reconfig.pipeline import SilentProgress, holding_counts, plan_segments


def test_holding_counts_put_the_preferred_count_first():
    assert holding_counts(PlannerSettings()) == (2,)
    assert holding_counts(PlannerSettings(preferred_holding_contacts=3)) == (3, 2)
    assert holding_counts(PlannerSettings(preferred_holding_contacts=2)) == (2,)
    assert holding_counts(PlannerSettings(preferred_holding_contacts=1)) == (2,)
    assert holding_counts(
        PlannerSettings(min_holding_contacts=0, preferred_holding_contacts=3)
    ) == (3, 0)


def _run(planner: PlannerSettings, admissible_at):
    """plan_segments from 0 over the subgoals 1 and 2 (1-D poses) with a fake local
    planner that is admissible only when ``admissible_at(target, min_holding)``; returns
    the attempts' (target, depth, min_holding), the accepted count and the failure."""
    annealer = dataclasses.make_dataclass("Annealer", ["seed", "iterations"])(0, 10)
    scene = SimpleNamespace(planner=planner, annealer=annealer)
    goals = np.array([[0.0], [1.0], [2.0]])
    path = SimpleNamespace(found=True, reason="", expansions=1)

    def local_plan(settings, state, target, min_holding):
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
