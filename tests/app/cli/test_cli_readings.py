"""`--set learning.sequential_tables=own` end to end: train under it, evaluate under it, and a
knowledge base of one reading refused under the other in one line."""

from __future__ import annotations

import json

from tests.app.cli.test_cli import TINY, assert_usage_error, run

QUICK = ("--config", str(TINY), "--scenario", "open", "--set", "rounds.step_cap=60")


def test_own_tables_train_and_load_only_under_their_reading(tmp_path):
    trained = run("train", *QUICK, "--rounds", "2", "--set", "learning.sequential_tables=own", "--out", str(tmp_path / "own"))
    assert trained.returncode == 0, trained.stderr
    kb = tmp_path / "own" / "knowledge.npz"
    evaluated = run("run", *QUICK, "--rounds", "1", "--kb", str(kb), "--set", "learning.sequential_tables=own", "--out", str(tmp_path / "eval"))
    assert evaluated.returncode == 0, evaluated.stderr
    assert json.loads((tmp_path / "eval" / "summary.json").read_text())["rounds"] == 1
    refused = run("run", *QUICK, "--rounds", "1", "--kb", str(kb), "--out", str(tmp_path / "refused"))
    assert_usage_error(refused, "learned with sequential's own tables; this setup reads them conditioned (learning.sequential_tables)")
    assert not (tmp_path / "refused").exists()
    bad = run("check-config", str(TINY), "--set", "learning.sequential_tables=both")
    assert_usage_error(bad, "learning.sequential_tables", "both")
