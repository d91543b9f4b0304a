"""The experiment protocol of the paper's section 6, cut into jobs that can run anywhere.

Per algorithm and seed: 500 untrained rounds (empty tables every round), 1000 rounds of
continuous learning that end in a saved knowledge base, then 500 trained rounds (the saved
knowledge base reloaded before every round). Each phase is cut into chunks of rounds, the
jobs: untrained and trained chunks are independent, training chunks hand the knowledge
base on to the next. A job is a pure function of its description, so results are the same
whatever runs the jobs, in whatever order, with however many workers.

An ablation runs the whole protocol again on a changed config (``ABLATIONS``), in the same
plan, so that its numbers can be read beside the default's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..core.knowledge import save_knowledge
from .config import LabConfig
from .lab import RoundDiagnostics, RoundResult
from .rounds import RoundsPlan, play_rounds
from .scenario import Scenario

UNTRAINED, TRAINING, TRAINED = "untrained", "training", "trained"
PHASES = (UNTRAINED, TRAINING, TRAINED)
CHUNK = 25  # rounds per job: small enough for steady progress, large enough to keep workers busy

# Fewest seeds an interval is given for. With two, Student's t is 12.7 and the interval spans
# far beyond anything seen (a mean of 534 steps: -1048 to 2116); a report says "not enough seeds".
INTERVAL_SEEDS = 3
# Two-sided 95 % quantiles of Student's t for 1 .. 30 degrees of freedom; beyond, the normal's.
_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)


def rl_only(config: LabConfig) -> LabConfig:
    """`arbitration.rl_probability` = 1: RL's proposal always wins, the GA never executes."""
    return replace(config, arbitration=replace(config.arbitration, rl_probability=1.0))


def own_tables(config: LabConfig) -> LabConfig:
    """`learning.sequential_tables` = own: sequential's robots keep tables of their own actions, the paper's listing (docs/paper.md)."""
    return replace(config, learning=replace(config.learning, sequential_tables="own"))


@dataclass(frozen=True)
class Ablation:
    """What an ablation changes: the config it runs on, made from the experiment's, and the
    algorithms that change makes a difference to (None: all). The others are not run again:
    the ablation shows the default's rounds for them."""

    change: Callable[[LabConfig], LabConfig]
    algorithms: tuple[str, ...] | None = None

    def runs(self, algorithm: str) -> bool:
        return self.algorithms is None or algorithm in self.algorithms


ABLATIONS: dict[str, Ablation] = {"rl-only": Ablation(rl_only), "own-tables": Ablation(own_tables, ("sequential",))}


def variant_config(config: LabConfig, variant: str) -> LabConfig:
    """The config a job of ``variant`` runs on (the default, "", runs it unchanged)."""
    return ABLATIONS[variant].change(config) if variant else config


def runs_again(variant: str, algorithm: str) -> bool:
    """Does ``variant`` run ``algorithm``'s rounds (the default runs all; an ablation those it changes)?"""
    return not variant or ABLATIONS[variant].runs(algorithm)


def continuing(config: LabConfig) -> LabConfig:
    """The config a training chunk runs on: it takes up the one long training run where the
    chunk before left it, tau included (docs/paper.md: continuous training carries tau over), whatever
    ``tau_on_load`` says for rounds that start from a knowledge base."""
    return replace(config, learning=replace(config.learning, tau_on_load="restore"))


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
    rounds reload; ``save``: where a training chunk leaves what it has learned; ``variant``:
    the ablation it belongs to ("" for the default protocol).
    """

    algorithm: str
    seed: int
    phase: str
    first: int
    count: int
    knowledge: str | None = None
    save: str | None = None
    variant: str = ""

    @property
    def key(self) -> tuple[str, str, int, str]:
        return (self.variant, self.algorithm, self.seed, self.phase)

    def run(self, config: LabConfig, scenario: Scenario, on_round: Callable[[int], None] | None = None) -> JobResult:
        """What a backend calls: ``run_job``."""
        return run_job(config, scenario, self, on_round)


@dataclass(frozen=True)
class JobResult:
    """What a job sends back: per round, plain numbers and frozen dataclasses, so that it
    pickles for worker processes and Ray."""

    job: Job
    steps: tuple[int, ...]
    rewards: tuple[float, ...]
    successes: tuple[bool, ...]
    diagnostics: tuple[RoundDiagnostics, ...]

    @classmethod
    def of(cls, job: Job, results: list[RoundResult]) -> JobResult:
        return cls(
            job, tuple(r.steps for r in results), tuple(r.total_reward for r in results), tuple(r.success for r in results),
            tuple(r.diagnostics for r in results),
        )  # fmt: skip


def run_job(config: LabConfig, scenario: Scenario, job: Job, on_round: Callable[[int], None] | None = None) -> JobResult:
    """Run one job (in a worker process, a Ray task, or here); ``on_round`` is told the steps of
    each round as it finishes."""
    config = variant_config(config, job.variant)
    training = job.phase == TRAINING
    plan = RoundsPlan(
        continuing(config) if training else config, scenario, rounds=job.count, seed=job.seed, algorithm=job.algorithm,
        knowledge=None if job.phase == UNTRAINED else job.knowledge, first=job.first,
    )  # fmt: skip
    results = []
    for result, learner in play_rounds(plan, continuous=training):
        results.append(result)
        if on_round is not None:
            on_round(result.steps)
    if training:
        save_knowledge(job.save, learner, config.state)
    return JobResult.of(job, results)


def seed_folder(out: Path, variant: str, algorithm: str, seed: int) -> Path:
    """Where one seed's files go: ``<algorithm>/seed<k>`` for the default, under the
    ablation's name for an ablation."""
    return (out / variant if variant else out) / algorithm / f"seed{seed}"


def knowledge_path(out: Path, algorithm: str, seed: int, variant: str = "") -> Path:
    return seed_folder(out, variant, algorithm, seed) / "knowledge.npz"


def chunks(total: int, size: int = CHUNK) -> list[tuple[int, int]]:
    """(first, count) of the chunks of a phase of ``total`` rounds."""
    return [(first, min(size, total - first)) for first in range(0, total, size)]


class Plan:
    """Which jobs can run now: all untrained chunks and the first training chunk of every
    (variant, algorithm, seed) at once; the next training chunk when one finishes; the trained
    chunks when training is done. The variants are the default ("") and the ``ablations``."""

    def __init__(
        self, out: Path, protocol: Protocol, algorithms: tuple[str, ...], seeds: tuple[int, ...], chunk: int = CHUNK,
        ablations: tuple[str, ...] = (),
    ):  # fmt: skip
        self.out = out
        self.chunk = chunk
        self.protocol = protocol
        self.algorithms = algorithms
        self.seeds = seeds
        self.variants = ("", *ablations)
        self.results: dict[tuple[str, str, int, str], dict[int, JobResult]] = {}

    @property
    def run_pairs(self) -> list[tuple[str, str]]:
        """(variant, algorithm) of every series of rounds the plan runs."""
        return [(v, a) for v in self.variants for a in self.algorithms if runs_again(v, a)]

    @property
    def total_rounds(self) -> int:
        p = self.protocol
        return len(self.run_pairs) * len(self.seeds) * (p.untrained + p.training + p.trained)

    def first_jobs(self) -> list[Job]:
        jobs = []
        for variant, algorithm in self.run_pairs:
            for seed in self.seeds:
                jobs.append(self._training_job(variant, algorithm, seed, 0))
                jobs += [
                    Job(algorithm, seed, UNTRAINED, first, count, variant=variant)
                    for first, count in chunks(self.protocol.untrained, self.chunk)
                ]
        return jobs

    def finished(self, result: JobResult) -> list[Job]:
        """Record a finished job; returns the jobs it makes ready."""
        job = result.job
        self.results.setdefault(job.key, {})[job.first] = result
        if job.phase != TRAINING:
            return []
        following = job.first + job.count
        if following < self.protocol.training:
            return [self._training_job(job.variant, job.algorithm, job.seed, following)]
        kb = str(knowledge_path(self.out, job.algorithm, job.seed, job.variant))
        return [
            Job(job.algorithm, job.seed, TRAINED, first, count, knowledge=kb, variant=job.variant)
            for first, count in chunks(self.protocol.trained, self.chunk)
        ]

    def _training_job(self, variant: str, algorithm: str, seed: int, first: int) -> Job:
        kb = str(knowledge_path(self.out, algorithm, seed, variant))
        count = min(self.chunk, self.protocol.training - first)
        return Job(algorithm, seed, TRAINING, first, count, knowledge=kb if first > 0 else None, save=kb, variant=variant)

    def runs(self, variant: str = "") -> dict:
        """Per algorithm, phase and seed, the finished rounds of ``variant`` in order (a phase's
        rounds up to the first missing chunk): ``{"steps": [...], "reward": [...], "success": [...],
        "diagnostics": [RoundDiagnostics, ...]}``."""
        out: dict = {}
        for algorithm in self.algorithms:
            ran = variant if runs_again(variant, algorithm) else ""  # an ablation shows the default's rounds of what it leaves alone
            phases = {}
            for phase in PHASES:
                per_seed = [self._rounds_of(ran, algorithm, seed, phase) for seed in self.seeds]
                if any(run["steps"] for run in per_seed):
                    phases[phase] = per_seed
            if phases:
                out[algorithm] = phases
        return out

    def _rounds_of(self, variant: str, algorithm: str, seed: int, phase: str) -> dict:
        done = self.results.get((variant, algorithm, seed, phase), {})
        run: dict = {"steps": [], "reward": [], "success": [], "diagnostics": []}
        first = 0
        while first in done:
            result = done[first]
            run["steps"] += result.steps
            run["reward"] += result.rewards
            run["success"] += result.successes
            run["diagnostics"] += result.diagnostics
            first += result.job.count
        return run

    @property
    def complete(self) -> bool:
        """Has every phase of every variant, algorithm and seed all its rounds?"""
        return all(
            len(self._rounds_of(variant, a, seed, phase)["steps"]) == self.protocol.rounds(phase)
            for variant, a in self.run_pairs
            for seed in self.seeds
            for phase in PHASES
        )


# -- statistics -----------------------------------------------------------------------------------


def confidence_interval(per_seed: list[float], *, least: float | None = None) -> list[float] | None:
    """95 % interval of the mean over seeds (Student's t); None with fewer than ``INTERVAL_SEEDS``.
    ``least``: the smallest value the quantity can take (0 for steps and their ratios; None for
    a difference, which may be negative), where the interval is cut."""
    n = len(per_seed)
    if n < INTERVAL_SEEDS:
        return None
    values = np.asarray(per_seed, dtype=float)
    half = (_T975[n - 2] if n - 1 <= len(_T975) else 1.96) * values.std(ddof=1) / math.sqrt(n)
    low, high = float(values.mean() - half), float(values.mean() + half)
    if least is not None:
        # The true mean never lies below ``least``, so the cut drops only values it cannot take:
        # the interval holds it exactly as often as before (95 %), and reads without a negative count.
        low = max(low, least)
    return [low, high]


def phase_summary(per_seed: list[dict]) -> dict:
    """Steps mean / median / std over all rounds, the 95 % interval of the per-seed means,
    success rate, the reward per step, and what the robots did (``diagnostics_summary``)."""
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
            "std_ddof": 0,  # the rounds' own spread; ci95 uses the per-seed means' sample std (ddof 1)
            "ci95": confidence_interval(means, least=0.0),
        },
        "success_rate": float(successes.mean()),
        "reward_per_step": float(rewards.sum() / steps.sum()),
        "diagnostics": diagnostics_summary(per_seed),
    }


def diagnostics_summary(per_seed: list[dict]) -> dict:
    """Why a phase needs the steps it needs, pooled over all its rounds and seeds: how often
    robots got in each other's way, how much the GA and the temperature drove the choices,
    how often the box stood still, and how much of its tables learning has filled.

    Counts are per decision step of the phase (null when it has none); ``coverage`` is the
    mean over the rounds per table, ``coverage_last`` each seed's last round averaged over
    seeds (for training: what the saved knowledge base covers); ``blind_share`` per table, the
    share of the steps at which RL drew from a row of it learning had never set."""
    rounds = [d for run in per_seed for d in run["diagnostics"]]
    steps = sum(d.steps for d in rounds)

    def per_step(total: float, times: float = 1.0) -> float | None:
        return float(times * total / steps) if steps else None

    return {
        "same_spot_picks_per_100_steps": per_step(sum(d.same_spot_picks for d in rounds), 100),
        "blocked_robot_periods_per_100_steps": per_step(sum(d.blocked_robot_periods for d in rounds), 100),
        "ga_share": per_step(sum(d.ga_steps for d in rounds)),
        "still_share": per_step(sum(d.still_steps for d in rounds)),
        "mean_tau": per_step(sum(d.tau_sum for d in rounds)),
        "coverage": _mean_per_table([d.coverage for d in rounds]),
        "coverage_last": _mean_per_table([run["diagnostics"][-1].coverage for run in per_seed if run["diagnostics"]]),
        "blind_share": [per_step(n) for n in map(sum, zip(*(d.blind_steps for d in rounds)))] if steps else None,
    }


def _mean_per_table(coverages: list[tuple[float, ...]]) -> list[float] | None:
    """Per table, the mean of ``coverages`` (one tuple per round, one entry per table)."""
    return np.asarray(coverages, dtype=float).mean(axis=0).tolist() if coverages else None


def ratio(numerators: list[dict], denominators: list[dict]) -> dict | None:
    """Mean steps of one phase over another's, seed by seed: their mean and 95 % interval."""
    pairs = [(n["steps"], d["steps"]) for n, d in zip(numerators, denominators) if n["steps"] and d["steps"]]
    if not pairs:
        return None
    per_seed = [float(np.mean(n) / np.mean(d)) for n, d in pairs]
    return {"value": float(np.mean(per_seed)), "ci95": confidence_interval(per_seed, least=0.0), "per_seed": per_seed}


def summarize_runs(runs: dict) -> tuple[dict, dict]:
    """The per-algorithm, per-phase summaries and the two ratios the experiment reports (docs/experiments.md):
    ``trained_over_untrained`` (sequential) and ``single_over_sequential`` (trained).
    The same for the default and for every ablation, so that their numbers compare."""
    algorithms = {a: {phase: phase_summary(seeds) for phase, seeds in phases.items()} for a, phases in runs.items()}
    sequential, single = runs.get("sequential", {}), runs.get("single", {})
    ratios = {
        "trained_over_untrained": ratio(sequential[TRAINED], sequential[UNTRAINED]) if {TRAINED, UNTRAINED} <= sequential.keys() else None,
        "single_over_sequential": ratio(single[TRAINED], sequential[TRAINED]) if TRAINED in single and TRAINED in sequential else None,
    }
    return algorithms, ratios
