"""``scripts/serve`` and ``scripts/setup`` as a first-time user runs them, in a copy of the
repository whose ``.venv`` holds stand-ins for its python and pushlab that log what they are asked."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
STAND_IN = '#!/usr/bin/env bash\necho "{name} $*" >> "$(dirname "$0")/../calls.log"\n'


def copy_of_the_repository(folder: Path) -> Path:
    (folder / "scripts").mkdir(parents=True)
    for script in ("setup", "serve"):
        shutil.copy(ROOT / "scripts" / script, folder / "scripts" / script)
    shutil.copy(ROOT / "pyproject.toml", folder / "pyproject.toml")
    bin_folder = folder / ".venv" / "bin"
    bin_folder.mkdir(parents=True)
    for name in ("python", "pushlab"):
        (bin_folder / name).write_text(STAND_IN.format(name=name))
        (bin_folder / name).chmod(0o755)
    return folder


def serve(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(folder / "scripts" / "serve"), "--port", "0"], capture_output=True, text=True, timeout=60)


def test_serve_says_what_it_does_while_it_sets_up_the_first_time_and_installs_what_it_did(tmp_path):
    folder = copy_of_the_repository(tmp_path / "repo")

    first = serve(folder)

    assert first.returncode == 0, first.stderr
    assert first.stderr.splitlines() == [
        "setting up PushLab in .venv (first run: about 1-2 minutes)...",
        "PushLab set up in .venv",
        "starting the console...",
    ]
    assert first.stdout == ""
    assert (folder / ".venv" / "calls.log").read_text().splitlines() == [
        "python -m pip install -qq --upgrade pip",
        "python -m pip install -qq -e .",
        "python -m pushlab.app.warm",
        "pushlab serve --port 0",
    ]

    again = serve(folder)  # installed: no set-up, no word of one

    assert (again.returncode, again.stderr) == (0, "starting the console...\n")
    assert (folder / ".venv" / "calls.log").read_text().splitlines()[4:] == ["pushlab serve --port 0"]
