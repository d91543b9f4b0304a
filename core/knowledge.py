"""Knowledge-base files: the learned Q tables with tau, algorithm and step count.

A knowledge base is a NumPy ``.npz`` archive (a zip of ``.npy`` files, read without pickle)
holding one JSON header and two arrays per table. The header has a format version and a
fingerprint of everything that fixes what the tables mean: the state encoding, the action
sets, the robots in their order, the algorithm. A file whose fingerprint differs from the
learner's is refused with the list of what differs.

A load reads nothing it has not checked. The file must be a regular file no larger than the
learner's tables could make it (a block for every state of the state encoding); the zip's
directory must be small; each member's dtype and shape, as its ``.npy`` header declares them,
must be what the header or table it belongs to can hold before its data is read, and its size
in the directory just that (``core/npz.py``); the header must nest shallowly, and every header
field must have its type and range. So a small archive that would inflate to gigabytes, or a
huge sparse file, is refused before memory is spent on it.

Saves are atomic (``core.files.write_atomically``): the file on disk is always a complete
old or new version. ``knowledge_content`` lets a knowledge base be written together with
other files, as ``pushlab train`` writes it with its results.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .config import ASSETS
from .errors import InputError
from .files import Content, FileError, open_regular, write_atomically
from .npz import ZIP_MAGIC, Declared, check_directory, parse_json, read_member
from .qlearning import QLearner, QTable
from .schema import to_plain
from .state import StateConfig

FORMAT = "pushlab-knowledge"
VERSION = 1
HEADER_KEYS = ("format", "version", "fingerprint", "meaning", "algorithm", "tau", "steps")
OPTIONAL_HEADER_KEYS = ("provenance",)  # what made the file (``pushlab train`` records it)
SHIPPED = ASSETS / "knowledge"  # the ready-trained demos, by name
MAX_TAU = 1e6  # far above any sensible temperature (the paper's tau0 is 0.99)
MAX_STEPS = 2**53  # step counts stay exact as doubles (JSON, browsers)
MAX_HEADER_BYTES = 1 << 16  # the JSON header; a real one is under 1 kB
MAX_HEADER_DEPTH = 64  # its nesting; a real one nests 4 deep
MAX_DIRECTORY_BYTES = 1 << 16  # the zip's list of members, which zipfile reads whole
MEMBER_OVERHEAD = 1 << 16  # per member, beyond its data: zip and .npy headers


class KnowledgeError(InputError):
    """A knowledge-base file that cannot be used, with the reason in one line."""


def meaning(learner: QLearner, state: StateConfig) -> dict:
    """Everything that fixes the meaning of the learner's tables."""
    return {"state": to_plain(state), **learner.meaning()}


def fingerprint(described: dict) -> str:
    return hashlib.sha256(json.dumps(described, sort_keys=True).encode()).hexdigest()[:16]


@functools.cache
def known_knowledge_bases() -> tuple[str, ...]:
    """The names of the shipped, ready-trained knowledge bases (they come with the package)."""
    return tuple(sorted(p.stem for p in SHIPPED.glob("*.npz")))


def knowledge_path(name_or_file: str | Path) -> Path:
    """A shipped knowledge base by name (``paper-8b-sequential``) or a file path."""
    path = Path(name_or_file)
    if path.suffix == ".npz" or path.exists() or str(name_or_file) not in known_knowledge_bases():
        return path
    return SHIPPED / f"{name_or_file}.npz"


def knowledge_content(learner: QLearner, state: StateConfig, provenance: dict | None = None) -> Content:
    """What writes the learner's tables, as they are now, as a knowledge base: for
    ``write_atomically``, alone or beside other files. ``provenance``: what made them,
    recorded in the header."""
    described = meaning(learner, state)
    header = {
        "format": FORMAT,
        "version": VERSION,
        "fingerprint": fingerprint(described),
        "meaning": described,
        "algorithm": learner.algorithm,
        "tau": learner.tau,
        "steps": learner.steps,
        **({"provenance": provenance} if provenance is not None else {}),
    }
    arrays = {"header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)}
    for i, table in enumerate(learner.tables):
        arrays[f"table{i}_states"], arrays[f"table{i}_values"] = table.to_arrays()
    return lambda f: np.savez_compressed(f, **arrays)  # unvisited actions' zeros: a tenth of the size


def save_knowledge(path: str | Path, learner: QLearner, state: StateConfig) -> None:
    """Write the learner's tables to ``path`` atomically."""
    try:
        write_atomically({Path(path): knowledge_content(learner, state)})
    except FileError as err:
        raise KnowledgeError(str(err)) from None


def load_knowledge(path: str | Path, learner: QLearner, state: StateConfig) -> dict | None:
    """Replace the learner's tables and step count by those saved in ``path``; tau restarts at
    tau0 or is restored from the file, as ``learning.tau_on_load`` says (docs/paper.md).
    The file's provenance, if it records one."""
    header, tables = _read(Path(path), learner, state)
    for table, (states, values) in zip(learner.tables, tables):
        table.load_arrays(states, values)
    learner.tau = float(header["tau"]) if learner.config.tau_on_load == "restore" else learner.config.tau0
    learner.steps = header["steps"]
    return header.get("provenance")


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


def _read(path: Path, learner: QLearner, state: StateConfig) -> tuple[dict, list[tuple[np.ndarray, np.ndarray]]]:
    """The checked header and tables of ``path``, for ``learner``; nothing is read unchecked."""
    try:
        with open_regular(path) as f:
            _check_archive(path, f, _largest_file(learner, state))
            with zipfile.ZipFile(f) as archive:
                count = _table_count(path, archive.namelist())
                header = parse_json(_read_member(archive, "header.npy", _header_check(path)).tobytes(), MAX_HEADER_DEPTH)
                _check_header(path, header, learner, state)
                if count != len(learner.tables):
                    raise KnowledgeError(f"{path}: holds {count} tables, expected {len(learner.tables)}")
                tables = [_read_table(path, archive, i, table, state.n_states) for i, table in enumerate(learner.tables)]
    except FileError as err:
        raise KnowledgeError(str(err)) from None
    except KnowledgeError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, KeyError, OSError, UnicodeDecodeError, json.JSONDecodeError):
        raise KnowledgeError(f"{path}: corrupt or truncated knowledge base") from None
    except MemoryError:
        raise KnowledgeError(f"{path}: too large for the memory available") from None
    except ValueError:  # a foreign .npy header, a JSON header too deep (npz.OutOfBounds) or with a huge number
        raise KnowledgeError(f"{path}: not a PushLab knowledge base") from None
    return header, tables


def _largest_file(learner: QLearner, state: StateConfig) -> int:
    """The size of a knowledge base of ``learner`` whose every table has a block for every state."""
    members = 1 + 2 * len(learner.tables)
    data = sum(state.n_states * 8 * (1 + math.prod(table.shape)) for table in learner.tables)
    return MAX_HEADER_BYTES + MAX_DIRECTORY_BYTES + members * MEMBER_OVERHEAD + data


def _check_archive(path: Path, f, largest: int) -> None:
    """Refuse a file larger than ``largest``, one that is not a zip, and a zip whose directory
    is large: ``zipfile`` reads the whole directory into memory before anything else."""
    size = os.fstat(f.fileno()).st_size
    if size > largest:
        raise KnowledgeError(f"{path}: {size} bytes, larger than a knowledge base of this setup can be ({largest} bytes)")
    magic = f.read(len(ZIP_MAGIC))
    if not magic:
        raise EOFError
    if magic != ZIP_MAGIC:
        raise KnowledgeError(f"{path}: not a PushLab knowledge base")
    check_directory(f, MAX_DIRECTORY_BYTES)


def _table_count(path: Path, names: list[str]) -> int:
    """The number of tables in an archive of ``names``, refused unless it holds a header and
    the two arrays of each table only."""
    count = 0
    while f"table{count}_states.npy" in names:
        count += 1
    known = {"header.npy"} | {f"table{i}_{part}.npy" for i in range(count) for part in ("states", "values")}
    if "header.npy" not in names or not set(names) <= known or len(set(names)) != len(names):
        raise KnowledgeError(f"{path}: not a PushLab knowledge base")
    return count


# Checks an array's declared dtype and shape before its data is read; raises KnowledgeError.
Check = Callable[[np.dtype, tuple[int, ...]], None]


def _read_member(archive: zipfile.ZipFile, name: str, check: Check) -> np.ndarray:
    """The array of member ``name``, read once ``check`` has passed the dtype and shape its
    ``.npy`` header declares (``npz.read_member``)."""

    def checked(found: Declared) -> None:
        check(found.dtype, found.shape)

    return read_member(archive, name, checked)


def _header_check(path: Path) -> Check:
    def check(dtype: np.dtype, shape: tuple[int, ...]) -> None:
        if dtype != np.uint8 or len(shape) != 1 or shape[0] > MAX_HEADER_BYTES:
            raise KnowledgeError(f"{path}: not a PushLab knowledge base")

    return check


def _check_header(path: Path, header, learner: QLearner, state: StateConfig) -> None:
    """Refuse a header of another format or setup, or with a field of the wrong type or range."""
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise KnowledgeError(f"{path}: not a PushLab knowledge base")
    version = header.get("version")
    if type(version) is not int or version != VERSION:
        raise KnowledgeError(f"{path}: format version {_shown(version)}, this PushLab reads version {VERSION}")
    if not set(HEADER_KEYS) <= set(header) <= set(HEADER_KEYS + OPTIONAL_HEADER_KEYS):
        raise KnowledgeError(
            f"{path}: invalid header (its keys must be {', '.join(HEADER_KEYS)}, and may be {', '.join(OPTIONAL_HEADER_KEYS)})"
        )
    if not isinstance(header.get("provenance", {}), dict):
        raise KnowledgeError(f"{path}: invalid header (provenance must be a mapping, got {_shown(header['provenance'])})")
    expected, saved = meaning(learner, state), header["meaning"]
    if header["fingerprint"] != fingerprint(expected) or saved != expected:
        if not isinstance(saved, dict):
            raise KnowledgeError(f"{path}: learned under another setup, which the file does not describe")
        readings = [m.get("sequential_tables", "conditioned") if m.get("algorithm") == "sequential" else None for m in (saved, expected)]
        if None not in readings and readings[0] != readings[1]:
            raise KnowledgeError(
                f"{path}: learned with sequential's {readings[0]} tables; this setup reads them {readings[1]} (learning.sequential_tables)"
            )
        differences = describe_differences(saved, expected) or "its fingerprint does not match the setup it describes"
        raise KnowledgeError(f"{path}: learned under another setup ({differences})")
    if header["algorithm"] != learner.algorithm:
        raise KnowledgeError(f"{path}: invalid header (algorithm {_shown(header['algorithm'])}, its tables are {learner.algorithm}'s)")
    tau, steps = header["tau"], header["steps"]
    if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not 0 < tau <= MAX_TAU:  # NaN fails too
        raise KnowledgeError(f"{path}: invalid header (tau must be a number in (0, {MAX_TAU:g}], got {_shown(tau)})")
    if type(steps) is not int or not 0 <= steps <= MAX_STEPS:
        raise KnowledgeError(f"{path}: invalid header (steps must be a whole number in [0, 2^53], got {_shown(steps)})")


def _shown(value) -> str:
    """A header value in an error message: short, and a list or mapping only by its kind."""
    if isinstance(value, (list, dict)):
        return "a list" if isinstance(value, list) else "a mapping"
    text = json.dumps(value)
    return text if len(text) <= 40 else f"{text[:37]}..."


def _read_table(path: Path, archive: zipfile.ZipFile, i: int, table: QTable, n_states: int) -> tuple[np.ndarray, np.ndarray]:
    """Table ``i``'s states and values, checked to fit ``table`` and a state encoding of ``n_states``."""

    def damaged(reason: str) -> KnowledgeError:
        return KnowledgeError(f"{path}: table {i} is damaged ({reason})")

    def check_states(dtype: np.dtype, shape: tuple[int, ...]) -> None:
        if dtype != np.int64 or len(shape) != 1:
            raise damaged("wrong data types")
        if shape[0] > n_states:
            raise damaged(f"more states than the state encoding has ({n_states})")

    states = _read_member(archive, f"table{i}_states.npy", check_states)
    expected = (len(states), *table.shape)

    def check_values(dtype: np.dtype, shape: tuple[int, ...]) -> None:
        if dtype != np.float64:
            raise damaged("wrong data types")
        if shape != expected:
            raise damaged(f"shape {shape}, expected {expected}")

    values = _read_member(archive, f"table{i}_values.npy", check_values)
    try:
        table.check_arrays(states, values)
    except ValueError as err:
        raise damaged(str(err)) from None
    if len(states) and states.max() >= n_states:
        raise damaged("invalid state indices")
    return states, values
