"""The job scheduler: training chunks, the long chain, are handed out before anything else;
running jobs report each finished round, and the progress counts them once."""

from __future__ import annotations

import csv
import dataclasses

import pytest

import pushlab.app.experiments.paper
from pushlab.app.experiments.jobs import LocalBackend, RoundDone, make_backend, run_plan
from pushlab.app.experiments.paper import RoundsDone, run_experiment
from pushlab.robots.experiment import TRAINED, TRAINING, UNTRAINED, Job, JobResult, Plan, Protocol
from pushlab.robots.lab import RoundDiagnostics
from pushlab.robots.scenario import load_scenario


def result_of(job: Job, steps: tuple[int, ...]) -> JobResult:
    """A finished job's result with made-up rounds of ``steps`` each."""
    n = len(steps)
    diagnostics = tuple(RoundDiagnostics(s, 0, 0, 0, 0, 0.0, (0.0,), (0,)) for s in steps)
    return JobResult(job, steps, (1.0,) * n, (True,) * n, diagnostics)


class OneAtATime:
    """A backend that runs nothing: it records what it is given and finishes it at once."""

    workers = 1

    def __init__(self):
        self.submitted = []

    def submit(self, job):
        self.submitted.append(job)

    def next_event(self):
        job = self.submitted[-1]
        return result_of(job, (7,) * job.count)


def test_training_chunks_go_first_and_trained_rounds_follow_training(tmp_path):
    plan = Plan(tmp_path, Protocol(untrained=4, training=4, trained=2), ("sequential",), (0,), chunk=2)
    backend = OneAtATime()
    finished = []
    run_plan(plan, backend, finished.append)
    order = [(job.phase, job.first) for job in backend.submitted]
    # The chain of training chunks, then the trained chunks it released and the untrained ones.
    assert order[:2] == [(TRAINING, 0), (TRAINING, 2)]
    assert sorted(order[2:]) == sorted([(TRAINED, 0), (UNTRAINED, 0), (UNTRAINED, 2)])
    assert len(finished) == 5 and plan.complete
    assert plan.runs()["sequential"][TRAINING][0]["steps"] == [7, 7, 7, 7]


def test_an_ablations_jobs_run_in_the_same_plan_training_first(tmp_path):
    plan = Plan(tmp_path, Protocol(untrained=2, training=2, trained=2), ("sequential",), (0,), chunk=2, ablations=("rl-only",))
    backend = OneAtATime()
    run_plan(plan, backend, lambda result: None)
    order = [(job.variant, job.phase) for job in backend.submitted]
    assert order[:2] == [("", TRAINING), ("rl-only", TRAINING)]
    assert sorted(order) == sorted((variant, phase) for variant in ("", "rl-only") for phase in (UNTRAINED, TRAINING, TRAINED))
    assert plan.complete and plan.runs("rl-only")["sequential"][TRAINED][0]["steps"] == [7, 7]


def rows(path):
    return list(csv.DictReader(open(path)))


def quick(config, cap=15):
    return dataclasses.replace(config, rounds=dataclasses.replace(config.rounds, step_cap=cap))


def run_small_plan(backend, folder):
    """2 chunks of 3 untrained rounds, 1 training and 1 trained round; every event, in order."""
    plan = Plan(folder, Protocol(untrained=6, training=1, trained=1), ("sequential",), (0,), chunk=3)
    (folder / "sequential" / "seed0").mkdir(parents=True)
    events = []
    try:
        run_plan(plan, backend, events.append, events.append)
    finally:
        backend.close()
    assert plan.complete
    return events


def assert_each_round_reported_before_its_jobs_result(events):
    results = [e for e in events if isinstance(e, JobResult)]
    assert len(results) == 4
    for result in results:
        reports = [e for e in events[: events.index(result)] if isinstance(e, RoundDone) and e.job == result.job]
        assert [r.steps for r in reports] == list(result.steps)


def test_local_workers_report_every_round_before_its_jobs_result(tiny_config, tmp_path):
    backend = LocalBackend(quick(tiny_config), load_scenario("open"), workers=2)
    assert_each_round_reported_before_its_jobs_result(run_small_plan(backend, tmp_path))


def test_the_experiment_progress_moves_once_per_finished_round(tiny_config, tmp_path, monkeypatch):
    updates = []

    class Recorder:
        def __init__(self, label, total):
            self.total = total

        def update(self, rounds, steps):
            updates.append((rounds, steps))

        def close(self):
            pass

    monkeypatch.setattr(pushlab.app.experiments.paper, "Progress", Recorder)
    config, scenario = quick(tiny_config), load_scenario("open")
    results = run_experiment(
        config, scenario, tmp_path, protocol=Protocol(untrained=6, training=1, trained=1), scale=1.0, algorithms=("sequential",),
        seeds=(0,), backend="local", workers=2, address=None, chunk=3, ablations=("rl-only",),
    )  # fmt: skip
    assert results["complete"] is True
    rounds = [r for r, _ in updates]
    # Per variant (the default and rl-only): 2 chunks of 3 untrained rounds, 1 training, 1 trained: each round once.
    assert rounds == list(range(1, 17))
    steps = [s for _, s in updates]
    written = [
        int(row["steps"])
        for folder in (tmp_path, tmp_path / "rl-only")
        for phase in ("untrained", "training", "trained")
        for row in rows(folder / "sequential" / "seed0" / f"{phase}.csv")
    ]
    assert steps == sorted(steps) and steps[-1] == sum(written)


def test_rounds_reported_after_their_jobs_result_are_not_counted_again():
    job, other = Job("sequential", 0, UNTRAINED, 0, 3), Job("sequential", 0, UNTRAINED, 3, 1)
    done = RoundsDone()
    assert done.round_finished(RoundDone(other, 5))
    assert not done.job_finished(result_of(other, (5,)))  # all its rounds already counted
    assert done.round_finished(RoundDone(job, 10))
    assert done.job_finished(result_of(job, (10, 20, 30)))  # two rounds unreported
    assert (done.rounds, done.steps) == (4, 65)
    assert not done.round_finished(RoundDone(job, 20))  # late (a backend may deliver it so)
    assert (done.rounds, done.steps) == (4, 65)


@pytest.mark.slow
def test_ray_tasks_report_every_round_before_their_jobs_result(tiny_config, tmp_path):
    pytest.importorskip("ray")
    backend = make_backend("ray", quick(tiny_config), load_scenario("open"), workers=2, address=None)
    assert_each_round_reported_before_its_jobs_result(run_small_plan(backend, tmp_path))
