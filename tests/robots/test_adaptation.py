"""The adaptation measures on hand-made distance series and pairs, and the schedule's
injection step of a round."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest
import yaml

from pushlab.robots.adaptation import (
    ENDED_BEFORE, MEASURED, NEVER, RECOVERED, REFUSED, AdaptationPlan, Pair, Recovery, RoundTrace, adaptation_summary, aligned,
    goal_distances, recovery,
)  # fmt: skip
from pushlab.robots.injection import load_schedule
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario
from tests.robots.simtools import with_rounds


def test_recovery_is_the_first_step_below_the_distance_at_the_injection():
    distances = np.array([100, 98, 97, 99, 101, 100, 96, 95], dtype=float)
    # At step 3 the box is 99 away; after steps 3, 4 it is 101, 100; after step 5, 96.
    assert recovery(distances, 3) == Recovery(RECOVERED, 3)
    assert recovery(distances, 0) == Recovery(RECOVERED, 1)
    assert recovery(distances, 6) == Recovery(RECOVERED, 1)


def test_a_box_that_never_gets_closer_again_never_recovers():
    distances = np.array([100, 90, 95, 96, 97, 90], dtype=float)  # back to 90, never below it
    assert recovery(distances, 1) == Recovery(NEVER)


def test_a_round_that_ended_before_the_injection_is_no_recovery():
    distances = np.array([100, 90, 80, 70], dtype=float)  # three steps
    assert recovery(distances, 3) == Recovery(ENDED_BEFORE)  # no step taken with the injection
    assert recovery(distances, 10) == Recovery(ENDED_BEFORE)
    assert recovery(distances, 2) == Recovery(RECOVERED, 1)


def test_the_window_is_nan_before_the_start_and_holds_the_last_distance_after_the_end():
    distances = np.array([10, 9, 8, 7], dtype=float)
    window = aligned(distances, 1, before=3, after=4)
    assert window.shape == (8,)
    assert np.isnan(window[:2]).all()
    assert window[2:].tolist() == [10, 9, 8, 7, 7, 7]


def test_goal_distances_start_at_the_scenario_and_follow_every_step(tiny_config):
    scenario = load_scenario("open")
    (result,) = run_rounds(RoundsPlan(with_rounds(tiny_config, step_cap=12), scenario, rounds=1, seed=3))
    distances = goal_distances(result, scenario)
    goal = (scenario.goal.x, scenario.goal.y)
    assert len(distances) == result.steps + 1 == 13
    assert distances[0] == pytest.approx(math.dist((scenario.box.x, scenario.box.y), goal))
    assert distances[1:].tolist() == pytest.approx([math.dist(r.box[:2], goal) for r in result.records])


def test_the_injection_step_of_a_round_is_its_first_event(tmp_path):
    path = tmp_path / "s.yaml"
    events = [
        {"round": "every", "step": 30, "action": "remove", "id": 1},
        {"round": 2, "step": 10, "action": "remove", "id": 2},
        {"round": 4, "step": 60, "action": "remove", "id": 3},
    ]
    path.write_text(yaml.safe_dump({"events": events}))
    schedule = load_schedule(path)
    assert [schedule.first_step(r) for r in range(5)] == [30, 30, 10, 30, 30]
    path.write_text(yaml.safe_dump({"events": events[1:]}))
    only = load_schedule(path)
    assert [only.first_step(r) for r in range(5)] == [None, None, 10, None, 60]
    plan = AdaptationPlan(only, 5, (0, 1), chunk=1)
    assert plan.rounds == (2, 4) and plan.conditions == ("untrained",)
    assert plan.total_rounds == 2 * 2 * 2 and len(plan.first_jobs()) == 8  # seeds x rounds x arms, one round a job


def trace(round_index, steps, *, success=True, carried_out=True, recovered=None, ga=0, sweeps=0, after=None, at=10):
    if steps <= at:
        found = Recovery(ENDED_BEFORE)
    else:
        found = Recovery(RECOVERED, recovered) if recovered is not None else Recovery(NEVER)
    after = max(steps - at, 0) if after is None else after
    return RoundTrace(round_index, at, steps, success, carried_out, found, after, ga, sweeps, (0.0,))


def test_the_summary_pairs_rounds_and_counts_the_unmeasured_apart():
    seed0 = [
        Pair(trace(0, 110, recovered=1, ga=30, carried_out=None), trace(0, 150, recovered=4, ga=60, sweeps=14)),
        Pair(trace(1, 60, recovered=2, ga=10, carried_out=None), trace(1, 90, success=False, ga=40)),
        Pair(trace(2, 8, carried_out=None), trace(2, 8)),  # over before step 10
    ]
    seed1 = [
        Pair(trace(0, 210, recovered=1, ga=50, carried_out=None), trace(0, 200, recovered=1, ga=40)),
        Pair(trace(1, 50, recovered=1, carried_out=None), trace(1, 50, carried_out=False)),  # the world refused the event
    ]
    assert [p.status for p in seed0 + seed1] == [MEASURED, MEASURED, ENDED_BEFORE, MEASURED, REFUSED]
    summary = adaptation_summary([seed0, seed1])
    assert (summary["pairs"], summary[MEASURED], summary[ENDED_BEFORE], summary[REFUSED]) == (5, 3, 1, 1)
    per_seed = [statistics.mean([40, 30]), -10.0]
    assert summary["extra_steps"]["per_seed"] == per_seed
    assert summary["extra_steps"]["mean"] == pytest.approx(statistics.mean(per_seed))
    assert summary["extra_steps"]["ci95"] is None  # two seeds: not enough for an interval
    thrice = adaptation_summary([seed0, seed1, seed0])["extra_steps"]  # per seed 35, -10, 35
    half = 4.303 * statistics.stdev([35, -10, 35]) / math.sqrt(3)
    assert thrice["ci95"] == pytest.approx([20 - half, 20 + half]) and thrice["ci95"][0] < 0  # a difference: not cut at 0
    assert summary["extra_steps"]["median"] == 30  # of 40, 30 and -10
    assert summary["steps"] == {"without": pytest.approx((110 + 60 + 210) / 3), "with": pytest.approx((150 + 90 + 200) / 3)}
    assert summary["success_rate"] == {"without": 1.0, "with": pytest.approx(2 / 3)}
    assert summary["recovery"]["with"] == {RECOVERED: 2, NEVER: 1, "mean": 2.5, "median": 2.5}
    assert summary["recovery"]["without"] == {RECOVERED: 3, NEVER: 0, "mean": pytest.approx(4 / 3), "median": 1.0}
    after_without, after_with = (100 + 50 + 200), (140 + 80 + 190)
    assert summary["after_injection"]["without"] == {"steps": after_without, "ga_share": pytest.approx(90 / after_without), "sweep_share": 0.0}
    assert summary["after_injection"]["with"] == {"steps": after_with, "ga_share": pytest.approx(140 / after_with), "sweep_share": pytest.approx(14 / after_with)}

    alone = adaptation_summary([seed0])
    assert alone["extra_steps"] == {"mean": 35.0, "ci95": None, "per_seed": [35.0], "median": 35.0}  # one seed: no interval
    nothing = adaptation_summary([[seed0[2]]])
    assert nothing["extra_steps"] == {"mean": None, "ci95": None, "per_seed": [], "median": None} and nothing["recovery"]["with"]["mean"] is None
