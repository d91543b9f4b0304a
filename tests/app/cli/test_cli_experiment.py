"""`pushlab train`, `pushlab run --kb` and `pushlab experiment`, run as a user runs them."""

from __future__ import annotations

import csv
import hashlib
import json
import re
import shlex
import signal
import statistics
import subprocess
import sys
import time
from importlib.metadata import version

import numpy as np
import pytest

from tests.app.cli.test_cli import ROOT, TINY, assert_usage_error

CAP = 40  # short rounds: these runs check the commands, not what is learned


@pytest.fixture(scope="module")
def quick_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("config") / "quick.yaml"
    path.write_text(TINY.read_text().replace("step_cap: 5000", f"step_cap: {CAP}"))
    return path


def pushlab(config, *args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pushlab", "--config", str(config), *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


def rows(path):
    return list(csv.DictReader(open(path)))


# -- train and evaluate ---------------------------------------------------------------------------


def test_train_writes_the_knowledge_base_and_rounds(quick_config, tmp_path):
    out = tmp_path / "trained"
    result = pushlab(quick_config, "train", "--scenario", "open", "--rounds", "3", "--seed", "4", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert (out / "knowledge.npz").is_file()
    assert [r["round"] for r in rows(out / "rounds.csv")] == ["0", "1", "2"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rounds"] == 3 and summary["complete"] is True
    assert "3/3 rounds" in result.stderr and "steps/s" in result.stderr and "ETA" in result.stderr

    evaluated = tmp_path / "eval"
    result = pushlab(quick_config, "run", "--scenario", "open", "--rounds", "2", "--kb", str(out / "knowledge.npz"), "--out", str(evaluated))
    assert result.returncode == 0, result.stderr
    assert len(rows(evaluated / "rounds.csv")) == 2
    kb = out / "knowledge.npz"
    header = json.loads(np.load(kb)["header"].tobytes())
    made_by = json.loads((evaluated / "summary.json").read_text())["provenance"]
    assert made_by["knowledge"] == {"path": str(kb), "sha256": hashlib.sha256(kb.read_bytes()).hexdigest(), "fingerprint": header["fingerprint"]}
    assert made_by["git_commit"].startswith(subprocess.check_output(["git", "-C", str(ROOT), "rev-parse", "HEAD"], text=True).strip())
    assert made_by["pushlab_version"] == version("pushlab") and made_by["command"].startswith("pushlab --config ")

    again = pushlab(quick_config, "train", "--scenario", "open", "--rounds", "1", "--out", str(out))
    assert_usage_error(again, "already holds a knowledge base and results (knowledge.npz, rounds.csv, summary.json)", "--force")
    forced = pushlab(quick_config, "train", "--scenario", "open", "--rounds", "1", "--out", str(out), "--force")
    assert forced.returncode == 0, forced.stderr
    assert len(rows(out / "rounds.csv")) == 1


def test_evaluating_a_knowledge_base_of_another_algorithm_is_refused(quick_config, tmp_path):
    out = tmp_path / "single"
    assert pushlab(quick_config, "train", "--scenario", "open", "--algorithm", "single", "--out", str(out)).returncode == 0
    result = pushlab(quick_config, "run", "--scenario", "open", "--algorithm", "sequential", "--kb", str(out / "knowledge.npz"), "--out", str(tmp_path / "e"))
    line = assert_usage_error(result, "--algorithm sequential: ")
    assert line.endswith(f"{out / 'knowledge.npz'} holds single's tables; give --algorithm single, or leave it out")
    assert not (tmp_path / "e" / "rounds.csv").exists()


@pytest.mark.parametrize(
    "args, fragments",
    [
        (("run", "--scenario", "open", "--kb", "missing.npz", "--out", "{tmp}/o"), ("--kb missing.npz", "no such file")),
        (("train", "--scenario", "nowhere", "--out", "{tmp}/o"), ("nowhere",)),
        (("train", "--scenario", "open", "--rounds", "0", "--out", "{tmp}/o"), ("--rounds", "at least 1")),
        (("train", "--scenario", "open", "--rounds", "-3", "--out", "{tmp}/o"), ("--rounds",)),
        (("experiment", "paper", "--out", "{tmp}/o", "--scale", "0"), ("--scale",)),
        (("experiment", "paper", "--out", "{tmp}/o", "--seeds", "0"), ("--seeds", "at least 1")),
        (("experiment", "paper", "--out", "{tmp}/o", "--workers", "-1"), ("--workers",)),
        (("experiment", "paper", "--out", "{tmp}/o", "--scenario", "nowhere"), ("nowhere",)),
        (("experiment", "paper", "--out", "{tmp}/o", "--address", "10.0.0.1:6379"), ("--address", "ray")),
        (("experiment", "paper", "--out", "{tmp}/o", "--ablation", "ga-only"), ("--ablation", "ga-only")),
        (("experiment", "nonsense", "--out", "{tmp}/o"), ("nonsense",)),
        (("train", "--scenario", "open", "--out", "/proc/pushlab"), ("--out /proc/pushlab", "cannot be created")),
    ],
)
def test_bad_input_is_one_line_and_exit_2(quick_config, tmp_path, args, fragments):
    result = pushlab(quick_config, *(a.replace("{tmp}", str(tmp_path)) for a in args), timeout=60)
    assert_usage_error(result, *fragments)
    assert not (tmp_path / "o" / "results.json").exists()


# -- the experiment --------------------------------------------------------------------------------


def experiment(config, out, *extra, timeout=300):
    return pushlab(config, "experiment", "paper", "--scenario", "open", "--scale", "0.004", "--seeds", "2", "--out", str(out), *extra, timeout=timeout)


@pytest.mark.slow
def test_experiment_writes_results_figures_and_report(quick_config, tmp_path):
    out = tmp_path / "exp"
    result = experiment(quick_config, out, "--workers", "2")
    assert result.returncode == 0, result.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["rounds"] == {"untrained": 2, "training": 4, "trained": 2}
    assert results["complete"] is True and results["seeds"] == [0, 1]
    made_by = results["provenance"]
    assert made_by["command"] == shlex.join(["pushlab", "--config", str(quick_config), *result.args[5:]])
    assert made_by["config"] == {"path": str(quick_config), "sha256": hashlib.sha256(quick_config.read_bytes()).hexdigest()}
    assert made_by["scenario"]["path"].endswith("assets/scenarios/open.yaml") and made_by["knowledge"] is None
    assert results["algorithms"]["single"]["trained"]["steps"]["std_ddof"] == 0
    for algorithm in ("sequential", "single"):
        for phase, count in results["rounds"].items():
            summary = results["algorithms"][algorithm][phase]
            assert summary["rounds"] == 2 * count
            assert summary["steps"]["mean"] <= CAP and summary["steps"]["ci95"] is None  # two seeds: not enough for an interval
            for seed in (0, 1):
                assert len(rows(out / algorithm / f"seed{seed}" / f"{phase}.csv")) == count
        assert (out / algorithm / "seed1" / "knowledge.npz").is_file()
    assert results["ratios"]["trained_over_untrained"]["value"] > 0
    assert results["ratios"]["single_over_sequential"]["value"] > 0
    for name in ("fig9_steps_density.png", "fig10_reward_per_round.png", "fig11_steps_density_seq_vs_single.png", "learning_curve.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert "fig9_steps_density.png" in (out / "report.md").read_text()
    assert "rounds" in result.stderr and "ETA" in result.stderr

    again = experiment(quick_config, out)
    assert_usage_error(again, "already holds an experiment (results.json)", "--force")


def results_without_time(out):
    """results.json without what tells the runs apart: the time taken and the command line."""
    results = json.loads((out / "results.json").read_text())
    results.pop("elapsed_s")
    results["provenance"].pop("command")
    return results


def round_files(out):
    return {p.relative_to(out): p.read_text() for p in sorted(out.rglob("*.csv"))}


@pytest.mark.slow
def test_results_do_not_depend_on_the_worker_count(quick_config, tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    assert experiment(quick_config, one, "--workers", "1").returncode == 0
    assert experiment(quick_config, two, "--workers", "2").returncode == 0
    assert results_without_time(one) == results_without_time(two)
    assert round_files(one) == round_files(two)


@pytest.mark.slow
def test_ray_backend_gives_the_same_results(quick_config, tmp_path):
    pytest.importorskip("ray")
    local, ray = tmp_path / "local", tmp_path / "ray"
    assert experiment(quick_config, local, "--workers", "2").returncode == 0
    result = experiment(quick_config, ray, "--backend", "ray", "--workers", "2", timeout=600)
    assert result.returncode == 0, result.stderr
    assert results_without_time(local) == results_without_time(ray)
    assert round_files(local) == round_files(ray)


# A goal within reach of the start and a cap above what a round needs: rounds end at the goal
# after different numbers of steps, so that the ratios are not all 1 (as when every round hits the cap).
REACHABLE_CAP = "rounds.step_cap=200"


@pytest.fixture(scope="module")
def reachable(tmp_path_factory):
    scenario = tmp_path_factory.mktemp("reachable") / "near.yaml"
    scenario.write_text(
        (ROOT / "assets" / "scenarios" / "open.yaml").read_text().replace("name: open", "name: near").replace("x: 800, y: 580", "x: 190, y: 140")
    )
    return scenario


def expected_ratio(folder, numerator: tuple[str, str], denominator: tuple[str, str]) -> dict:
    """A ratio of mean steps recomputed from the per-seed round files; two seeds give no 95 % interval."""

    def mean_steps(algorithm: str, phase: str, seed: int) -> float:
        return statistics.mean(int(row["steps"]) for row in rows(folder / algorithm / f"seed{seed}" / f"{phase}.csv"))

    per_seed = [mean_steps(*numerator, seed) / mean_steps(*denominator, seed) for seed in (0, 1)]
    return {"value": statistics.mean(per_seed), "ci95": None, "per_seed": per_seed}


DIAGNOSTIC_KEYS = {
    "same_spot_picks_per_100_steps", "blocked_robot_periods_per_100_steps", "ga_share", "still_share", "mean_tau", "coverage",
    "coverage_last", "blind_share",
}  # fmt: skip


@pytest.mark.slow
def test_the_rl_only_ablation_runs_beside_the_default_and_every_ratio_follows_from_the_round_files(reachable, tmp_path):
    out, plain = tmp_path / "ablation", tmp_path / "plain"
    run = ("experiment", "paper", "--scenario", str(reachable), "--scale", "0.004", "--seeds", "2", "--set", REACHABLE_CAP)
    result = pushlab(TINY, *run, "--out", str(out), "--ablation", "rl-only")
    assert result.returncode == 0, result.stderr
    assert "64/64 rounds" in result.stderr  # 2 variants x 2 algorithms x 2 seeds x 8 rounds: the ablation's count too
    assert "rl-only: single / sequential" in result.stdout
    results = json.loads((out / "results.json").read_text())
    assert (results["overrides"], results["tau_on_load"]) == ([REACHABLE_CAP], "restart")
    assert list(results["ablations"]) == ["rl-only"]
    ablation = results["ablations"]["rl-only"]
    assert ablation.keys() == {"algorithms", "ratios"} and ablation["algorithms"].keys() == results["algorithms"].keys()

    # The ablation's files, laid out as the default's under rl-only/; the default's where they always were.
    files = {"knowledge.npz", "untrained.csv", "training.csv", "trained.csv"}
    for folder in (out, out / "rl-only"):
        for algorithm in ("sequential", "single"):
            for seed in (0, 1):
                assert {p.name for p in (folder / algorithm / f"seed{seed}").iterdir()} == files
    assert sorted(p.name for p in (out / "rl-only").iterdir()) == ["sequential", "single"]

    ratios = {"trained_over_untrained": (("sequential", "trained"), ("sequential", "untrained")),
              "single_over_sequential": (("single", "trained"), ("sequential", "trained"))}  # fmt: skip
    for folder, found in ((out, results), (out / "rl-only", ablation)):
        for name, (numerator, denominator) in ratios.items():
            expected = expected_ratio(folder, numerator, denominator)
            assert found["ratios"][name]["per_seed"] == pytest.approx(expected["per_seed"])
            assert found["ratios"][name]["value"] == pytest.approx(expected["value"])
            assert found["ratios"][name]["ci95"] is expected["ci95"] is None
    # Without the GA the robots take other paths: the ablation's rounds are its own.
    assert ablation["ratios"]["single_over_sequential"]["per_seed"] != results["ratios"]["single_over_sequential"]["per_seed"]

    for variant, found in (("default", results), ("rl-only", ablation)):
        for algorithm, phases in found["algorithms"].items():
            for phase, summary in phases.items():
                where = (variant, algorithm, phase)
                diagnostics = summary["diagnostics"]
                assert diagnostics.keys() == DIAGNOSTIC_KEYS, where
                assert (diagnostics["ga_share"] == 0) if variant == "rl-only" else (diagnostics["ga_share"] > 0), where
                assert 0 <= diagnostics["still_share"] <= 1 and 0 <= diagnostics["ga_share"] <= 1, where
                assert diagnostics["same_spot_picks_per_100_steps"] >= 0 and diagnostics["blocked_robot_periods_per_100_steps"] >= 0, where
                assert 0 < diagnostics["mean_tau"] <= 0.99, where  # tau0 of tiny.yaml
                assert len(diagnostics["coverage"]) == len(diagnostics["coverage_last"]) == 2, where  # two robots, a table each
                assert all(0 <= c <= 1 for c in diagnostics["coverage"] + diagnostics["coverage_last"]), where
                assert len(diagnostics["blind_share"]) == 2 and all(0 <= b <= 1 for b in diagnostics["blind_share"]), where
                assert phase != "untrained" or min(diagnostics["blind_share"]) > 0, where  # every round begins from empty tables
    report = (out / "report.md").read_text()
    assert "## Ablation: rl-only" in report and "Not conclusive" in report and "ablation_trained_steps.png" in report

    # The ablation changes nothing of the default's: same seeds, same results.
    assert pushlab(TINY, *run, "--out", str(plain)).returncode == 0
    with_ablation, without = results_without_time(out), results_without_time(plain)
    assert with_ablation.pop("ablations") and without.pop("ablations") == {}
    assert with_ablation == without
    assert round_files(plain) == {path: text for path, text in round_files(out).items() if path.parts[0] != "rl-only"}
    assert not (plain / "rl-only").exists() and not (plain / "ablation_trained_steps.png").exists()


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_what_finished(quick_config, tmp_path):
    out = tmp_path / "stopped"
    process = subprocess.Popen(
        [sys.executable, "-m", "pushlab", "--config", str(quick_config), "experiment", "paper", "--scenario", "open",
         "--scale", "1", "--seeds", "2", "--workers", "2", "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    # Wait on state: the progress counts each finished round, so once it is past what two
    # workers' unfinished jobs of 25 rounds can hold, some job has finished.
    assert " 0/" in process.stderr.readline()
    while int(re.search(r" (\d+)/\d+ rounds", process.stderr.readline()).group(1)) <= 2 * 25:
        pass
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is False
    finished = sum(s["rounds"] for a in results["algorithms"].values() for s in a.values())
    assert 0 < finished < 2 * 2 * (500 + 1000 + 500)
    assert (out / "report.md").is_file()


@pytest.mark.slow
def test_ctrl_c_during_training_keeps_the_finished_rounds_and_the_knowledge_base(quick_config, tmp_path):
    out = tmp_path / "train"
    process = subprocess.Popen(
        [sys.executable, "-m", "pushlab", "--config", str(quick_config), "train", "--scenario", "open", "--rounds", "500", "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert "0/500 rounds" in process.stderr.readline()
    line = process.stderr.readline()  # finished rounds show as a progress line
    assert re.search(r" [1-9]\d*/500 rounds", line), line
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and 1 <= summary["rounds"] < 500
    assert len(rows(out / "rounds.csv")) == summary["rounds"]
    # The knowledge base is whole and usable.
    evaluated = pushlab(quick_config, "run", "--scenario", "open", "--kb", str(out / "knowledge.npz"), "--out", str(tmp_path / "e"))
    assert evaluated.returncode == 0, evaluated.stderr


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.05, 0.13, 0.29, 0.41, 0.67])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_the_middle_of_physics_is_never_lost(quick_config, tmp_path, delay, signum):
    """Most of a round's time is spent solving physics frames, whose contact callback must not
    swallow the interrupt: whenever the signal comes, the command stops at once and cleanly."""
    process = subprocess.Popen(
        [sys.executable, "-m", "pushlab", "--config", str(quick_config), "train", "--scenario", "open", "--rounds", "500", "--out", str(tmp_path / "t")],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert "0/500 rounds" in process.stderr.readline()  # running
    time.sleep(delay)  # not a wait for state: it picks the moment of the interrupt
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=30)
    # A shell reads 130 both from `return 130` and from a process that SIGINT ended after saying
    # "interrupted" (a rare way out, seen about once in ten runs here: the interrupt runs again on
    # the interpreter's way out); either way the command stopped at once and said so.
    stopped = (130, -signal.SIGINT) if signum == signal.SIGINT else (128 + signum,)
    assert process.returncode in stopped, stderr
    if signum == signal.SIGINT:
        assert stderr.rstrip().endswith("interrupted"), stderr
    assert "Exception ignored" not in stderr and "Traceback" not in stderr


@pytest.mark.slow
def test_the_own_tables_ablation_runs_only_sequential_again(reachable, tmp_path):
    out = tmp_path / "readings"
    run = ("experiment", "paper", "--scenario", str(reachable), "--scale", "0.004", "--seeds", "2", "--set", REACHABLE_CAP)
    result = pushlab(TINY, *run, "--out", str(out), "--ablation", "own-tables")
    assert result.returncode == 0, result.stderr
    assert "48/48 rounds" in result.stderr  # the default's 2 algorithms x 2 seeds x 8 rounds, and sequential's again
    assert sorted(p.name for p in (out / "own-tables").iterdir()) == ["sequential"]
    results = json.loads((out / "results.json").read_text())
    ablation = results["ablations"]["own-tables"]
    assert ablation["algorithms"]["single"] == results["algorithms"]["single"]  # the default's rounds, not run again
    assert ablation["algorithms"]["sequential"] != results["algorithms"]["sequential"]
    expected = expected_ratio(out / "own-tables", ("sequential", "trained"), ("sequential", "untrained"))
    assert ablation["ratios"]["trained_over_untrained"]["per_seed"] == pytest.approx(expected["per_seed"])
    report = (out / "report.md").read_text()
    assert "## Ablation: own-tables" in report and "Only sequential ran again" in report
    assert (out / "ablation_learning_curves.png").stat().st_size > 10_000
