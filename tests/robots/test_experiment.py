"""The experiment protocol: phases cut into jobs, chunked training equal to one long run, statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from simtools import with_rounds

from core.knowledge import save_knowledge
from robots.experiment import (
    TRAINED,
    TRAINING,
    UNTRAINED,
    Job,
    JobResult,
    Plan,
    Protocol,
    chunks,
    confidence_interval,
    knowledge_path,
    phase_summary,
    ratio,
    run_job,
    summarize_runs,
)
from robots.rounds import train_rounds
from robots.scenario import load_scenario

CAP = 40  # short rounds: these tests check the plumbing, not what is learned


@pytest.fixture(scope="module")
def quick(tiny_config):
    return with_rounds(tiny_config, step_cap=CAP)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("open")


def test_scaled_protocol_keeps_at_least_one_round_per_phase():
    assert Protocol().scaled(0.1) == Protocol(50, 100, 50)
    assert Protocol().scaled(0.0001) == Protocol(1, 1, 1)
    assert Protocol(3, 5, 7).rounds(TRAINING) == 5


@pytest.mark.parametrize("total, size", [(1, 25), (25, 25), (26, 25), (100, 7)])
def test_chunks_cover_a_phase_exactly_once(total, size):
    parts = chunks(total, size)
    covered = [r for first, count in parts for r in range(first, first + count)]
    assert covered == list(range(total))
    assert all(1 <= count <= size for _, count in parts)


def fake_result(job: Job, steps: int) -> JobResult:
    return JobResult(job, (steps,) * job.count, (1.0,) * job.count, (True,) * job.count)


def test_plan_chains_training_and_releases_trained_rounds_at_its_end(tmp_path):
    plan = Plan(tmp_path, Protocol(untrained=3, training=4, trained=2), ("sequential", "single"), (0, 1), chunk=2)
    first = plan.first_jobs()
    # Every (algorithm, seed): its first training chunk and all its untrained chunks.
    assert sorted((j.algorithm, j.seed, j.first) for j in first if j.phase == TRAINING) == [
        (a, s, 0) for a in ("sequential", "single") for s in (0, 1)
    ]
    assert sorted((j.algorithm, j.seed, j.first, j.count) for j in first if j.phase == UNTRAINED) == sorted(
        (a, s, f, c) for a in ("sequential", "single") for s in (0, 1) for f, c in ((0, 2), (2, 1))
    )
    start = next(j for j in first if j.phase == TRAINING and j.algorithm == "single" and j.seed == 1)
    kb = str(knowledge_path(tmp_path, "single", 1))
    assert (start.first, start.count, start.knowledge, start.save) == (0, 2, None, kb)
    (following,) = plan.finished(fake_result(start, 10))
    assert (following.phase, following.first, following.knowledge, following.save) == (TRAINING, 2, kb, kb)
    trained = plan.finished(fake_result(following, 8))
    assert [(j.phase, j.first, j.count, j.knowledge) for j in trained] == [(TRAINED, 0, 2, kb)]
    assert plan.finished(fake_result(trained[0], 5)) == []
    runs = plan.runs()
    assert runs["single"][TRAINING][1]["steps"] == [10, 10, 8, 8]
    assert runs["single"][TRAINED][1]["steps"] == [5, 5]
    assert runs["single"][TRAINING][0]["steps"] == []  # seed 0 has not finished anything
    assert not plan.complete


def test_rounds_of_a_phase_stop_at_the_first_missing_chunk(tmp_path):
    plan = Plan(tmp_path, Protocol(untrained=6, training=1, trained=1), ("sequential",), (0,), chunk=2)
    jobs = {j.first: j for j in plan.first_jobs() if j.phase == UNTRAINED}
    plan.finished(fake_result(jobs[0], 3))
    plan.finished(fake_result(jobs[4], 9))  # finished out of order: not yet part of the run
    assert plan.runs()["sequential"][UNTRAINED][0]["steps"] == [3, 3]
    plan.finished(fake_result(jobs[2], 6))
    assert plan.runs()["sequential"][UNTRAINED][0]["steps"] == [3, 3, 6, 6, 9, 9]


def test_training_in_chunks_equals_one_long_run(quick, scenario, tmp_path):
    whole, learner = train_rounds(quick, scenario, rounds=4, seed=3)
    kb = tmp_path / "kb.npz"
    first, learned = train_rounds(quick, scenario, rounds=2, seed=3)
    save_knowledge(kb, learned, quick.state)
    rest, resumed = train_rounds(quick, scenario, rounds=2, seed=3, knowledge=kb, first=2)
    assert [(r.round, r.steps, r.total_reward) for r in first + rest] == [(r.round, r.steps, r.total_reward) for r in whole]
    assert resumed.steps == learner.steps and resumed.tau == learner.tau
    for a, b in zip(resumed.tables, learner.tables):
        sa, va = a.to_arrays()
        sb, vb = b.to_arrays()
        order_a, order_b = np.argsort(sa), np.argsort(sb)
        assert np.array_equal(sa[order_a], sb[order_b]) and np.array_equal(va[order_a], vb[order_b])


def test_training_carries_what_is_learned_from_round_to_round(quick, scenario):
    results, learner = train_rounds(quick, scenario, rounds=3, seed=1)
    assert learner.steps == sum(r.steps for r in results)
    assert learner.tau == pytest.approx(max(quick.learning.tau0 * quick.learning.tau_decay**learner.steps, quick.learning.tau_min))


def test_a_training_job_saves_the_knowledge_base_its_successor_loads(quick, scenario, tmp_path):
    kb = str(tmp_path / "knowledge.npz")
    first = run_job(quick, scenario, Job("single", 2, TRAINING, 0, 1, save=kb))
    second = run_job(quick, scenario, Job("single", 2, TRAINING, 1, 1, knowledge=kb, save=kb))
    whole, _ = train_rounds(quick, scenario, rounds=2, seed=2, algorithm="single")
    assert first.steps + second.steps == tuple(r.steps for r in whole)
    evaluated = run_job(quick, scenario, Job("single", 2, TRAINED, 0, 2, knowledge=kb))
    assert len(evaluated.steps) == 2


def test_confidence_interval_uses_students_t():
    values = [10.0, 12.0, 11.0, 13.0, 9.0]
    low, high = confidence_interval(values)
    half = 2.776 * np.std(values, ddof=1) / math.sqrt(5)
    assert (low, high) == pytest.approx((11.0 - half, 11.0 + half))
    assert confidence_interval([4.0]) is None


def run_of(steps, reward_per_step=0.5):
    return {"steps": list(steps), "reward": [s * reward_per_step for s in steps], "success": [True] * len(steps)}


def test_phase_summary_and_ratios_over_seeds():
    untrained = [run_of([100, 300]), run_of([200, 200])]
    trained = [run_of([50, 50]), run_of([100, 100])]
    summary = phase_summary(untrained)
    assert summary["rounds"] == 4
    assert summary["steps"]["mean"] == 200 and summary["steps"]["median"] == 200
    assert summary["steps"]["std"] == pytest.approx(np.std([100, 300, 200, 200]))
    assert summary["reward_per_step"] == pytest.approx(0.5)
    assert summary["success_rate"] == 1.0
    r = ratio(trained, untrained)
    assert r["per_seed"] == pytest.approx([0.25, 0.5]) and r["value"] == pytest.approx(0.375)
    single = [run_of([150, 150]), run_of([200, 200])]
    _, ratios = summarize_runs({"sequential": {UNTRAINED: untrained, TRAINED: trained}, "single": {TRAINED: single}})
    assert ratios["trained_over_untrained"]["value"] == pytest.approx(0.375)
    assert ratios["single_over_sequential"]["per_seed"] == pytest.approx([3.0, 2.0])
    _, partial = summarize_runs({"sequential": {UNTRAINED: untrained}})
    assert partial == {"trained_over_untrained": None, "single_over_sequential": None}
