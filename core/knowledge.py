"""Knowledge-base files: the learned Q tables with tau, algorithm and step count.

A knowledge base is a NumPy ``.npz`` archive (no pickle: it is read with
``allow_pickle=False``) holding one JSON header and two arrays per table. The header has
a format version and a fingerprint of everything that fixes what the tables mean: the
state encoding, the action sets, the robots in their order, the algorithm. A file whose
fingerprint differs from the learner's is refused with the list of what differs.

Saves are atomic: the archive is written to a temporary file in the same folder, flushed
to disk, then moved over the old file with ``os.replace``, so the file on disk is always
a complete old or new version. A save also removes temporary files left behind by saves
that were killed before they could clean up.
"""

from __future__ import annotations

import glob
import hashlib
import io
import json
import math
import os
import signal
import tempfile
import threading
import zipfile
from contextlib import contextmanager, suppress
from pathlib import Path

import numpy as np

from core.qlearning import QLearner
from core.schema import to_plain
from core.state import StateConfig

FORMAT = "pushlab-knowledge"
VERSION = 1
TEMP_SUFFIX = ".tmp"


class KnowledgeError(ValueError):
    """A knowledge-base file that cannot be used, with the reason in one line."""


def meaning(learner: QLearner, state: StateConfig) -> dict:
    """Everything that fixes the meaning of the learner's tables."""
    return {"state": to_plain(state), **learner.meaning()}


def fingerprint(described: dict) -> str:
    return hashlib.sha256(json.dumps(described, sort_keys=True).encode()).hexdigest()[:16]


def save_knowledge(path: str | Path, learner: QLearner, state: StateConfig) -> None:
    """Write the learner's tables to ``path`` atomically."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise KnowledgeError(f"{path}: the folder {folder} does not exist")
    described = meaning(learner, state)
    header = {
        "format": FORMAT,
        "version": VERSION,
        "fingerprint": fingerprint(described),
        "meaning": described,
        "algorithm": learner.algorithm,
        "tau": learner.tau,
        "steps": learner.steps,
    }
    arrays = {"header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)}
    for i, table in enumerate(learner.tables):
        arrays[f"table{i}_states"], arrays[f"table{i}_values"] = table.to_arrays()
    _remove_stale_temps(path)
    # Ctrl-C or SIGTERM during the few milliseconds of a save take effect right after it, so
    # that an interrupted save never leaves a temporary file or a half-closed archive behind.
    with _signals_deferred():
        try:
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=TEMP_SUFFIX)
        except OSError as err:
            raise KnowledgeError(f"{path}: cannot write in {folder} ({err.strerror})") from None
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, **arrays)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException as err:
            with suppress(FileNotFoundError):
                os.unlink(tmp)
            if isinstance(err, OSError):
                raise KnowledgeError(f"{path}: cannot be written ({err.strerror})") from None
            raise
        _sync_folder(folder)


def load_knowledge(path: str | Path, learner: QLearner, state: StateConfig) -> None:
    """Replace the learner's tables and step count by those saved in ``path``; tau restarts at
    tau0 or is restored from the file, as ``learning.tau_on_load`` says (SPEC 4)."""
    path = Path(path)
    header, tables = _read(path)
    if header.get("format") != FORMAT:
        raise KnowledgeError(f"{path}: not a PushLab knowledge base")
    if header.get("version") != VERSION:
        raise KnowledgeError(f"{path}: format version {header.get('version')!r}, this PushLab reads version {VERSION}")
    expected = meaning(learner, state)
    if header.get("fingerprint") != fingerprint(expected):
        saved = header.get("meaning")
        if not isinstance(saved, dict):
            raise KnowledgeError(f"{path}: learned under another setup, which the file does not describe")
        differences = describe_differences(saved, expected)
        raise KnowledgeError(f"{path}: learned under another setup ({differences})")
    if len(tables) != len(learner.tables):
        raise KnowledgeError(f"{path}: holds {len(tables)} tables, expected {len(learner.tables)}")
    for i, (table, (states, values)) in enumerate(zip(learner.tables, tables)):
        try:
            table.check_arrays(states, values)
        except ValueError as err:
            raise KnowledgeError(f"{path}: table {i} is damaged ({err})") from None
        if len(states) and states.max() >= state.n_states:
            raise KnowledgeError(f"{path}: table {i} is damaged (invalid state indices)")
    tau, steps = header.get("tau"), header.get("steps")
    if not isinstance(tau, float) or not 0 < tau < math.inf or not isinstance(steps, int) or steps < 0:
        raise KnowledgeError(f"{path}: invalid tau or step count in the header")
    for table, (states, values) in zip(learner.tables, tables):
        table.load_arrays(states, values)
    learner.tau = tau if learner.config.tau_on_load == "restore" else learner.config.tau0
    learner.steps = steps


def describe_differences(saved: dict, current: dict, prefix: str = "") -> str:
    """'key: file has X, this setup has Y' for every leaf that differs, joined by '; '."""
    parts = []
    for key in sorted(set(saved) | set(current)):
        where = f"{prefix}.{key}" if prefix else key
        a, b = saved.get(key), current.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            inner = describe_differences(a, b, where)
            if inner:
                parts.append(inner)
        elif a != b:
            parts.append(f"{where}: file has {json.dumps(a)}, this setup has {json.dumps(b)}")
    return "; ".join(parts)


def _read(path: Path) -> tuple[dict, list[tuple[np.ndarray, np.ndarray]]]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise KnowledgeError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise KnowledgeError(f"{path}: is a folder, not a knowledge base") from None
    except OSError as err:
        raise KnowledgeError(f"{path}: cannot be read ({err.strerror})") from None
    try:
        archive = np.load(io.BytesIO(raw), allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise KnowledgeError(f"{path}: not a PushLab knowledge base")
        with archive:
            if "header" not in archive.files:
                raise KnowledgeError(f"{path}: not a PushLab knowledge base")
            header = json.loads(archive["header"].tobytes().decode())
            if not isinstance(header, dict):
                raise KnowledgeError(f"{path}: not a PushLab knowledge base")
            tables = []
            while f"table{len(tables)}_states" in archive.files:
                i = len(tables)
                tables.append((archive[f"table{i}_states"], archive[f"table{i}_values"]))
    except KnowledgeError:
        raise
    except (zipfile.BadZipFile, EOFError, KeyError, OSError, UnicodeDecodeError, json.JSONDecodeError):
        raise KnowledgeError(f"{path}: corrupt or truncated knowledge base") from None
    except ValueError:
        raise KnowledgeError(f"{path}: not a PushLab knowledge base") from None
    return header, tables


@contextmanager
def _signals_deferred():
    """Hold back SIGINT and SIGTERM until the block ends, then deliver them as usual.

    Python runs signal handlers in the main thread only, so a save in another thread cannot
    be interrupted by one and needs nothing held back.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        for signum in caught:
            signal.raise_signal(signum)


def _remove_stale_temps(path: Path) -> None:
    for stale in path.parent.glob(f".{glob.escape(path.name)}.*{TEMP_SUFFIX}"):
        with suppress(OSError):
            stale.unlink()


def _sync_folder(folder: Path) -> None:
    """Make the rename itself durable."""
    with suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
