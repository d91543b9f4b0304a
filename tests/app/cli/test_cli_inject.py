"""`pushlab experiment inject`: every round without and with a schedule, untrained and
trained, measured, plotted and reported; bad input refused before anything runs."""

from __future__ import annotations

import csv
import json
import math
import re
import signal
import statistics
import subprocess
import sys

import pytest
import yaml

from pushlab.app.cli import main
from pushlab.app.cli.parser import parse_args
from pushlab.app.config import load_app_config
from pushlab.core.knowledge import knowledge_path
from pushlab.robots.config import DEFAULT_CONFIG
from pushlab.robots.injection import load_schedule
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario
from tests.app.cli.test_cli import ROOT, TINY
from tests.app.cli.test_cli_experiment import results_without_time, round_files

CAP = "rounds.step_cap=600"  # untrained rounds stop here; trained ones reach the goal in about 400 steps
CONDITIONS = ("untrained", "trained")


def pushlab(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pushlab", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def rows(path) -> list[dict]:
    return list(csv.DictReader(open(path)))


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """The shipped schedule (a post dropped into the passage at step 40 of every round) on
    paper-8b, two rounds of one seed, untrained and from the shipped knowledge base."""
    out = tmp_path_factory.mktemp("inject") / "exp"
    args = ("experiment", "inject", "--schedule", "passage-narrowed", "--kb", "paper-8b-sequential", "--rounds", "2", "--seeds", "1",
            "--set", CAP, "--workers", "1", "--out", str(out))  # fmt: skip
    return pushlab(*args), out


ONE_SEED = re.escape("(not enough seeds for a 95 % CI)")  # one seed gives no interval


@pytest.mark.slow
def test_the_injection_costs_steps_and_every_number_follows_from_the_rounds(paper_run):
    result, out = paper_run
    assert result.returncode == 0, result.stderr
    assert re.fullmatch(
        rf"inject experiment on paper-8b, 1 seed x 2 rounds changed by the schedule: extra steps untrained [+-]\d+ {ONE_SEED} over 2 pairs, "
        rf"trained \+\d+ {ONE_SEED} over [12] pairs?; \d+ s; results in {out}/results.json, report in {out}/report.md\n",
        result.stdout,
    ), result.stdout
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is True and results["seeds"] == [0] and results["rounds"] == 2 and results["injected_rounds"] == [0, 1]
    assert results["schedule"]["path"].endswith("assets/schedules/passage-narrowed.yaml") and results["algorithm"] == "sequential"
    assert results["provenance"]["knowledge"]["path"].endswith("paper-8b-sequential.npz") and results["overrides"] == [CAP]
    assert list(results["conditions"]) == list(CONDITIONS)

    scenario = load_scenario("paper-8b")
    config = load_app_config(str(DEFAULT_CONFIG), [CAP])
    schedule = load_schedule("passage-narrowed")
    goal = (scenario.goal.x, scenario.goal.y)
    for condition in CONDITIONS:
        found = results["conditions"][condition]
        overall, seed0 = found["overall"], found["per_seed"]["0"]
        every = rows(out / condition / "seed0" / "rounds.csv")
        assert [r["round"] for r in every] == ["0", "1"]
        # A trained box can be in the passage by step 40: the post, which would overlap it, is refused and the pair not measured.
        assert {r["status"] for r in every} <= {"measured", "refused"} and (condition == "trained" or {r["status"] for r in every} == {"measured"})
        table = [r for r in every if r["status"] == "measured"]
        assert table and {r["injection_step"] for r in table} == {"40"}
        steps = {arm: [int(r[f"steps_{arm}"]) for r in table] for arm in ("without", "with")}
        # A post in the passage never shortens a round: not for robots that push at random, not for trained ones.
        assert statistics.mean(steps["with"]) >= statistics.mean(steps["without"])
        extra = [int(r["extra_steps"]) for r in table]
        assert overall["extra_steps"]["mean"] == pytest.approx(statistics.mean(extra)) and overall["extra_steps"]["ci95"] is None  # one seed
        assert overall["extra_steps"]["median"] == pytest.approx(statistics.median(extra))
        assert overall == seed0
        assert overall["steps"]["with"] == pytest.approx(statistics.mean(steps["with"]))

        # The rounds with the schedule, rerun here: their recovery from the per-step distances.
        knowledge = str(knowledge_path("paper-8b-sequential")) if condition == "trained" else None
        recovered = []
        for row in table:
            r = int(row["round"])
            (rerun,) = run_rounds(RoundsPlan(config, scenario, rounds=1, seed=0, first=r, knowledge=knowledge, schedule=schedule))
            assert rerun.steps == int(row["steps_with"])
            distances = [math.dist((scenario.box.x, scenario.box.y), goal)] + [math.dist(s.box[:2], goal) for s in rerun.records]
            at = 40
            later = [k for k in range(at + 1, len(distances)) if distances[k] < distances[at]]
            expected = later[0] - at if later else "never"
            assert row["recovery_with"] == str(expected)
            recovered += [expected] if later else []
        assert overall["recovery"]["with"]["mean"] == (pytest.approx(statistics.mean(recovered)) if recovered else None)
    trained = results["conditions"]["trained"]["overall"]
    assert trained["extra_steps"]["mean"] > 0  # trained robots lose their way through the passage
    assert 0 <= trained["after_injection"]["with"]["ga_share"] <= 1 and trained["after_injection"]["with"]["steps"] > 0

    report = (out / "report.md").read_text()
    assert "![" in report and "(distance_around_injection.png)" in report and "passage-narrowed" in report
    assert results["provenance"]["command"] in report
    figure = (out / "distance_around_injection.png").read_bytes()
    assert figure[:4] == b"\x89PNG" and len(figure) > 10_000


def schedule_file(folder, events, name="schedule.yaml"):
    path = folder / name
    path.write_text(yaml.safe_dump({"events": events}))
    return str(path)


POST = {"round": "every", "step": 5, "action": "add", "kind": "fixed", "shape": "circle", "x": 350, "y": 205, "radius": 25}


def small(out, *extra):
    """Untrained rounds of the tiny config, cut short, with a post dropped at step 3."""
    schedule = schedule_file(out.parent, [{**POST, "step": 3}], "post-at-step-3.yaml")
    return ("--config", str(TINY), "--set", "rounds.step_cap=30", "experiment", "inject", "--scenario", "paper-8b",
            "--schedule", schedule, "--out", str(out), *extra)  # fmt: skip


@pytest.mark.slow
def test_results_do_not_depend_on_the_worker_count(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    for out, workers in ((one, "1"), (two, "2")):
        done = pushlab(*small(out, "--rounds", "6", "--seeds", "2", "--workers", workers))
        assert done.returncode == 0, done.stderr
    assert results_without_time(one) == results_without_time(two)
    assert round_files(one) == round_files(two) and len(round_files(one)) == 2


@pytest.mark.slow
def test_ctrl_c_keeps_the_pairs_that_finished(tmp_path):
    out = tmp_path / "stopped"
    process = subprocess.Popen(
        [sys.executable, "-m", "pushlab", *small(out, "--rounds", "400", "--seeds", "2", "--workers", "2")],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert " 0/" in process.stderr.readline()
    # Past what two workers' unfinished jobs of 5 rounds can hold, some job has finished.
    while int(re.search(r" (\d+)/\d+ rounds", process.stderr.readline()).group(1)) <= 2 * 5:
        pass
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is False and "Interrupted" in (out / "report.md").read_text()
    pairs = sum(summary["pairs"] for summary in results["conditions"]["untrained"]["per_seed"].values())
    assert 0 < pairs < 2 * 400
    assert sum(len(rows(path)) for path in out.rglob("rounds.csv")) == pairs


# -- bad input ---------------------------------------------------------------------------------------


@pytest.fixture
def restore_signals():
    """``main`` installs its SIGINT and SIGTERM handlers; give pytest its own back."""
    saved = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    yield
    for signum, handler in saved.items():
        signal.signal(signum, handler)


@pytest.mark.parametrize(
    "make, fragments",
    [
        (lambda tmp: ["--schedule", str(tmp / "missing.yaml")], ("missing.yaml",)),
        (lambda tmp: ["--schedule", "nowhere"], ("unknown schedule 'nowhere'", "passage-narrowed")),
        (lambda tmp: ["--schedule", schedule_file(tmp, [{**POST, "colour": "red"}])], ("events[0]", "colour")),
        (lambda tmp: ["--schedule", schedule_file(tmp, [{**POST, "x": 2000}])], ("outside the arena",)),
        (lambda tmp: ["--schedule", schedule_file(tmp, [{**POST, "round": 5}]), "--rounds", "3"], ("round 5 never comes", "rounds 0-2")),
        (lambda tmp: ["--schedule", "passage-narrowed", "--kb", str(tmp / "missing.npz")], ("--kb", "no such file")),
        (lambda tmp: ["--schedule", "passage-narrowed", "--kb", "paper-8b-sequential", "--algorithm", "single"],
         ("--algorithm single: ", "paper-8b-sequential.npz holds sequential's tables; give --algorithm sequential, or leave it out")),
        (lambda tmp: ["--schedule", "passage-narrowed", "--scale", "0.1"], ("--scale is an option of experiment paper only",)),
        (lambda tmp: ["--schedule", "passage-narrowed", "--rounds", "0"], ("--rounds", "at least 1")),
    ],
    ids=["no-file", "no-name", "unknown-key", "outside", "round-never-comes", "no-kb", "kb-of-another-algorithm", "paper-option", "rounds"],
)
def test_bad_input_is_one_line_before_anything_runs(tmp_path, capsys, restore_signals, make, fragments):
    out = tmp_path / "out"
    assert main(["experiment", "inject", *make(tmp_path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("error: ") and captured.err.count("\n") == 1, captured.err
    assert all(fragment in captured.err for fragment in fragments), captured.err
    assert not out.exists()


def test_an_out_folder_holding_results_is_refused_and_paper_refuses_inject_options(tmp_path, capsys, restore_signals):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text("{}")
    assert main(["experiment", "inject", "--schedule", "passage-narrowed", "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"error: --out {out}: already holds an experiment (results.json); use --force to overwrite\n"
    assert [p.name for p in out.iterdir()] == ["results.json"] and (out / "results.json").read_text() == "{}"
    assert main(["experiment", "paper", "--schedule", "passage-narrowed", "--out", str(tmp_path / "paper")]) == 2
    assert capsys.readouterr().err == "error: pushlab: experiment paper: --schedule is an option of experiment inject only\n"
    assert not (tmp_path / "paper").exists()


def test_config_options_are_taken_before_and_after_experiment_and_its_protocol():
    args = parse_args(["--set", "a=1", "experiment", "--set", "b=2", "inject", "--set", "c=3", "--schedule", "s", "--out", "o"])
    assert (args.overrides, args.protocol, args.rounds, args.seeds, args.workers) == (["a=1", "b=2", "c=3"], "inject", 20, 3, 2)
    args = parse_args(["experiment", "--config", "mine.yaml", "paper", "--out", "o"])
    assert (args.config, args.protocol, args.seeds, args.overrides) == ("mine.yaml", "paper", 5, [])
