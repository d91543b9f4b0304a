"""Where the commands write, checked before the work that fills it: the ``--out`` folder,
refused when it holds earlier results (unless ``--force``) and created once every input has
been checked, and the files other options name (``--record``, ``--gif``, ``--mp4``)."""

from __future__ import annotations

from pathlib import Path

from ...core.errors import InputError

KNOWLEDGE_FILE = "knowledge.npz"
INJECTIONS_FILE = "injections.csv"


def results_folder(out: str, force: bool, marker: str, what: str) -> Path:
    """The --out folder, refused when it holds ``marker`` (results of ``what``) unless --force."""
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--out {folder}: exists and is not a folder")
    if (folder / marker).exists() and not force:
        raise InputError(f"--out {folder}: already holds {what} ({marker}); use --force to overwrite")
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
