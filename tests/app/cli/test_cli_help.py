"""What `pushlab` says about itself: --version, --help (fast: without the heavy libraries),
every option's default, examples for every command, and the shipped scenarios."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from pushlab.app.cli.later import Later
from pushlab.app.cli.parser import build_parser
from pushlab.robots.injection import load_schedule
from pushlab.robots.scenario import known_scenarios, load_scenario

ROOT = Path(__file__).resolve().parents[3]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pushlab", *args], cwd=ROOT, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_version(flag):
    from importlib.metadata import version

    result = run(flag)
    assert (result.returncode, result.stdout, result.stderr) == (0, f"pushlab {version('pushlab')}\n", "")


@pytest.mark.parametrize("argv", [["--help"], ["serve", "--help"], ["experiment", "--help"], ["vision", "detect", "--help"]])
def test_help_loads_neither_viser_nor_matplotlib_nor_opencv(argv):
    probe = (
        "import json, sys\n"
        "from pushlab.app.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & {'viser', 'matplotlib', 'cv2', 'ray', 'websockets'})))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "usage: pushlab" in result.stdout
    assert json.loads(result.stdout.splitlines()[-1]) == []


def commands(parser: argparse.ArgumentParser, prefix: str = "pushlab"):
    """Every (name, parser) of the command line that runs something, nested groups included."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                nested = any(isinstance(a, argparse._SubParsersAction) for a in sub._actions)
                yield from commands(sub, f"{prefix} {name}") if nested else [(f"{prefix} {name}", sub)]


def test_every_command_ends_its_help_with_examples_of_itself():
    found = dict(commands(build_parser()))
    assert {"pushlab serve", "pushlab run", "pushlab scenarios", "pushlab vision calibrate"} <= set(found)
    for name, parser in found.items():
        text = parser.format_help()
        examples = text.split("examples:\n", 1)[1].splitlines()
        assert 1 <= len(examples) <= 2 and all(line.startswith(f"  {name}") for line in examples), (name, examples)


def test_every_command_names_a_function_that_is_there():
    """A command's function is imported when it runs (``Later``): each must name one that exists."""
    found = dict(commands(build_parser()))
    for name, parser in found.items():
        command = parser.get_default("run")
        assert isinstance(command, Later) and callable(command.resolve()), name
    assert {(c.module, c.function) for c in (found["pushlab run"].get_default("run"), found["pushlab train"].get_default("run"))} == {
        ("pushlab.app.cli.commands", "run"), ("pushlab.app.cli.commands", "train"),
    }


def test_every_option_with_a_default_shows_it():
    """An option that has a value when left out says what it is; a flag is off, and a required
    option has none."""
    for name, parser in commands(build_parser()):
        formatter = parser._get_formatter()
        for action in parser._actions:
            if not action.option_strings or action.required or isinstance(action, (argparse._HelpAction, argparse._StoreTrueAction)):
                continue
            shown = formatter._expand_help(action) if action.help else ""
            assert "default" in shown, (name, action.option_strings, shown)


def test_scenarios_lists_each_shipped_one_with_its_description():
    result = run("scenarios")
    assert result.returncode == 0 and result.stderr == ""
    scenarios, knowledge, schedules = result.stdout.split("\n\n")
    lines = scenarios.splitlines()
    assert [line.split()[0] for line in lines] == known_scenarios() == ["open", "paper-8a", "paper-8b", "random", "testbed"]
    for line, name in zip(lines, known_scenarios()):
        description = load_scenario(name).description
        assert description and line.endswith(description) and "\n" not in description
    heading, *names = knowledge.splitlines()
    assert "--kb NAME" in heading and [n.strip() for n in names] == ["paper-8b-sequential", "paper-8b-single"]
    heading, *lines = schedules.splitlines()
    assert "--inject NAME" in heading and [line.split()[0] for line in lines] == ["passage-narrowed"]
    assert lines[0].endswith(load_schedule("passage-narrowed").description)
