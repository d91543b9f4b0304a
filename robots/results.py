"""What a series of rounds leaves behind: its summary, and ``rounds.csv`` with ``summary.json``."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.files import Content, csv_bytes, write_atomically
from .lab import RoundResult

ROUNDS_COLUMNS = ("round", "steps", "total_reward", "success")


@dataclass(frozen=True)
class RoundRow:
    """A finished round as the results record it: a row of ``rounds.csv``, its reward unrounded."""

    round: int
    steps: int
    total_reward: float
    success: bool

    @classmethod
    def of(cls, result: RoundResult) -> RoundRow:
        return cls(result.round, result.steps, result.total_reward, result.success)


def summarize(rows: Sequence[RoundRow]) -> dict:
    """Rounds, success rate, steps (mean, median, spread) and mean reward of ``rows``."""
    steps = np.array([r.steps for r in rows], dtype=float)
    rewards = np.array([r.total_reward for r in rows], dtype=float)
    return {
        "rounds": len(rows),
        "success_rate": float(np.mean([r.success for r in rows])) if rows else 0.0,
        "steps": {
            "mean": float(steps.mean()) if len(steps) else math.nan,
            "median": float(np.median(steps)) if len(steps) else math.nan,
            "std": float(steps.std()) if len(steps) else math.nan,
            "std_ddof": 0,  # the rounds' own spread, not an estimate of a population's
        },
        "reward": {"mean": float(rewards.mean()) if len(rewards) else math.nan},
    }


def write_results(out: Path, rows: Sequence[RoundRow], extra: dict | None = None, last: Mapping[str, Content] | None = None) -> dict:
    """``rounds.csv`` (round, steps, total_reward, success) and ``summary.json`` in ``out``, then
    the files of ``last`` (name -> content; ``train``'s knowledge base), written together by
    ``write_atomically``: all of them, or none on a full disk. Returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    table = [list(ROUNDS_COLUMNS)] + [[r.round, r.steps, f"{r.total_reward:.6f}", int(r.success)] for r in rows]
    summary = {**summarize(rows), **(extra or {})}
    files = {out / "rounds.csv": csv_bytes(table), out / "summary.json": (json.dumps(summary, indent=2) + "\n").encode()}
    write_atomically({**files, **{out / name: content for name, content in (last or {}).items()}})
    return summary


def read_rounds(data: bytes, rewards: Sequence[float]) -> list[RoundRow]:
    """The rows of a ``rounds.csv`` that ``write_results`` wrote, with their unrounded
    ``rewards`` (the file keeps six decimals); ``ValueError`` unless they are rounds 0, 1, ...
    that agree with ``rewards``."""
    lines = list(csv.reader(io.StringIO(data.decode("utf-8"))))
    if not lines or tuple(lines[0]) != ROUNDS_COLUMNS:
        raise ValueError(f"its header is not {','.join(ROUNDS_COLUMNS)}")
    if len(lines) - 1 != len(rewards):
        raise ValueError(f"it holds {len(lines) - 1} rounds, summary.json {len(rewards)}")
    rows = []
    for i, (line, reward) in enumerate(zip(lines[1:], rewards)):
        if len(line) != len(ROUNDS_COLUMNS) or line[0] != str(i) or line[2] != f"{reward:.6f}" or line[3] not in ("0", "1"):
            raise ValueError(f"row {i + 1} is not round {i} as summary.json has it")
        rows.append(RoundRow(i, int(line[1]), float(reward), line[3] == "1"))
    return rows
