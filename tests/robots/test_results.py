"""What a series of rounds leaves behind (robots/results.py): rounds.csv and summary.json."""

from __future__ import annotations

import csv
import json
import statistics

import pytest
from simtools import with_rounds

from pushlab.robots.results import RoundRow, read_rounds, summarize, write_results
from pushlab.robots.lab import RoundDiagnostics, RoundResult
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario


def test_write_results_files(tmp_path, tiny_config):
    results = run_rounds(RoundsPlan(with_rounds(tiny_config, step_cap=12), load_scenario("open"), rounds=3, seed=2))
    fake = RoundResult(3, 4, -1.25, True, 100, (), RoundDiagnostics(4, 0, 0, 0, 0, 3.9, (0.1, 0.1), (4, 4)))
    results.append(fake)
    out = tmp_path / "out" / "nested"
    write_results(out, [RoundRow.of(r) for r in results], extra={"scenario": "open"})

    with open(out / "rounds.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["round", "steps", "total_reward", "success"]
    assert len(rows) == 1 + len(results)
    for row, r in zip(rows[1:], results):
        assert int(row[0]) == r.round and int(row[1]) == r.steps
        assert float(row[2]) == pytest.approx(r.total_reward, abs=1e-6)
        assert row[3] in ("0", "1", "True", "False", "true", "false")
        assert (row[3] in ("1", "True", "true")) == r.success

    summary = json.loads((out / "summary.json").read_text())
    assert {"rounds", "success_rate", "steps", "reward"} <= set(summary)
    assert set(summary["steps"]) >= {"mean", "median", "std"} and "mean" in summary["reward"]
    steps = [r.steps for r in results]
    assert summary["rounds"] == 4
    assert summary["success_rate"] == pytest.approx(sum(r.success for r in results) / 4)
    assert summary["steps"]["mean"] == pytest.approx(statistics.mean(steps))
    assert summary["steps"]["median"] == pytest.approx(statistics.median(steps))
    assert summary["steps"]["std"] in (pytest.approx(statistics.pstdev(steps)), pytest.approx(statistics.stdev(steps)))
    assert summary["reward"]["mean"] == pytest.approx(statistics.mean(r.total_reward for r in results))
    assert summary["scenario"] == "open"
    assert summarize([RoundRow.of(r) for r in results]) == {k: v for k, v in summary.items() if k != "scenario"}


def test_rounds_csv_reads_back_with_its_unrounded_rewards(tmp_path):
    rows = [RoundRow(0, 12, 1 / 3, False), RoundRow(1, 7, -2.0000004, True)]
    write_results(tmp_path, rows)
    data = (tmp_path / "rounds.csv").read_bytes()
    assert read_rounds(data, [r.total_reward for r in rows]) == rows
    with pytest.raises(ValueError, match="row 2 is not round 1 as summary.json has it"):
        read_rounds(data, [1 / 3, -2.5])
    with pytest.raises(ValueError, match="it holds 2 rounds, summary.json 1"):
        read_rounds(data, [1 / 3])
    with pytest.raises(ValueError, match="its header is not round,steps,total_reward,success"):
        read_rounds(b"round,steps\n", [])
