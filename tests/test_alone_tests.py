"""``--alone-tests`` splits the suite as scripts/test runs it: the parallel half leaves out the
tests marked ``alone``, the second half runs only them, and together they are the whole."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODULE = "tests/robots/test_robot_server.py"  # some of its tests are marked alone, the others not


def collected(*options: str) -> set[str]:
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", MODULE, *options],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode in (0, 5), run.stdout[-2000:] + run.stderr[-2000:]
    return {line for line in run.stdout.splitlines() if re.match(r"tests/.*::", line)}


def test_the_two_halves_are_the_whole_and_apart():
    everything, shared, alone = collected(), collected("--alone-tests=skip"), collected("--alone-tests=only")
    assert alone and shared
    assert shared | alone == everything and not shared & alone
    assert {name.split("::")[-1].split("[")[0] for name in alone} == {
        "test_a_closed_controller_socket_stops_the_robot_at_once", "test_a_thousand_hostile_messages_are_refused_and_the_robot_holds",
    }


def test_a_wrong_choice_is_refused():
    run = subprocess.run([sys.executable, "-m", "pytest", "--alone-tests=sometimes", "--collect-only", MODULE], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 4 and "invalid choice: 'sometimes'" in run.stderr
