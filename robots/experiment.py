"""The experiment protocol of SPEC 10 (paper section 6), cut into jobs that can run anywhere.

Per algorithm and seed: 500 untrained rounds (empty tables every round), 1000 rounds of
continuous learning that end in a saved knowledge base, then 500 trained rounds (the saved
knowledge base reloaded before every round). Each phase is cut into chunks of rounds, the
jobs: untrained and trained chunks are independent, training chunks hand the knowledge
base on to the next. A job is a pure function of its description, so results are the same
whatever runs the jobs, in whatever order, with however many workers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.knowledge import save_knowledge
from robots.rounds import RoundResult, run_rounds, train_rounds
from robots.scenario import Scenario

UNTRAINED, TRAINING, TRAINED = "untrained", "training", "trained"
PHASES = (UNTRAINED, TRAINING, TRAINED)
CHUNK = 25  # rounds per job: small enough for steady progress, large enough to keep workers busy

# Two-sided 95 % quantiles of Student's t for 1 .. 30 degrees of freedom; beyond, the normal's.
_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)


@dataclass(frozen=True)
class Protocol:
    """Round counts of the three phases."""

    untrained: int = 500
    training: int = 1000
    trained: int = 500

    def scaled(self, factor: float) -> Protocol:
        """Every count times ``factor`` (at least one round each)."""
        return Protocol(*(max(1, round(n * factor)) for n in (self.untrained, self.training, self.trained)))

    def rounds(self, phase: str) -> int:
        return getattr(self, phase)


@dataclass(frozen=True)
class Job:
    """Rounds ``first`` .. ``first + count - 1`` of one phase, for one algorithm and seed.

    ``knowledge``: the file a training chunk starts from (None: empty tables) or that trained
    rounds reload; ``save``: where a training chunk leaves what it has learned.
    """

    algorithm: str
    seed: int
    phase: str
    first: int
    count: int
    knowledge: str | None = None
    save: str | None = None

    @property
    def key(self) -> tuple[str, int, str]:
        return (self.algorithm, self.seed, self.phase)


@dataclass(frozen=True)
class JobResult:
    job: Job
    steps: tuple[int, ...]
    rewards: tuple[float, ...]
    successes: tuple[bool, ...]

    @classmethod
    def of(cls, job: Job, results: list[RoundResult]) -> JobResult:
        return cls(job, tuple(r.steps for r in results), tuple(r.total_reward for r in results), tuple(r.success for r in results))


def run_job(config, scenario: Scenario, job: Job, on_round: Callable[[int], None] | None = None) -> JobResult:
    """Run one job (in a worker process, a Ray task, or here); ``on_round`` is told the steps of
    each round as it finishes."""
    if job.phase == TRAINING:
        results, learner = train_rounds(
            config, scenario, rounds=job.count, seed=job.seed, algorithm=job.algorithm, knowledge=job.knowledge, first=job.first,
            on_round=None if on_round is None else lambda result, _: on_round(result.steps),
        )  # fmt: skip
        save_knowledge(job.save, learner, config.state)
    else:
        knowledge = job.knowledge if job.phase == TRAINED else None
        results = run_rounds(
            config, scenario, rounds=job.count, seed=job.seed, algorithm=job.algorithm, knowledge=knowledge, first=job.first,
            on_round=None if on_round is None else lambda result: on_round(result.steps),
        )  # fmt: skip
    return JobResult.of(job, results)


def knowledge_path(out: Path, algorithm: str, seed: int) -> Path:
    return out / algorithm / f"seed{seed}" / "knowledge.npz"


def chunks(total: int, size: int = CHUNK) -> list[tuple[int, int]]:
    """(first, count) of the chunks of a phase of ``total`` rounds."""
    return [(first, min(size, total - first)) for first in range(0, total, size)]


class Plan:
    """Which jobs can run now: all untrained chunks and the first training chunk of every
    (algorithm, seed) at once; the next training chunk when one finishes; the trained chunks
    when training is done."""

    def __init__(self, out: Path, protocol: Protocol, algorithms: tuple[str, ...], seeds: tuple[int, ...], chunk: int = CHUNK):
        self.out = out
        self.chunk = chunk
        self.protocol = protocol
        self.algorithms = algorithms
        self.seeds = seeds
        self.results: dict[tuple[str, int, str], dict[int, JobResult]] = {}

    @property
    def total_rounds(self) -> int:
        p = self.protocol
        return len(self.algorithms) * len(self.seeds) * (p.untrained + p.training + p.trained)

    def first_jobs(self) -> list[Job]:
        jobs = []
        for algorithm in self.algorithms:
            for seed in self.seeds:
                jobs.append(self._training_job(algorithm, seed, 0))
                jobs += [Job(algorithm, seed, UNTRAINED, first, count) for first, count in chunks(self.protocol.untrained, self.chunk)]
        return jobs

    def finished(self, result: JobResult) -> list[Job]:
        """Record a finished job; returns the jobs it makes ready."""
        job = result.job
        self.results.setdefault(job.key, {})[job.first] = result
        if job.phase != TRAINING:
            return []
        following = job.first + job.count
        if following < self.protocol.training:
            return [self._training_job(job.algorithm, job.seed, following)]
        kb = str(knowledge_path(self.out, job.algorithm, job.seed))
        return [Job(job.algorithm, job.seed, TRAINED, first, count, knowledge=kb) for first, count in chunks(self.protocol.trained, self.chunk)]

    def _training_job(self, algorithm: str, seed: int, first: int) -> Job:
        kb = str(knowledge_path(self.out, algorithm, seed))
        count = min(self.chunk, self.protocol.training - first)
        return Job(algorithm, seed, TRAINING, first, count, knowledge=kb if first > 0 else None, save=kb)

    def runs(self) -> dict:
        """Per algorithm, phase and seed, the finished rounds in order (a phase's rounds up to the
        first missing chunk): ``{"steps": [...], "reward": [...], "success": [...]}``."""
        out: dict = {}
        for algorithm in self.algorithms:
            phases = {}
            for phase in PHASES:
                per_seed = [self._rounds_of(algorithm, seed, phase) for seed in self.seeds]
                if any(run["steps"] for run in per_seed):
                    phases[phase] = per_seed
            if phases:
                out[algorithm] = phases
        return out

    def _rounds_of(self, algorithm: str, seed: int, phase: str) -> dict:
        done = self.results.get((algorithm, seed, phase), {})
        run: dict = {"steps": [], "reward": [], "success": []}
        first = 0
        while first in done:
            result = done[first]
            run["steps"] += result.steps
            run["reward"] += result.rewards
            run["success"] += result.successes
            first += result.job.count
        return run

    @property
    def complete(self) -> bool:
        """Has every phase of every algorithm and seed all its rounds?"""
        return all(
            len(self._rounds_of(a, seed, phase)["steps"]) == self.protocol.rounds(phase)
            for a in self.algorithms
            for seed in self.seeds
            for phase in PHASES
        )


# -- statistics -----------------------------------------------------------------------------------


def confidence_interval(per_seed: list[float]) -> list[float] | None:
    """95 % interval of the mean over seeds (Student's t); None with fewer than two seeds."""
    n = len(per_seed)
    if n < 2:
        return None
    values = np.asarray(per_seed, dtype=float)
    half = (_T975[n - 2] if n - 1 <= len(_T975) else 1.96) * values.std(ddof=1) / math.sqrt(n)
    return [float(values.mean() - half), float(values.mean() + half)]


def phase_summary(per_seed: list[dict]) -> dict:
    """Steps mean / median / std over all rounds, the 95 % interval of the per-seed means,
    success rate, and the reward per step."""
    steps = np.concatenate([np.asarray(run["steps"], dtype=float) for run in per_seed])
    rewards = np.concatenate([np.asarray(run["reward"], dtype=float) for run in per_seed])
    successes = np.concatenate([np.asarray(run["success"], dtype=bool) for run in per_seed])
    means = [float(np.mean(run["steps"])) for run in per_seed if run["steps"]]
    return {
        "rounds": int(len(steps)),
        "steps": {
            "mean": float(steps.mean()),
            "median": float(np.median(steps)),
            "std": float(steps.std()),
            "ci95": confidence_interval(means),
        },
        "success_rate": float(successes.mean()),
        "reward_per_step": float(rewards.sum() / steps.sum()),
    }


def ratio(numerators: list[dict], denominators: list[dict]) -> dict | None:
    """Mean steps of one phase over another's, seed by seed: their mean and 95 % interval."""
    pairs = [(n["steps"], d["steps"]) for n, d in zip(numerators, denominators) if n["steps"] and d["steps"]]
    if not pairs:
        return None
    per_seed = [float(np.mean(n) / np.mean(d)) for n, d in pairs]
    return {"value": float(np.mean(per_seed)), "ci95": confidence_interval(per_seed), "per_seed": per_seed}


def summarize_runs(runs: dict) -> tuple[dict, dict]:
    """The per-algorithm, per-phase summaries and the two ratios of the issue (SPEC 10):
    ``trained_over_untrained`` (sequential) and ``single_over_sequential`` (trained)."""
    algorithms = {a: {phase: phase_summary(seeds) for phase, seeds in phases.items()} for a, phases in runs.items()}
    sequential, single = runs.get("sequential", {}), runs.get("single", {})
    ratios = {
        "trained_over_untrained": ratio(sequential[TRAINED], sequential[UNTRAINED]) if {TRAINED, UNTRAINED} <= sequential.keys() else None,
        "single_over_sequential": ratio(single[TRAINED], sequential[TRAINED]) if TRAINED in single and TRAINED in sequential else None,
    }
    return algorithms, ratios
