"""Adaptation to an injection, measured: every round run twice on the same random streams,
without and with a schedule of obstacle injections, and what the injection cost.

Round r of seed s draws from ``round_seed(s, r)`` in both runs, so the two are the same
round up to the injection step (the step of the round's first scheduled event; ``every``
events count in every round) and differ only by what the injection changed. Rounds the
schedule leaves alone would be the same twice and are not run.

Per pair of rounds (``Pair``):
- *extra steps*: steps with the injection minus steps without;
- *recovery*: decision steps from the injection until the box's distance to the goal falls
  below its value at the injection (``recovery``); measured from the same step in the round
  without, it is the baseline of how fast the box makes headway anyway;
- after the injection step, the share of steps the GA won and the share in which a robot swept.

A pair counts only when the injection took place: the round lasted past the injection step
(else it *ended before the injection*) and the world accepted one of the events of that step
(else it was *refused*, e.g. the box stood there). Both kinds are counted apart.

Jobs cut the work as the paper experiment's do (one condition, seed, arm and chunk of rounds
each) and run on the same backends: results do not depend on the worker count.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.actions import ActionSet
from ..core.arbitration import GA
from .config import LabConfig
from .experiment import TRAINED, UNTRAINED, chunks, confidence_interval
from .injection import InjectionLog, Schedule
from .lab import RoundResult
from .rounds import RoundsPlan, run_rounds
from .scenario import Scenario

CONDITIONS = (UNTRAINED, TRAINED)  # empty tables every round; the knowledge base reloaded every round
WITHOUT, WITH = "without", "with"  # the arms: the round without and with the schedule
ARMS = (WITHOUT, WITH)
CHUNK = 5  # rounds per job: the experiment has tens of rounds per seed, not hundreds
BEFORE, AFTER = 50, 300  # the figure's window: steps before and after the injection step

MEASURED, ENDED_BEFORE, REFUSED = "measured", "ended_before_injection", "refused"
RECOVERED, NEVER = "recovered", "never"


# -- the measures, on one round's distances --------------------------------------------------------


def goal_distances(result: RoundResult, scenario: Scenario) -> np.ndarray:
    """The box centre's distance to the goal at the start and after each step: entry k is the
    distance as step k begins (entry 0 the scenario's start, the last as the round ends)."""
    gx, gy = scenario.goal.x, scenario.goal.y
    xy = np.array([(scenario.box.x, scenario.box.y)] + [r.box[:2] for r in result.records], dtype=float)
    return np.hypot(xy[:, 0] - gx, xy[:, 1] - gy)


class Recovery(NamedTuple):
    """``status``: RECOVERED (after ``steps`` steps), NEVER (not by the round's end) or
    ENDED_BEFORE (the round took no step after the injection)."""

    status: str
    steps: int | None = None


def recovery(distances: np.ndarray, at: int) -> Recovery:
    """Steps from the injection before step ``at`` until the distance falls below its value
    then, ``distances[at]`` (``distances`` as ``goal_distances`` gives them)."""
    if at >= len(distances) - 1:
        return Recovery(ENDED_BEFORE)
    below = np.flatnonzero(distances[at + 1 :] < distances[at])
    return Recovery(RECOVERED, int(below[0]) + 1) if below.size else Recovery(NEVER)


def aligned(distances: np.ndarray, at: int, before: int = BEFORE, after: int = AFTER) -> np.ndarray:
    """Distances from ``before`` steps before step ``at`` to ``after`` steps after it: NaN before
    the round began; past its end, the last distance (the box rests where the round left it)."""
    index = np.arange(at - before, at + after + 1)
    window = distances[np.clip(index, 0, len(distances) - 1)].astype(float)
    window[index < 0] = np.nan
    return window


# -- one round of one arm --------------------------------------------------------------------------


@dataclass(frozen=True)
class RoundTrace:
    """One round of one arm, measured from its injection step ``at`` (for the round without
    the schedule too, from the same step). ``carried_out``: the world accepted an event of
    that step (None: the arm without the schedule)."""

    round: int
    at: int
    steps: int
    success: bool
    carried_out: bool | None
    recovery: Recovery
    steps_after: int  # decision steps from the injection step on
    ga_after: int  # of those, steps the GA won
    sweeps_after: int  # of those, steps in which a robot swept
    window: tuple[float, ...]  # ``aligned`` distances

    @classmethod
    def of(cls, result: RoundResult, at: int, scenario: Scenario, sweep: int, carried_out: bool | None) -> RoundTrace:
        """``sweep``: the sweep's action index."""
        distances = goal_distances(result, scenario)
        after = result.records[at:]
        return cls(
            result.round, at, result.steps, result.success, carried_out, recovery(distances, at), len(after),
            sum(r.mechanism == GA for r in after), sum(sweep in r.actions for r in after), tuple(aligned(distances, at).tolist()),
        )  # fmt: skip


class Pair(NamedTuple):
    """A round without and with the schedule."""

    without: RoundTrace
    with_: RoundTrace

    @property
    def status(self) -> str:
        if self.without.recovery.status == ENDED_BEFORE:
            return ENDED_BEFORE
        return MEASURED if self.with_.carried_out else REFUSED

    @property
    def extra_steps(self) -> int:
        return self.with_.steps - self.without.steps

    def arm(self, name: str) -> RoundTrace:
        return self.with_ if name == WITH else self.without


# -- jobs and the plan -----------------------------------------------------------------------------


@dataclass(frozen=True)
class AdaptationJob:
    """Rounds ``rounds`` of one arm, for one condition (``phase``: untrained or trained) and seed.

    ``knowledge``: the file trained rounds reload (None for untrained: empty tables)."""

    phase: str
    seed: int
    arm: str
    rounds: tuple[int, ...]
    schedule: Schedule
    knowledge: str | None = None
    algorithm: str | None = None

    def run(self, config: LabConfig, scenario: Scenario, on_round: Callable[[int], None] | None = None) -> AdaptationResult:
        """Run the job's rounds (in a worker, a Ray task or here); ``on_round`` is told each
        round's steps as it finishes."""
        sweep = ActionSet(config.actions, scenario.box.width, scenario.box.height).sweep
        traces = []
        for r in self.rounds:
            log = InjectionLog() if self.arm == WITH else None
            plan = RoundsPlan(
                config, scenario, rounds=1, seed=self.seed, algorithm=self.algorithm, knowledge=self.knowledge, first=r,
                schedule=self.schedule if self.arm == WITH else None, injections=log,
            )  # fmt: skip
            (result,) = run_rounds(plan)
            at = self.schedule.first_step(r)
            traces.append(RoundTrace.of(result, at, scenario, sweep, None if log is None else log.carried_out(r, at)))
            if on_round is not None:
                on_round(result.steps)
        return AdaptationResult(self, tuple(traces))


@dataclass(frozen=True)
class AdaptationResult:
    job: AdaptationJob
    traces: tuple[RoundTrace, ...]

    @property
    def steps(self) -> tuple[int, ...]:
        """Each round's steps, as the progress counts them."""
        return tuple(t.steps for t in self.traces)


def injected_rounds(schedule: Schedule, rounds: int) -> tuple[int, ...]:
    """The rounds of 0 .. ``rounds`` - 1 the schedule changes."""
    return tuple(r for r in range(rounds) if schedule.first_step(r) is not None)


class AdaptationPlan:
    """Every job at once (none waits for another): per condition, seed, arm and chunk of the
    injected rounds. ``knowledge``: the trained condition's knowledge base (None: untrained only)."""

    def __init__(self, schedule: Schedule, rounds: int, seeds: tuple[int, ...], *, knowledge: str | None = None,
                 algorithm: str | None = None, chunk: int = CHUNK):  # fmt: skip
        self.schedule = schedule
        self.rounds = injected_rounds(schedule, rounds)
        self.seeds = seeds
        self.conditions = CONDITIONS if knowledge is not None else (UNTRAINED,)
        self.knowledge = knowledge
        self.algorithm = algorithm
        self.chunk = chunk
        self.results: dict[AdaptationJob, AdaptationResult] = {}

    @property
    def jobs(self) -> list[AdaptationJob]:
        return [
            AdaptationJob(phase, seed, arm, self.rounds[first : first + count], self.schedule,
                          self.knowledge if phase == TRAINED else None, self.algorithm)  # fmt: skip
            for phase in self.conditions
            for seed in self.seeds
            for first, count in chunks(len(self.rounds), self.chunk)
            for arm in ARMS
        ]

    @property
    def total_rounds(self) -> int:
        return len(self.conditions) * len(self.seeds) * len(self.rounds) * len(ARMS)

    def first_jobs(self) -> list[AdaptationJob]:
        return self.jobs

    def finished(self, result: AdaptationResult) -> list[AdaptationJob]:
        """Record a finished job; no job waits for another."""
        self.results[result.job] = result
        return []

    def pairs(self, phase: str, seed: int) -> list[Pair]:
        """The finished pairs of one condition and seed, in round order (a chunk counts once
        both its arms have finished)."""
        traces = {arm: {} for arm in ARMS}
        for job, result in self.results.items():
            if (job.phase, job.seed) == (phase, seed):
                traces[job.arm].update({t.round: t for t in result.traces})
        return [Pair(traces[WITHOUT][r], traces[WITH][r]) for r in self.rounds if r in traces[WITHOUT] and r in traces[WITH]]

    @property
    def complete(self) -> bool:
        return all(job in self.results for job in self.jobs)


# -- the summary -----------------------------------------------------------------------------------


def adaptation_summary(per_seed: list[list[Pair]]) -> dict:
    """What ``results.json`` reports of one condition, over the seeds given (one seed: its own
    numbers). Means over the measured pairs; ``extra_steps`` is the mean of the per-seed means,
    with the 95 % interval over them (``confidence_interval``: none for fewer than three
    seeds), and the median over the pairs (a few rounds that lose their way and end at the
    step cap pull the mean far up)."""
    pairs = [p for seed in per_seed for p in seed]
    measured = [p for p in pairs if p.status == MEASURED]
    seed_means = [float(np.mean([p.extra_steps for p in seed if p.status == MEASURED])) for seed in per_seed
                  if any(p.status == MEASURED for p in seed)]  # fmt: skip
    return {
        "pairs": len(pairs),
        MEASURED: len(measured),
        ENDED_BEFORE: sum(p.status == ENDED_BEFORE for p in pairs),
        REFUSED: sum(p.status == REFUSED for p in pairs),
        "extra_steps": {
            "mean": float(np.mean(seed_means)) if seed_means else None,
            "ci95": confidence_interval(seed_means),  # not cut at 0: an injection may shorten a round
            "per_seed": seed_means,
            "median": float(np.median([p.extra_steps for p in measured])) if measured else None,
        },
        "steps": {arm: _mean([p.arm(arm).steps for p in measured]) for arm in ARMS},
        "success_rate": {arm: _mean([p.arm(arm).success for p in measured]) for arm in ARMS},
        "recovery": {arm: _recovery_summary([p.arm(arm).recovery for p in measured]) for arm in ARMS},
        "after_injection": {arm: _after_summary([p.arm(arm) for p in measured]) for arm in ARMS},
    }


def _recovery_summary(recoveries: list[Recovery]) -> dict:
    steps = [r.steps for r in recoveries if r.status == RECOVERED]
    return {
        RECOVERED: len(steps),
        NEVER: sum(r.status == NEVER for r in recoveries),
        "mean": _mean(steps),
        "median": float(np.median(steps)) if steps else None,
    }


def _after_summary(traces: list[RoundTrace]) -> dict:
    """Per decision step from the injection step on, pooled over the rounds."""
    steps = sum(t.steps_after for t in traces)
    return {
        "steps": steps,
        "ga_share": sum(t.ga_after for t in traces) / steps if steps else None,
        "sweep_share": sum(t.sweeps_after for t in traces) / steps if steps else None,
    }


def _mean(values: list) -> float | None:
    return float(np.mean(values)) if values else None


def condition_windows(per_seed: list[list[Pair]], arm: str) -> np.ndarray:
    """The measured pairs' ``aligned`` distances of one arm, a row per round (the figure's data)."""
    rows = [p.arm(arm).window for seed in per_seed for p in seed if p.status == MEASURED]
    return np.array(rows, dtype=float).reshape(len(rows), BEFORE + AFTER + 1)


def condition_folder(out: Path, phase: str, seed: int) -> Path:
    """Where one condition's and seed's ``rounds.csv`` goes."""
    return out / phase / f"seed{seed}"
