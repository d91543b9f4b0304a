"""Where an experiment's jobs run: local worker processes, or a Ray cluster.

Both keep at most one job per worker in flight and pick the next ready job themselves,
training chunks first (they form the long chain), so the order in which jobs are handed out
follows the plan, not a queue. A job is any description with ``run(config, scenario,
on_round)`` and a ``phase`` (the paper experiment's ``Job``, the adaptation experiment's
``AdaptationJob``); jobs are pure functions of their description: the backend and the
worker count never change a result.

While a job runs, its worker reports each round it finishes, so progress can be shown per
round. Both backends deliver a job's reports before its result.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass

from ...core.errors import InputError
from ...robots.experiment import TRAINING, Job, JobResult, Plan

BACKENDS = ("local", "ray")


class BackendError(InputError):
    """A backend that cannot start (Ray missing, a cluster not reachable): one line."""


@dataclass(frozen=True)
class RoundDone:
    """A running job's report: one of its rounds finished, after ``steps`` decision steps."""

    job: Job
    steps: int


def run_plan(plan: Plan, backend, on_result: Callable[[JobResult], None], on_round: Callable[[RoundDone], None] | None = None) -> None:
    """Run every job of ``plan`` on ``backend``; ``on_result`` sees each finished job, ``on_round``
    each round a running job reports finished."""
    ready = plan.first_jobs()
    in_flight = 0
    while ready or in_flight:
        while ready and in_flight < backend.workers:
            ready.sort(key=lambda job: job.phase != TRAINING)
            backend.submit(ready.pop(0))
            in_flight += 1
        event = backend.next_event()
        if isinstance(event, RoundDone):
            if on_round is not None:
                on_round(event)
            continue
        in_flight -= 1
        on_result(event)
        ready += plan.finished(event)


# -- local processes ------------------------------------------------------------------------------

_worker_setup: tuple | None = None


def _start_worker(config, scenario, to_parent) -> None:
    # Ctrl-C is the main process's to handle: it stops the workers and keeps what finished.
    # It stops them with SIGTERM, which must end a worker at once, not run the handler the
    # command line installed before forking (an exception raised inside a physics callback
    # would be printed and ignored, and the worker would go on).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    global _worker_setup
    _worker_setup = (config, scenario, to_parent)


def _run_in_worker(job: Job) -> None:
    config, scenario, to_parent = _worker_setup
    to_parent.put(job.run(config, scenario, on_round=lambda steps: to_parent.put(RoundDone(job, steps))))


class LocalBackend:
    """``workers`` processes on this machine.

    A worker writes each round's report and then the job's result into one pipe (a small
    write each, so a worker can still be killed at any moment), so they arrive in order; a
    thread forwards them into the queue the pool puts a failed job's error into.
    """

    def __init__(self, config, scenario, workers: int):
        self.workers = workers
        context = multiprocessing.get_context("fork")
        self._events: queue.Queue = queue.Queue()
        self._from_workers = context.SimpleQueue()
        self._pool = context.Pool(workers, initializer=_start_worker, initargs=(config, scenario, self._from_workers))
        self._forwarder = threading.Thread(target=self._forward, name="from workers", daemon=True)
        self._forwarder.start()

    def _forward(self) -> None:
        while (event := self._from_workers.get()) is not None:
            self._events.put(event)

    def submit(self, job: Job) -> None:
        self._pool.apply_async(_run_in_worker, (job,), error_callback=self._events.put)

    def next_event(self) -> JobResult | RoundDone:
        event = self._events.get()
        if isinstance(event, BaseException):
            raise event
        return event

    def close(self) -> None:
        self._pool.close()
        self._pool.join()
        self._from_workers.put(None)  # every worker has ended: the forwarder has nothing more to read
        self._forwarder.join()

    def stop(self) -> None:
        """Stop at once; unfinished jobs are lost (their knowledge-base saves are atomic)."""
        self._pool.terminate()
        self._pool.join()
        # The forwarder is left to end with the program: a killed worker may have left the pipe unusable.


# -- Ray ----------------------------------------------------------------------------------------


class RayBackend:
    """Jobs as Ray tasks, on the cluster at ``address`` or on a Ray started here."""

    POLL_S = 0.25  # how often round reports are collected while no task finishes

    def __init__(self, config, scenario, workers: int | None, address: str | None):
        try:
            import ray
        except ImportError:
            raise BackendError("the ray backend needs Ray: pip install 'pushlab[ray]'") from None
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        self._ray = ray
        options = {"include_dashboard": False, "log_to_driver": False, "logging_level": "ERROR"}
        try:
            if address:
                ray.init(address=address, **options)
            else:
                ray.init(num_cpus=workers, **options)
        except Exception as err:  # noqa: BLE001 - Ray raises many kinds; each becomes one line
            raise BackendError(f"cannot start Ray{f' at {address}' if address else ''}: {err}".splitlines()[0]) from None
        self.workers = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._setup = ray.put((config, scenario))
        self._task = ray.remote(_run_as_ray_task)
        self._reports = ray.remote(num_cpus=0)(RoundReports).remote()  # takes no worker's CPU
        self._pending: list = []
        self._events: list = []

    def submit(self, job: Job) -> None:
        self._pending.append(self._task.remote(self._setup, self._reports, job))

    def next_event(self) -> JobResult | RoundDone:
        # Polled: the tasks' reports wait in an actor until taken, results as the tasks' returns.
        while not self._events:
            done, self._pending = self._ray.wait(self._pending, num_returns=1, timeout=self.POLL_S)
            self._events += self._ray.get(self._reports.take.remote())
            self._events += self._ray.get(done)
        return self._events.pop(0)

    def close(self) -> None:
        self._ray.shutdown()

    def stop(self) -> None:
        for ref in self._pending:
            self._ray.cancel(ref, force=True)
        self._ray.shutdown()


class RoundReports:
    """The Ray tasks' round reports, kept until the driver takes them (run as a Ray actor)."""

    def __init__(self):
        self._reports: list[RoundDone] = []

    def add(self, report: RoundDone) -> None:
        self._reports.append(report)

    def take(self) -> list[RoundDone]:
        reports, self._reports = self._reports, []
        return reports


def _run_as_ray_task(setup: tuple, reports, job: Job) -> JobResult:
    import ray

    config, scenario = setup
    last: list = []  # the last report sent

    def report(steps: int) -> None:
        # Sent without waiting for the actor: a round never waits on progress.
        last[:] = [reports.add.remote(RoundDone(job, steps))]

    result = job.run(config, scenario, on_round=report)
    # The actor runs one caller's calls in order: once the last report is in, all are, so the
    # driver, which takes the reports after it sees the result, takes them in order before it.
    ray.get(last)
    return result


def make_backend(name: str, config, scenario, *, workers: int | None, address: str | None):
    if name == "ray":
        return RayBackend(config, scenario, workers, address)
    if address:
        raise BackendError("--address is for the ray backend")
    return LocalBackend(config, scenario, workers or 2)
