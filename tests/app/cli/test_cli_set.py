"""`--set KEY=VALUE` on the `pushlab` command line: config overrides, validated like the file, recorded in summary.json."""

from __future__ import annotations

import csv
import json

import pytest

from pushlab.app.cli.parser import parse_args
from pushlab.app.config import load_app_config
from tests.app.cli.test_cli import TINY, assert_usage_error, run


def config_of(*argv: str):
    """The config a command line runs with, read as the command reads it."""
    args = parse_args(list(argv))
    return load_app_config(args.config, args.overrides)


@pytest.fixture
def bad_config(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(TINY.read_text(encoding="utf-8").replace("epsilon: 0.9 ", "epsilon: 1.7 "), encoding="utf-8")
    return path


@pytest.mark.parametrize("where", ["after", "before"])
def test_an_override_is_validated_like_the_file(bad_config, where):
    setting = ("--set", "learning.epsilon=1.7")
    args = ("check-config", str(TINY), *setting) if where == "after" else (*setting, "check-config", str(TINY))
    line = assert_usage_error(run(*args))
    file_line = assert_usage_error(run("check-config", str(bad_config)))
    assert line == "error: --set learning.epsilon=1.7: learning.epsilon: must be in (0, 1), got 1.7"
    assert line.removeprefix("error: --set learning.epsilon=1.7") == file_line.removeprefix(f"error: {bad_config}")


def test_a_good_override_passes_check_config():
    result = run("check-config", str(TINY), "--set", "learning.epsilon=0.5", "--set", "arbitration.rl_probability=1")
    assert (result.returncode, result.stdout, result.stderr) == (0, "ok\n", "")


@pytest.mark.parametrize(
    "override, message",
    [
        ("learning.nope=1", "--set learning.nope=1: no such key (known keys in learning: algorithm, epsilon, "),
        ("nope.tau0=1", "--set nope.tau0=1: no such key (known sections: state, actions, learning, "),
        ("learning.epsilon.x=1", "--set learning.epsilon.x=1: no such key (learning.epsilon is a value, not a section)"),
        ("learning", "--set learning: expected KEY=VALUE"),
        ("learning.tau0=abc", "--set learning.tau0=abc: learning.tau0: must be a number, got 'abc'"),
        ("physics.frames_per_step=0.5", "--set physics.frames_per_step=0.5: physics.frames_per_step: must be an integer, got 0.5"),
        ("ga.weights=[1,", "--set ga.weights=[1,: not valid YAML at line 1, column 4: "),
    ],
    ids=["unknown-key", "unknown-section", "below-a-value", "no-equals", "not-a-number", "not-an-integer", "bad-yaml"],
)
def test_a_bad_override_is_one_line_naming_it(override, message):
    assert_usage_error(run("check-config", str(TINY), "--set", override), f"error: {message}")


def test_an_override_that_breaks_a_relation_names_the_file_and_the_overrides():
    line = assert_usage_error(run("--set", "learning.tau0=0.01", "check-config", str(TINY)))
    assert line == f"error: {TINY} with --set learning.tau0=0.01: learning.tau_min: must be <= tau0 (0.01), got 0.02"


def test_overrides_are_in_force():
    config = config_of("--config", str(TINY), "serve", "--set", "learning.tau0=0.5", "--set", "actions.forces=[20, 40]")
    assert config.learning.tau0 == 0.5
    assert config.actions.forces == (20.0, 40.0)


def test_a_key_the_file_leaves_to_its_default_can_be_set():
    assert "vision" not in TINY.read_text(encoding="utf-8")
    assert config_of("--config", str(TINY), "--set", "vision.in_loop=true", "bench").vision.in_loop is True


def test_overrides_before_and_after_the_command_both_apply_in_that_order():
    args = parse_args(["--set", "learning.tau0=0.5", "--set", "learning.mu=0.5", "check-config", str(TINY), "--set", "learning.tau0=0.7"])
    assert args.overrides == ["learning.tau0=0.5", "learning.mu=0.5", "learning.tau0=0.7"]
    config = load_app_config(args.file, args.overrides)
    assert (config.learning.tau0, config.learning.mu) == (0.7, 0.5)
    assert parse_args(["check-config", str(TINY)]).overrides == []


def test_the_last_of_two_overrides_wins_on_the_command_line():
    ok = run("--set", "learning.epsilon=1.7", "check-config", str(TINY), "--set", "learning.epsilon=0.5")
    assert (ok.returncode, ok.stdout) == (0, "ok\n"), ok.stderr
    assert_usage_error(run("--set", "learning.epsilon=0.5", "check-config", str(TINY), "--set", "learning.epsilon=1.7"), "--set learning.epsilon=1.7")


def test_set_without_a_value():
    assert_usage_error(run("check-config", str(TINY), "--set"), "argument --set: expected one argument")


@pytest.mark.parametrize("command", ["run", "train"])
def test_run_and_train_record_the_overrides_and_run_with_them(tmp_path, command):
    out = tmp_path / "out"
    result = run(
        "--set", "rounds.step_cap=3", command, "--config", str(TINY), "--scenario", "open", "--rounds", "1", "--out", str(out),
        "--set", "learning.tau0=0.5",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["overrides"] == ["rounds.step_cap=3", "learning.tau0=0.5"]
    with open(out / "rounds.csv", newline="") as f:
        (row,) = csv.DictReader(f)
    assert int(row["steps"]) <= 3  # the step cap of the override, not the file's 5000


def test_run_without_overrides_records_an_empty_list(tmp_path):
    config, out = tmp_path / "capped.yaml", tmp_path / "out"
    config.write_text(TINY.read_text(encoding="utf-8").replace("step_cap: 5000", "step_cap: 2"), encoding="utf-8")
    result = run("run", "--config", str(config), "--scenario", "open", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert json.loads((out / "summary.json").read_text())["overrides"] == []
