"""What produced a result, recorded beside it in ``summary.json`` and ``results.json`` so
that a reader can check it and rerun it: the PushLab version and, run from a checkout, its
git commit; the command line; the config and scenario files with their SHA-256; and the
knowledge base evaluated, with its SHA-256 and the fingerprint of the setup its tables are for.
(The ``--set`` overrides are recorded beside it, under ``overrides``.)
"""

from __future__ import annotations

import hashlib
import shlex
import subprocess
from importlib import metadata
from pathlib import Path

from ..core.files import FileError, open_regular

PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def version() -> str:
    try:
        return metadata.version("pushlab")
    except metadata.PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown"


def git_commit() -> str | None:
    """The checkout's commit, with ``-dirty`` when files differ from it; None for an installed wheel."""
    if not (PACKAGE_ROOT / ".git").exists():
        return None
    try:
        done = subprocess.run(
            ["git", "-C", str(PACKAGE_ROOT), "describe", "--always", "--dirty", "--abbrev=40"],
            capture_output=True, text=True, timeout=10, check=False,
        )  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):  # no git on this machine
        return None
    if done.returncode != 0:
        return None
    return done.stdout.strip() or None


def file_record(path: str | Path) -> dict:
    """A file as provenance names it: its path and the SHA-256 of its bytes."""
    digest = hashlib.sha256()
    with open_regular(path) as f:
        try:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        except OSError as err:
            raise FileError(path, f"cannot be read ({err.strerror})") from None
    return {"path": str(path), "sha256": digest.hexdigest()}


def provenance(argv: list[str], config: str | Path, scenario: str | Path, knowledge: dict | None = None) -> dict:
    """``knowledge``: the ``file_record`` of the knowledge base evaluated, with its ``fingerprint``."""
    return {
        "pushlab_version": version(),
        "git_commit": git_commit(),
        "command": shlex.join(["pushlab", *argv]),
        "config": file_record(config),
        "scenario": file_record(scenario),
        "knowledge": knowledge,
    }
