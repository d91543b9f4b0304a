"""The job scheduler: training chunks, the long chain, are handed out before anything else."""

from __future__ import annotations

from app.jobs import run_plan
from robots.experiment import TRAINED, TRAINING, UNTRAINED, JobResult, Plan, Protocol


class OneAtATime:
    """A backend that runs nothing: it records what it is given and finishes it at once."""

    workers = 1

    def __init__(self):
        self.submitted = []

    def submit(self, job):
        self.submitted.append(job)

    def next_result(self):
        job = self.submitted[-1]
        return JobResult(job, (7,) * job.count, (1.0,) * job.count, (True,) * job.count)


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
