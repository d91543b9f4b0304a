"""The experiment protocol: phases cut into jobs, chunked training equal to one long run,
ablations run beside the default, statistics."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
from simtools import with_rounds

from pushlab.core.knowledge import save_knowledge
from pushlab.robots.experiment import (
    TRAINED,
    TRAINING,
    UNTRAINED,
    Job,
    JobResult,
    Plan,
    Protocol,
    chunks,
    confidence_interval,
    continuing,
    diagnostics_summary,
    knowledge_path,
    phase_summary,
    ratio,
    rl_only,
    run_job,
    summarize_runs,
)
from pushlab.robots.lab import RoundDiagnostics
from pushlab.robots.rounds import RoundsPlan, train_rounds
from pushlab.robots.scenario import load_scenario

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


def diagnostics(steps: int, ga_steps: int = 0, coverage: tuple[float, ...] = (0.5, 0.5), **counts) -> RoundDiagnostics:
    fields = {"same_spot_picks": 0, "blocked_robot_periods": 0, "still_steps": 0, "tau_sum": 0.0, "blind_steps": (0, 0), **counts}
    return RoundDiagnostics(steps=steps, ga_steps=ga_steps, coverage=coverage, **fields)


def fake_result(job: Job, steps: int) -> JobResult:
    return JobResult(job, (steps,) * job.count, (1.0,) * job.count, (True,) * job.count, (diagnostics(steps),) * job.count)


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
    assert [d.steps for d in plan.runs()["sequential"][UNTRAINED][0]["diagnostics"]] == [3, 3, 6, 6, 9, 9]


def test_an_ablation_runs_the_whole_protocol_again_in_a_folder_of_its_own(tmp_path):
    plan = Plan(tmp_path, Protocol(untrained=1, training=2, trained=1), ("sequential",), (0,), chunk=1, ablations=("rl-only",))
    assert plan.variants == ("", "rl-only") and plan.total_rounds == 2 * 4
    first = plan.first_jobs()
    assert sorted((j.variant, j.phase) for j in first) == [("", TRAINING), ("", UNTRAINED), ("rl-only", TRAINING), ("rl-only", UNTRAINED)]
    start = next(j for j in first if j.variant == "rl-only" and j.phase == TRAINING)
    assert start.save == str(tmp_path / "rl-only" / "sequential" / "seed0" / "knowledge.npz")
    assert knowledge_path(tmp_path, "sequential", 0) == tmp_path / "sequential" / "seed0" / "knowledge.npz"  # the default's, as ever
    (following,) = plan.finished(fake_result(start, 4))
    assert (following.variant, following.knowledge) == ("rl-only", start.save)
    (trained,) = plan.finished(fake_result(following, 4))
    assert (trained.variant, trained.phase, trained.knowledge) == ("rl-only", TRAINED, start.save)
    plan.finished(fake_result(trained, 2))
    assert plan.runs("rl-only")["sequential"][TRAINED][0]["steps"] == [2]
    assert plan.runs() == {}  # the default has finished nothing
    assert not plan.complete


def test_rl_only_takes_the_ga_out_of_the_jobs_it_runs(quick, scenario):
    assert rl_only(quick).arbitration.rl_probability == 1.0 and quick.arbitration.rl_probability < 1.0
    default = run_job(quick, scenario, Job("sequential", 0, UNTRAINED, 0, 2))
    ablated = run_job(quick, scenario, Job("sequential", 0, UNTRAINED, 0, 2, variant="rl-only"))
    assert sum(d.ga_steps for d in default.diagnostics) > 0
    assert [d.ga_steps for d in ablated.diagnostics] == [0, 0]
    assert [d.steps for d in ablated.diagnostics] == list(ablated.steps)
    assert pickle.loads(pickle.dumps(ablated)) == ablated  # it travels to and from worker processes and Ray


def test_training_in_chunks_equals_one_long_run(quick, scenario, tmp_path):
    assert quick.learning.tau_on_load == "restart"  # rounds from a knowledge base start at tau0; a chunk must not
    whole, learner = train_rounds(RoundsPlan(quick, scenario, rounds=4, seed=3))
    kb = tmp_path / "kb.npz"
    first, learned = train_rounds(RoundsPlan(continuing(quick), scenario, rounds=2, seed=3))
    save_knowledge(kb, learned, quick.state)
    rest, resumed = train_rounds(RoundsPlan(continuing(quick), scenario, rounds=2, seed=3, knowledge=kb, first=2))
    assert [(r.round, r.steps, r.total_reward) for r in first + rest] == [(r.round, r.steps, r.total_reward) for r in whole]
    assert resumed.steps == learner.steps and resumed.tau == learner.tau
    for a, b in zip(resumed.tables, learner.tables):
        sa, va = a.to_arrays()
        sb, vb = b.to_arrays()
        order_a, order_b = np.argsort(sa), np.argsort(sb)
        assert np.array_equal(sa[order_a], sb[order_b]) and np.array_equal(va[order_a], vb[order_b])


def test_training_carries_what_is_learned_from_round_to_round(quick, scenario):
    results, learner = train_rounds(RoundsPlan(quick, scenario, rounds=3, seed=1))
    assert learner.steps == sum(r.steps for r in results)
    assert learner.tau == pytest.approx(max(quick.learning.tau0 * quick.learning.tau_decay**learner.steps, quick.learning.tau_min))


def test_a_training_job_saves_the_knowledge_base_its_successor_loads(quick, scenario, tmp_path):
    kb = str(tmp_path / "knowledge.npz")
    first = run_job(quick, scenario, Job("single", 2, TRAINING, 0, 1, save=kb))
    second = run_job(quick, scenario, Job("single", 2, TRAINING, 1, 1, knowledge=kb, save=kb))
    whole, _ = train_rounds(RoundsPlan(quick, scenario, rounds=2, seed=2, algorithm="single"))
    assert first.steps + second.steps == tuple(r.steps for r in whole)
    assert first.rewards + second.rewards == tuple(r.total_reward for r in whole)  # tau carried over, not restarted
    evaluated = run_job(quick, scenario, Job("single", 2, TRAINED, 0, 2, knowledge=kb))
    assert len(evaluated.steps) == 2


def test_confidence_interval_uses_students_t():
    values = [10.0, 12.0, 11.0, 13.0, 9.0]
    low, high = confidence_interval(values)
    half = 2.776 * np.std(values, ddof=1) / math.sqrt(5)
    assert (low, high) == pytest.approx((11.0 - half, 11.0 + half))
    assert confidence_interval([4.0]) is None


def test_two_seeds_give_no_interval():
    # t = 12.7 for two seeds: the mean 534 of 409 and 659 would get -1054 to 2122.
    assert confidence_interval([409.0, 659.0]) is None and confidence_interval([409.0, 659.0], least=0.0) is None
    assert phase_summary([run_of([409]), run_of([659])])["steps"]["ci95"] is None
    assert ratio([run_of([100]), run_of([100])], [run_of([50]), run_of([200])])["ci95"] is None


def test_an_interval_of_what_cannot_be_negative_is_cut_at_zero():
    values = [10.0, 20.0, 400.0]  # mean 143.3, half-width 4.303 * 222.3 / sqrt(3) = 552.4
    half = 4.303 * np.std(values, ddof=1) / math.sqrt(3)
    assert confidence_interval(values) == pytest.approx([143.333 - half, 143.333 + half], rel=1e-4)  # a difference: as it is
    assert confidence_interval(values)[0] == pytest.approx(-409.0, abs=0.1)
    assert confidence_interval(values, least=0.0) == pytest.approx([0.0, 143.333 + half], rel=1e-4)
    steps = phase_summary([run_of([10]), run_of([20]), run_of([400])])["steps"]
    assert steps["ci95"] == pytest.approx([0.0, 695.7], abs=0.1)
    ratios = ratio([run_of([10]), run_of([20]), run_of([400])], [run_of([100])] * 3)  # per seed 0.1, 0.2, 4.0
    assert ratios["ci95"][0] == 0.0 and ratios["ci95"][1] == pytest.approx(4.3 / 3 + 4.303 * np.std([0.1, 0.2, 4.0], ddof=1) / math.sqrt(3))


def run_of(steps, reward_per_step=0.5):
    return {
        "steps": list(steps), "reward": [s * reward_per_step for s in steps], "success": [True] * len(steps),
        "diagnostics": [diagnostics(s) for s in steps],
    }  # fmt: skip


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


def test_diagnostics_are_pooled_over_the_rounds_and_seeds_of_a_phase():
    first_seed = {"diagnostics": [
        diagnostics(100, ga_steps=30, same_spot_picks=4, blocked_robot_periods=6, still_steps=10, tau_sum=50.0, coverage=(0.1, 0.2)),
        diagnostics(300, ga_steps=90, same_spot_picks=8, blocked_robot_periods=2, still_steps=30, tau_sum=90.0, coverage=(0.3, 0.4)),
    ]}  # fmt: skip
    second_seed = {"diagnostics": [diagnostics(100, ga_steps=0, coverage=(0.5, 0.9), blind_steps=(20, 70))]}
    first_seed["diagnostics"][0] = dataclasses.replace(first_seed["diagnostics"][0], blind_steps=(50, 100))
    summary = diagnostics_summary([first_seed, second_seed])
    assert summary["blind_share"] == pytest.approx([70 / 500, 170 / 500])  # per table, pooled over the steps
    assert summary["same_spot_picks_per_100_steps"] == pytest.approx(100 * 12 / 500)
    assert summary["blocked_robot_periods_per_100_steps"] == pytest.approx(100 * 8 / 500)
    assert summary["ga_share"] == pytest.approx(120 / 500)
    assert summary["still_share"] == pytest.approx(40 / 500)
    assert summary["mean_tau"] == pytest.approx(140 / 500)
    assert summary["coverage"] == pytest.approx([0.3, 0.5])  # per table, mean over the three rounds
    assert summary["coverage_last"] == pytest.approx([0.4, 0.65])  # per table, each seed's last round, mean over seeds
    assert phase_summary([run_of([100, 300])])["diagnostics"]["ga_share"] == 0.0


def test_a_phase_without_steps_has_no_shares():
    summary = diagnostics_summary([{"diagnostics": [diagnostics(0)]}, {"diagnostics": []}])
    assert summary["ga_share"] is None and summary["mean_tau"] is None
    assert summary["coverage"] == summary["coverage_last"] == [0.5, 0.5]
    assert summary["blind_share"] is None
