"""The examples of examples/ run, on the open floor with a small budget, and do what they say."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.env.test_env_behaviour import ROOT, example


def test_random_agents_play_both_apis_to_their_cap():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "random_agents.py"), "--rounds", "2", "--max-cycles", "40"],
        capture_output=True, text=True, timeout=300, check=True,
    ).stdout.splitlines()  # fmt: skip
    assert [line.split(":")[0] for line in out] == ["AEC round 0", "AEC round 1", "parallel round 0", "parallel round 1"]
    assert all(": 40 steps, reward " in line and line.endswith("cut short") for line in out), out


def test_independent_q_learning_through_the_parallel_api_learns_shorter_rounds():
    steps = example("independent_q_parallel").experiment("open", untrained=3, train=20, trained=3, seed=0)
    assert len(steps["training"]) == 20
    assert np.mean(steps["trained"]) < 0.6 * np.mean(steps["untrained"]), steps


def test_the_aec_example_writes_rounds_csv(tmp_path: Path):
    subprocess.run(
        [sys.executable, str(ROOT / "examples" / "pushlab_learner_aec.py"), "--rounds", "1", "--seed", "4", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    lines = (tmp_path / "rounds.csv").read_text().splitlines()
    assert lines[0] == "round,steps,total_reward,success" and lines[1].startswith("0,") and lines[1].endswith(",1")
