"""What a series of rounds leaves behind: its summary, and ``rounds.csv`` with ``summary.json``."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..core.files import Content, csv_bytes, write_atomically
from .lab import RoundResult


def summarize(results: list[RoundResult]) -> dict:
    """Rounds, success rate, steps (mean, median, spread) and mean reward of ``results``."""
    steps = np.array([r.steps for r in results], dtype=float)
    rewards = np.array([r.total_reward for r in results], dtype=float)
    return {
        "rounds": len(results),
        "success_rate": float(np.mean([r.success for r in results])) if results else 0.0,
        "steps": {
            "mean": float(steps.mean()) if len(steps) else math.nan,
            "median": float(np.median(steps)) if len(steps) else math.nan,
            "std": float(steps.std()) if len(steps) else math.nan,
            "std_ddof": 0,  # the rounds' own spread, not an estimate of a population's
        },
        "reward": {"mean": float(rewards.mean()) if len(rewards) else math.nan},
    }


def write_results(out: Path, results: list[RoundResult], extra: dict | None = None, last: Mapping[str, Content] | None = None) -> dict:
    """``rounds.csv`` (round, steps, total_reward, success) and ``summary.json`` in ``out``, then
    the files of ``last`` (name -> content; ``train``'s knowledge base), written together by
    ``write_atomically``: all of them, or none on a full disk. Returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [["round", "steps", "total_reward", "success"]]
    rows += [[r.round, r.steps, f"{r.total_reward:.6f}", int(r.success)] for r in results]
    summary = {**summarize(results), **(extra or {})}
    files = {out / "rounds.csv": csv_bytes(rows), out / "summary.json": (json.dumps(summary, indent=2) + "\n").encode()}
    write_atomically({**files, **{out / name: content for name, content in (last or {}).items()}})
    return summary
