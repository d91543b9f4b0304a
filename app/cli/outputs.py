"""Where the commands write, checked before the work that fills it: the ``--out`` folder,
refused when it holds earlier results (unless ``--force``) and created once every input has
been checked (or, with ``--resume``, continued), and the files other options name (``--record``, ``--gif``, ``--mp4``)."""

from __future__ import annotations

from pathlib import Path

from ..experiments import EXPERIMENT_FILE
from ...core.errors import InputError

KNOWLEDGE_FILE = "knowledge.npz"
INJECTIONS_FILE = "injections.csv"
# The files that make a folder some command's results, and what they are. Every command
# refuses a folder holding any of them, not only its own: each overwrites some of another's
# (train writes run's rounds.csv and summary.json), and a folder that mixes the two would
# describe neither.
RESULTS_FILES = {
    KNOWLEDGE_FILE: "a knowledge base", "rounds.csv": "results", "summary.json": "results", EXPERIMENT_FILE: "an experiment",
}  # fmt: skip


def results_folder(out: str, force: bool, *, resume: bool | None = None) -> Path:
    """The --out folder, refused when it holds results of any command (``RESULTS_FILES``) unless
    --force overwrites them or ``resume`` (--resume) continues the run whose results they are
    (None: the command has no --resume)."""
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--out {folder}: exists and is not a folder")
    held = [name for name in RESULTS_FILES if (folder / name).exists()]
    if held and not force and not resume:
        what = " and ".join(dict.fromkeys(RESULTS_FILES[name] for name in held))
        continued = "" if resume is None else ", or --resume to continue an unfinished run"
        raise InputError(f"--out {folder}: already holds {what} ({', '.join(held)}); use --force to overwrite{continued}")
    return folder


def create_folder(folder: Path) -> None:
    """Create the --out folder once every input has been checked."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"--out {folder}: cannot be created ({err.strerror})") from None


def output_file(option: str, value: str, suffix: str | None = None) -> Path:
    """The file ``option`` names, once it can be written where it is (a folder that exists,
    not a folder itself, ending in ``suffix`` if given), checked before the work that fills it."""
    path = Path(value)
    if suffix is not None and path.suffix.lower() != suffix:
        raise InputError(f"{option} {path}: must end in {suffix}")
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder, not a file")
    if not path.resolve().parent.is_dir():
        raise InputError(f"{option} {path}: its folder {path.resolve().parent} does not exist")
    return path
