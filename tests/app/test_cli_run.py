"""`pushlab run` and `pushlab bench` in a subprocess: files written, same seed same files, bad input."""

from __future__ import annotations

import csv
import json

import pytest

from tests.app.test_cli import TINY, assert_usage_error, run

# Short rounds keep these end-to-end runs quick: the tiny config with a small step cap.
CAP = 60


@pytest.fixture(scope="module")
def quick_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("config") / "quick.yaml"
    path.write_text(TINY.read_text().replace("step_cap: 5000", f"step_cap: {CAP}"))
    return path


def run_rounds(config, out, *extra):
    return run("--config", str(config), "run", "--scenario", "open", "--rounds", "2", "--seed", "5", "--out", str(out), *extra)


def test_run_writes_rounds_and_summary(quick_config, tmp_path):
    result = run_rounds(quick_config, tmp_path / "a")
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(open(tmp_path / "a" / "rounds.csv")))
    assert [r["round"] for r in rows] == ["0", "1"]
    assert all(1 <= int(r["steps"]) <= CAP and r["success"] in ("0", "1") for r in rows)
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["rounds"] == 2
    steps = [int(r["steps"]) for r in rows]
    assert summary["steps"]["mean"] == pytest.approx(sum(steps) / 2)
    assert summary["reward"]["mean"] == pytest.approx(sum(float(r["total_reward"]) for r in rows) / 2, abs=1e-5)
    assert summary["success_rate"] == sum(r["success"] == "1" for r in rows) / 2
    assert "2/2 rounds" in result.stderr and "Traceback" not in result.stderr


def test_same_seed_same_files(quick_config, tmp_path):
    for name in ("a", "b"):
        assert run_rounds(quick_config, tmp_path / name).returncode == 0
    for file in ("rounds.csv", "summary.json"):
        assert (tmp_path / "a" / file).read_bytes() == (tmp_path / "b" / file).read_bytes()
    assert run("--config", str(quick_config), "run", "--scenario", "open", "--rounds", "2", "--seed", "6",
               "--out", str(tmp_path / "c")).returncode == 0
    assert (tmp_path / "c" / "rounds.csv").read_bytes() != (tmp_path / "a" / "rounds.csv").read_bytes()


def test_run_refuses_to_overwrite_without_force(quick_config, tmp_path):
    assert run_rounds(quick_config, tmp_path).returncode == 0
    before = (tmp_path / "rounds.csv").read_bytes()
    assert_usage_error(run_rounds(quick_config, tmp_path), "already holds results", "--force")
    assert (tmp_path / "rounds.csv").read_bytes() == before
    assert run_rounds(quick_config, tmp_path, "--force").returncode == 0


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--scenario", "nowhere", "--out", "x"], "unknown scenario 'nowhere'"),
        (["--scenario", "open", "--rounds", "0", "--out", "x"], "--rounds: must be at least 1, got 0"),
        (["--scenario", "open", "--rounds", "-3", "--out", "x"], "--rounds"),
        (["--scenario", "open", "--seed", "abc", "--out", "x"], "--seed: must be a whole number"),
        (["--scenario", "open", "--algorithm", "genetic", "--out", "x"], "--algorithm"),
        (["--scenario", "open", "--kb", "missing.npz", "--out", "x"], "--kb missing.npz: no such file"),
        (["--scenario", "open"], "--out"),
    ],
)
def test_run_bad_input(tmp_path, args, fragment):
    result = run("run", *[a if a != "x" else str(tmp_path / "out") for a in args])
    assert_usage_error(result, fragment)
    assert not (tmp_path / "out").exists()


def test_run_with_a_foreign_knowledge_base(tmp_path):
    foreign = tmp_path / "kb.npz"
    foreign.write_bytes(b"not a knowledge base")
    result = run("run", "--scenario", "open", "--kb", str(foreign), "--out", str(tmp_path / "out"))
    assert_usage_error(result, "kb.npz")


def test_bench_prints_the_figures_as_json():
    result = run("bench", "--json", "--seconds", "0.5")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert figures["scenario"] == "paper-8b"
    assert figures["decision_steps_per_s"] > 0 and figures["physics_frames_per_s"] > 0
    assert figures["physics_frames_per_step"] >= 18  # at least one push period (paper.yaml: 18 frames) per step
    # What a step costs against its bare physics, and where the time goes.
    assert figures["us_per_step"] == pytest.approx(1e6 / figures["decision_steps_per_s"])
    bare = figures["bare_physics_us_per_step"]
    assert bare == pytest.approx(1e6 / figures["physics_frames_per_s"] * figures["physics_frames_per_step"])
    assert figures["step_cost_over_bare_physics"] == pytest.approx(figures["us_per_step"] / bare)
    parts = figures["breakdown_us_per_step"]
    assert list(parts) == ["physics", "control", "encode", "decide", "ga", "bus", "other"]
    assert all(v >= 0 for v in parts.values()) and parts["physics"] > 0.5 * bare
    # The quasi-static floor's checks, as paper.yaml documents them.
    checks = figures["physics_checks"]
    assert checks["rest_over_continuing"] >= 0.9 and checks["dt_error"] <= 0.05 and checks["force_error"] <= 0.05
