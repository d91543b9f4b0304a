"""`pushlab experiment paper`: the protocol of the paper's section 6, run on a backend,
summarised, plotted and reported beside the paper.

Writes into the output folder: ``results.json``, the figures, ``report.md``, and per
algorithm and seed the rounds of each phase (``<algorithm>/seed<k>/<phase>.csv``) and the
trained knowledge base (``<algorithm>/seed<k>/knowledge.npz``); an ablation's rounds and
knowledge bases go the same way under its name (``rl-only/<algorithm>/seed<k>/...``).
Interrupted, it writes all of that for the jobs that finished, with ``"complete": false``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from . import EXPERIMENT_FILE
from .figures import figure_files
from .jobs import RoundDone, make_backend, run_plan
from .report import report_markdown
from ..progress import Progress
from ...core.files import csv_bytes, write_atomically
from ...robots.config import LabConfig
from ...robots.experiment import CHUNK, PHASES, Job, JobResult, Plan, Protocol, runs_again, seed_folder, summarize_runs
from ...robots.scenario import Scenario



def run_experiment(
    config: LabConfig,
    scenario: Scenario,
    out: Path,
    *,
    protocol: Protocol,
    scale: float,
    algorithms: tuple[str, ...],
    seeds: tuple[int, ...],
    backend: str,
    workers: int | None,
    address: str | None,
    chunk: int = CHUNK,
    ablations: tuple[str, ...] = (),
    overrides: tuple[str, ...] = (),
    provenance: dict | None = None,
) -> dict:
    """Run the whole protocol, and again for each of ``ablations``; returns what ``results.json``
    holds. ``overrides`` (the "KEY=VALUE" settings ``config`` was loaded with) and ``provenance``
    (what produced the run: ``app/provenance.py``) are recorded only."""
    plan = Plan(out, protocol, algorithms, seeds, chunk, ablations)
    settings = {
        "scenario": scenario.name,
        "scale": scale,
        "overrides": list(overrides),
        "tau_on_load": config.learning.tau_on_load,
        "provenance": provenance,
    }
    started = time.perf_counter()
    runner = make_backend(backend, config, scenario, workers=workers, address=address)
    for variant, algorithm in plan.run_pairs:
        for seed in seeds:
            seed_folder(out, variant, algorithm, seed).mkdir(parents=True, exist_ok=True)
    try:
        run_jobs(plan, runner, "experiment")
    finally:
        write_outputs(out, plan, settings, time.perf_counter() - started)
    return json.loads((out / EXPERIMENT_FILE).read_text())


def run_jobs(plan, runner, label: str) -> None:
    """Run every job of ``plan`` on the backend ``runner`` (``make_backend``) under a progress
    line, then close it; interrupted or failed, stop it at once (what finished stays in the
    plan) and raise on."""
    progress = Progress(label, plan.total_rounds)
    done = RoundsDone()

    def job_finished(result) -> None:
        if done.job_finished(result):
            progress.update(done.rounds, done.steps)

    def round_finished(report: RoundDone) -> None:
        if done.round_finished(report):
            progress.update(done.rounds, done.steps)

    try:
        run_plan(plan, runner, job_finished, round_finished)
        runner.close()
    except BaseException:
        runner.stop()
        raise
    finally:
        progress.close()


class RoundsDone:
    """Rounds and steps done so far: all of each finished job's (a result's ``steps`` holds
    one entry per round), and those the running jobs have reported. The results are what
    counts: a lost report is made up for by its job's result, a late one (after the result)
    is not counted again."""

    def __init__(self):
        self.rounds = 0
        self.steps = 0
        self._reported: dict[Job, tuple[int, int]] = {}  # per running job: rounds, steps reported
        self._finished: set[Job] = set()

    def round_finished(self, report: RoundDone) -> bool:
        """Count a reported round; False when its job's result has already counted it."""
        if report.job in self._finished:
            return False
        rounds, steps = self._reported.get(report.job, (0, 0))
        self._reported[report.job] = (rounds + 1, steps + report.steps)
        self.rounds += 1
        self.steps += report.steps
        return True

    def job_finished(self, result: JobResult) -> bool:
        """Count the rounds of a finished job not reported yet; False when there were none."""
        rounds, steps = self._reported.pop(result.job, (0, 0))
        self._finished.add(result.job)
        self.rounds += len(result.steps) - rounds
        self.steps += sum(result.steps) - steps
        return len(result.steps) > rounds


def write_outputs(out: Path, plan: Plan, settings: dict, elapsed: float) -> None:
    """Everything the finished jobs support: round files, results.json, figures, report.

    Everything is written together (``write_atomically``), results.json last: all of it, or
    none on a full disk, and a kill leaves the previous run's files or this one's. ``settings``: the run's scenario name, scale,
    config overrides, tau_on_load and provenance, recorded so that results.json says what produced it."""
    runs = {variant: plan.runs(variant) for variant in plan.variants}
    files = {}
    for variant, by_algorithm in runs.items():
        for algorithm, phases in by_algorithm.items():
            if not runs_again(variant, algorithm):
                continue  # the default's rounds, written once
            for phase, per_seed in phases.items():
                for seed, run in zip(plan.seeds, per_seed):
                    files[seed_folder(out, variant, algorithm, seed) / f"{phase}.csv"] = _rounds_csv(run)
    summaries = {variant: _summary(by_algorithm) for variant, by_algorithm in runs.items()}
    default = summaries.pop("")
    results = {
        "scenario": settings["scenario"],
        "seeds": list(plan.seeds),
        "scale": settings["scale"],
        "rounds": {phase: plan.protocol.rounds(phase) for phase in PHASES},
        "overrides": settings["overrides"],
        "tau_on_load": settings["tau_on_load"],
        "provenance": settings["provenance"],
        **default,
        "ablations": summaries,
        "elapsed_s": round(elapsed, 1),
        "complete": plan.complete,
    }
    ablations = {variant: by_algorithm for variant, by_algorithm in runs.items() if variant}
    figures = figure_files(runs[""], ablations)
    files.update({out / name: content for name, content in figures.items()})
    files[out / "report.md"] = report_markdown(results, list(figures))
    files[out / EXPERIMENT_FILE] = (json.dumps(results, indent=2) + "\n").encode()
    write_atomically(files)


def _summary(runs: dict) -> dict:
    """One variant's part of results.json: ``algorithms`` (per phase) and ``ratios``."""
    algorithms, ratios = summarize_runs(runs)
    return {"algorithms": algorithms, "ratios": ratios}


def _rounds_csv(run: dict) -> bytes:
    """One phase's rounds of one job, as ``rounds.csv`` holds them."""
    rows = [["round", "steps", "total_reward", "success"]]
    for r, (steps, reward, success) in enumerate(zip(run["steps"], run["reward"], run["success"])):
        rows.append([r, steps, f"{reward:.6f}", int(success)])
    return csv_bytes(rows)
