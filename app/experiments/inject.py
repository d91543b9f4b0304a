"""`pushlab experiment inject`: how the robots adapt to an injection, untrained and trained,
run on a backend, summarised, plotted and reported (the measures: ``robots/adaptation.py``).

Writes into the output folder: ``results.json``, ``distance_around_injection.png``,
``report.md``, and per condition and seed the paired rounds (``<condition>/seed<k>/rounds.csv``).
Interrupted, it writes all of that for the jobs that finished, with ``"complete": false``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from . import EXPERIMENT_FILE
from .figures import DPI, adaptation_figure
from .jobs import make_backend
from .paper import run_jobs
from .report import adaptation_markdown
from ...core.files import csv_bytes, write_atomically
from ...robots.adaptation import AFTER, ARMS, BEFORE, WITH, WITHOUT, AdaptationPlan, Pair, adaptation_summary, condition_folder, condition_windows
from ...robots.config import LabConfig
from ...robots.injection import Schedule
from ...robots.scenario import Scenario

FIGURE = "distance_around_injection.png"


def run_adaptation(
    config: LabConfig,
    scenario: Scenario,
    out: Path,
    *,
    schedule: Schedule,
    rounds: int,
    seeds: tuple[int, ...],
    knowledge: str | None,
    algorithm: str | None,
    workers: int | None,
    settings: dict,
) -> dict:
    """Run every pair of rounds on local worker processes; returns what ``results.json`` holds.
    ``settings``: what results.json records of the inputs (scenario, schedule, knowledge base,
    overrides, provenance), recorded only."""
    plan = AdaptationPlan(schedule, rounds, seeds, knowledge=knowledge, algorithm=algorithm)
    started = time.perf_counter()
    runner = make_backend("local", config, scenario, workers=workers, address=None)
    try:
        run_jobs(plan, runner, "inject")
    finally:
        write_outputs(out, plan, {**settings, "rounds": rounds}, time.perf_counter() - started)
    return json.loads((out / EXPERIMENT_FILE).read_text())


def write_outputs(out: Path, plan: AdaptationPlan, settings: dict, elapsed: float) -> None:
    """Everything the finished jobs support, written together (``write_atomically``),
    results.json last."""
    pairs = {phase: {seed: plan.pairs(phase, seed) for seed in plan.seeds} for phase in plan.conditions}
    conditions = {
        phase: {
            "overall": adaptation_summary(list(by_seed.values())),
            "per_seed": {str(seed): adaptation_summary([seed_pairs]) for seed, seed_pairs in by_seed.items()},
        }
        for phase, by_seed in pairs.items()
    }
    results = {
        **settings,
        "seeds": list(plan.seeds),
        "injected_rounds": list(plan.rounds),
        "window": {"before": BEFORE, "after": AFTER},
        "conditions": conditions,
        "elapsed_s": round(elapsed, 1),
        "complete": plan.complete,
    }
    files = {
        condition_folder(out, phase, seed) / "rounds.csv": _rounds_csv(seed_pairs)
        for phase, by_seed in pairs.items()
        for seed, seed_pairs in by_seed.items()
    }
    windows = {phase: {arm: condition_windows(list(by_seed.values()), arm) for arm in ARMS} for phase, by_seed in pairs.items()}
    figure = adaptation_figure(windows, BEFORE)
    files[out / FIGURE] = lambda f: figure.savefig(f, dpi=DPI, format="png")
    files[out / "report.md"] = adaptation_markdown(results, FIGURE)
    files[out / EXPERIMENT_FILE] = (json.dumps(results, indent=2) + "\n").encode()
    for path in files:
        path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(files)


ROUND_COLUMNS = (
    "round", "injection_step", "status", "extra_steps",
    *(f"{what}_{arm}" for what in ("steps", "success", "recovery", "ga_after", "sweeps_after", "steps_after") for arm in (WITHOUT, WITH)),
)  # fmt: skip


def _rounds_csv(pairs: list[Pair]) -> bytes:
    """One condition's and seed's pairs of rounds, a row each: what the summary is made of.
    ``recovery_*``: steps, or ``never`` / ``ended_before_injection``."""
    rows = [list(ROUND_COLUMNS)]
    for p in pairs:
        row = [p.without.round, p.without.at, p.status, p.extra_steps]
        for values in (  # each a (without, with) pair: a Pair iterates over its arms in that order
            [t.steps for t in p],
            [int(t.success) for t in p],
            [t.recovery.steps if t.recovery.steps is not None else t.recovery.status for t in p],
            [t.ga_after for t in p],
            [t.sweeps_after for t in p],
            [t.steps_after for t in p],
        ):
            row += values
        rows.append(row)
    return csv_bytes(rows)
