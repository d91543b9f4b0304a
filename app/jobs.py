"""Where an experiment's jobs run: local worker processes, or a Ray cluster.

Both keep at most one job per worker in flight and pick the next ready job themselves,
training chunks first (they form the long chain), so the order in which jobs are handed out
follows the plan, not a queue. Jobs are pure functions of their description: the backend
and the worker count never change a result.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
from collections.abc import Callable

from robots.experiment import TRAINING, Job, JobResult, Plan, run_job

BACKENDS = ("local", "ray")


class BackendError(Exception):
    """A backend that cannot start (Ray missing, a cluster not reachable): one line."""


def run_plan(plan: Plan, backend, on_result: Callable[[JobResult], None]) -> None:
    """Run every job of ``plan`` on ``backend``; ``on_result`` sees each finished job."""
    ready = plan.first_jobs()
    in_flight = 0
    while ready or in_flight:
        while ready and in_flight < backend.workers:
            ready.sort(key=lambda job: job.phase != TRAINING)
            backend.submit(ready.pop(0))
            in_flight += 1
        result = backend.next_result()
        in_flight -= 1
        on_result(result)
        ready += plan.finished(result)


# -- local processes ------------------------------------------------------------------------------

_worker_setup: tuple | None = None


def _start_worker(config, scenario) -> None:
    # Ctrl-C is the main process's to handle: it stops the workers and keeps what finished.
    # It stops them with SIGTERM, which must end a worker at once, not run the handler the
    # command line installed before forking (an exception raised inside a physics callback
    # would be printed and ignored, and the worker would go on).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    global _worker_setup
    _worker_setup = (config, scenario)


def _run_in_worker(job: Job) -> JobResult:
    config, scenario = _worker_setup
    return run_job(config, scenario, job)


class LocalBackend:
    """``workers`` processes on this machine."""

    def __init__(self, config, scenario, workers: int):
        self.workers = workers
        self._done: queue.Queue = queue.Queue()
        self._pool = multiprocessing.get_context("fork").Pool(workers, initializer=_start_worker, initargs=(config, scenario))

    def submit(self, job: Job) -> None:
        self._pool.apply_async(_run_in_worker, (job,), callback=self._done.put, error_callback=self._done.put)

    def next_result(self) -> JobResult:
        result = self._done.get()
        if isinstance(result, BaseException):
            raise result
        return result

    def close(self) -> None:
        self._pool.close()
        self._pool.join()

    def stop(self) -> None:
        """Stop at once; unfinished jobs are lost (their knowledge-base saves are atomic)."""
        self._pool.terminate()
        self._pool.join()


# -- Ray ----------------------------------------------------------------------------------------


class RayBackend:
    """Jobs as Ray tasks, on the cluster at ``address`` or on a Ray started here."""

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
        self._pending: list = []

    def submit(self, job: Job) -> None:
        self._pending.append(self._task.remote(self._setup, job))

    def next_result(self) -> JobResult:
        (done,), self._pending = self._ray.wait(self._pending, num_returns=1)
        return self._ray.get(done)

    def close(self) -> None:
        self._ray.shutdown()

    def stop(self) -> None:
        for ref in self._pending:
            self._ray.cancel(ref, force=True)
        self._ray.shutdown()


def _run_as_ray_task(setup: tuple, job: Job) -> JobResult:
    config, scenario = setup
    return run_job(config, scenario, job)


def make_backend(name: str, config, scenario, *, workers: int | None, address: str | None):
    if name == "ray":
        return RayBackend(config, scenario, workers, address)
    if address:
        raise BackendError("--address is for the ray backend")
    return LocalBackend(config, scenario, workers or 2)
