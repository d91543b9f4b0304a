"""Recordings: every decision step of a run, compactly, for replay and analysis.

``--record FILE`` on ``run`` and ``train``, and the console's Record button, write one: a
deflated NumPy ``.npz`` read without pickle. It holds a JSON ``header`` (format, version,
what ran: the config, the scenario, the provenance) and one array per quantity, one row per
recorded decision step, rounds in order:

- ``round``, ``step``: the round and the step within it, from 0;
- ``state``: the state index the learner saw; ``removable``: 1 if a removable block was in
  the box's path then (the sweep could be chosen); ``chosen``: each robot's action as chosen;
  ``actions``: as executed (a blocked robot held); ``mechanism``: 0 RL, 1 GA; ``reward``;
  ``tau``: the temperature it drew at;
- ``box``: x, y, angle after the step; ``robots``: each robot's x, y, heading after it;
  ``forces``: each robot's mean push on the box over the step (x, y);
- ``obstacles``: every obstacle as each step ends (id, kind: 0 fixed 1 removable, shape: 0
  circle 1 square, x, y, angle, size), the rows of step k being
  ``obstacle_start[k]:obstacle_start[k + 1]`` (the robots push removable blocks about);
- ``changes``: the obstacle injections of the run, as ``injections.csv`` has them (JSON);
- the Q tables as the robots chose from them, for the replay's learning views, as a history:
  the recording is cut into segments (a round, or the part of one recorded), each starting
  from empty tables, from the tables the segment before ended with (continuous learning), or
  from tables stored once as a base (a knowledge base); then every write to the tables.
  ``segment_first_row``, ``segment_base`` (-1 empty, -2 continued, k: base k, whose tables
  are ``base<k>_<table>_states`` / ``_values`` as in a knowledge base) and per write
  ``q_segment``, ``q_row`` (written before that row's decision), ``q_table``, ``q_state``,
  ``q_entry`` (the entry's flat index in the state's block), ``q_value``.

A 10,000-step recording of two robots takes about 1 MB (docs/injections.md#recordings).
Recordings are files people send each other: ``load_recording`` reads one within bounds
(``core/npz.py``), checking the zip's directory and every array's declared dtype, shape and
size against the others before any data is inflated.
"""

from __future__ import annotations

import array
import hashlib
import json
import re
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..core.arbitration import GA
from ..core.errors import InputError
from ..core.world import FIXED, REMOVABLE, Obstacle, Shape
from ..core.files import Content, FileError, open_regular
from ..core.npz import ZIP_MAGIC, Declared, OutOfBounds, check_directory, declared, parse_json, read_member
from .injection import COLUMNS, InjectionLog

FORMAT, VERSION = "pushlab-recording", 2
PER_STEP = ("round", "step", "state", "removable", "chosen", "actions", "mechanism", "reward", "tau", "box", "robots", "forces")
Q_WRITES = ("q_segment", "q_row", "q_table", "q_state", "q_entry", "q_value")
EMPTY, CONTINUED = -1, -2  # a segment's start, when not a stored base
_BASE = re.compile(r"base(\d+)_(\d+)_(states|values)")  # a stored base's table: its states, or a block per state
# What a recording may hold, checked before anything is read; far beyond what a run records.
MAX_DIRECTORY_BYTES = 1 << 20  # the zip's list of its members, which zipfile reads whole: some 14,000
MAX_HEADER_BYTES = 1 << 20  # the JSON header; a real one is some 4 kB
MAX_CHANGES_BYTES = 16 << 20  # the obstacle changes (JSON): some 100,000 injections
MAX_JSON_DEPTH = 64  # either's nesting; a real one nests 6 deep
MAX_ARRAY_BYTES = 1 << 30  # every array inflated: some 3 million steps of paper-8b, all in a replay's memory
# How each array is kept while recording (array.array's codes) and written (the rest: float32).
STORED = {
    "round": "i", "step": "i", "state": "q", "removable": "B", "chosen": "h", "actions": "h", "mechanism": "B", "reward": "d",
    "tau": "d", "box": "d", "robots": "d", "forces": "d", "obstacles": "d", "obstacle_start": "q",
    "q_segment": "i", "q_row": "q", "q_table": "B", "q_state": "q", "q_entry": "i", "q_value": "d",
}  # fmt: skip
WRITTEN = {
    "round": np.int32, "step": np.int32, "state": np.int64, "removable": np.uint8, "chosen": np.int16, "actions": np.int16,
    "mechanism": np.uint8, "obstacle_start": np.int64, "q_segment": np.int32, "q_row": np.int64, "q_table": np.uint8,
    "q_state": np.int64, "q_entry": np.int32, "q_value": np.float64,
}  # fmt: skip


class RecordingError(InputError):
    """A recording that cannot be read, with the reason in one line."""


class Recorder:
    """Collects the steps of a run's rounds as they happen: ``after_step`` after each step is
    executed, ``round_finished`` with the round's step records once they are all learned from.
    ``attach`` starts a recording in the middle of a round (the console's Record button)."""

    def __init__(self):
        # Numbers go into flat arrays as they come: compact, and nothing for the garbage
        # collector to walk through, however long the run.
        self._data = {name: array.array(code) for name, code in STORED.items()}
        self._pending: dict[int, tuple] = {}  # this round's steps, by step: what the decision saw and chose, the poses
        self._rows = 0
        self._lab = None
        self._tables: list | None = None  # the learner's tables the last segment wrote to
        self._segments: list[tuple[int, int]] = []  # first row, base
        self._bases: list[tuple[str, list]] = []  # digest, the tables' arrays

    @property
    def steps(self) -> int:
        """Steps recorded so far, the round running included."""
        return self._rows + len(self._pending)

    def attach(self, lab) -> None:
        """Record ``lab``'s steps from its next one on, its tables as they are now."""
        if lab is not self._lab:
            self._lab = lab
            tables = lab.maker.learner.tables
            if tables is self._tables:
                base = CONTINUED
            elif not any(len(t) for t in tables):
                base = EMPTY
            else:
                base = self._base(tables)
            self._segments.append((self.steps, base))
            for i, table in enumerate(tables):
                table.on_set = lambda state, entry, value, i=i, shape=table.shape: self._written(i, shape, state, entry, value)
            self._tables = tables

    def detach(self) -> None:
        """Stop watching the tables (the recording ends)."""
        for table in self._tables or ():
            table.on_set = None

    def _base(self, tables) -> int:
        """The index of a stored base holding ``tables``' values (stored now if new)."""
        arrays = [t.to_arrays() for t in tables]
        digest = hashlib.sha256(b"".join(a.tobytes() for pair in arrays for a in pair)).hexdigest()
        for k, (known, _) in enumerate(self._bases):
            if known == digest:
                return k
        self._bases.append((digest, arrays))
        return len(self._bases) - 1

    def _written(self, i: int, shape: tuple[int, ...], state: int, entry: tuple[int, ...], value: float) -> None:
        flat = 0
        for e, n in zip(entry, shape):  # the entry's flat index in the block
            flat = flat * n + e
        d = self._data
        d["q_segment"].append(len(self._segments) - 1)
        d["q_row"].append(self.steps)  # the step executing next sees it
        d["q_table"].append(i)
        d["q_state"].append(state)
        d["q_entry"].append(flat)
        d["q_value"].append(value)

    def after_step(self, lab) -> None:
        """The step ``lab`` has just executed: its decision and everything's pose as it ends."""
        self.attach(lab)
        plant, decision = lab.plant, lab.learning.decision
        if decision is None:
            return
        robots = [v for pose, _ in plant.robot_poses() for v in pose]
        forces = [f for driver in plant.drivers for f in driver.feedback().mean_force_on_box]
        obstacles = [v for o in plant.obstacles() for v in (o.id, o.kind != FIXED, o.shape == Shape.SQUARE, o.x, o.y, o.angle, o.size)]
        self._pending[len(lab.learning.records)] = (decision.observation.removable_in_path, decision.joint, robots, forces, obstacles)

    def round_finished(self, round_index: int, records) -> None:
        """The round's step records (or those of the part of it learned from, when a recording
        stops): the rows of the steps recorded."""
        d = self._data
        for step, record in enumerate(records):
            if step not in self._pending:
                continue  # before the recording began
            removable, chosen, robots, forces, obstacles = self._pending[step]
            d["round"].append(round_index)
            d["step"].append(step)
            d["state"].append(record.state)
            d["removable"].append(removable)
            d["chosen"].extend(chosen)
            d["actions"].extend(record.actions)
            d["mechanism"].append(record.mechanism == GA)
            d["reward"].append(record.reward)
            d["tau"].append(record.tau)
            d["box"].extend(record.box)
            d["robots"].extend(robots)
            d["forces"].extend(forces)
            d["obstacles"].extend(obstacles)
            d["obstacle_start"].append(len(d["obstacles"]) // 7)
            self._rows += 1
        self._pending = {}

    def content(self, header: dict, changes: InjectionLog) -> Content:
        """What writes the recording, for ``write_atomically``."""
        robots = len(self._lab.plant.drivers) if self._lab is not None else 0
        shapes = {
            "chosen": (-1, robots), "actions": (-1, robots), "box": (-1, 3), "robots": (-1, robots, 3), "forces": (-1, robots, 2),
            "obstacles": (-1, 7),
        }  # fmt: skip
        arrays = {
            name: np.frombuffer(values, dtype=STORED[name]).astype(WRITTEN.get(name, np.float32)).reshape(shapes.get(name, -1))
            for name, values in self._data.items()
        }  # fmt: skip
        arrays["obstacle_start"] = np.concatenate(([0], arrays["obstacle_start"]))
        segments = np.array(self._segments, dtype=np.int64).reshape(-1, 2)
        arrays["segment_first_row"], arrays["segment_base"] = segments[:, 0], segments[:, 1]
        for k, (_, tables) in enumerate(self._bases):
            for i, (states, values) in enumerate(tables):
                arrays[f"base{k}_{i}_states"], arrays[f"base{k}_{i}_values"] = states, values
        full = {"format": FORMAT, "version": VERSION, **header}
        arrays["header"] = np.frombuffer(json.dumps(full).encode(), dtype=np.uint8)
        arrays["changes"] = np.frombuffer(json.dumps({"columns": list(COLUMNS), "rows": changes.rows}).encode(), dtype=np.uint8)
        return lambda f: np.savez_compressed(f, **arrays)


def load_recording(path: str | Path) -> tuple[dict, dict[str, np.ndarray], dict]:
    """The header, the arrays (all those the module's docstring names, by name) and the
    obstacle changes of the recording at ``path``, each array of the dtype and shape the others
    and the header's scenario give it; nothing is read unchecked (``core/npz.py``). A file that
    is not one, is damaged, or declares more than it may hold is a one-line ``RecordingError``.
    What the numbers mean (indices in range, steps in order) ``app/recorded.py`` checks, against
    the config and scenario rebuilt from the header."""
    try:
        with open_regular(path) as f:
            # Not a zip at all (a text, an .npy, an empty file) is not a recording, rather than a
            # damaged one; np.load would read an .npy as an array, or call it pickled data.
            if f.read(len(ZIP_MAGIC)) != ZIP_MAGIC:
                raise _not_a_recording(path)
            check_directory(f, MAX_DIRECTORY_BYTES)
            with zipfile.ZipFile(f) as archive:
                names = _member_names(path, archive)
                header = _read_json(archive, "header", MAX_HEADER_BYTES)
                if not isinstance(header, dict) or header.get("format") != FORMAT:
                    raise _not_a_recording(path)
                if header.get("version") != VERSION:
                    raise RecordingError(f"{path}: recording version {_shown(header.get('version'))}, this PushLab reads version {VERSION}")
                needed = {*PER_STEP, *Q_WRITES, "obstacles", "obstacle_start", "segment_first_row", "segment_base"}
                if not needed <= names:
                    raise RecordingError(f"{path}: corrupt recording (it lacks {', '.join(sorted(needed - names))})")
                found = {name: declared(archive, f"{name}.npy") for name in names - {"header", "changes"}}
                _check_declared(path, found, _robots(path, header))
                arrays = {name: read_member(archive, f"{name}.npy", _same_as(found[name])) for name in found}
                changes = _read_json(archive, "changes", MAX_CHANGES_BYTES)
    except RecordingError:
        raise
    except FileError as err:
        raise RecordingError(str(err)) from None
    except OutOfBounds as err:
        raise RecordingError(f"{path}: corrupt recording ({err})") from None
    except MemoryError:
        raise RecordingError(f"{path}: too large for the memory available") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, UnicodeDecodeError):
        raise RecordingError(f"{path}: corrupt or truncated recording") from None
    return header, arrays, changes


def _not_a_recording(path: str | Path) -> RecordingError:
    return RecordingError(f"{path} is not a PushLab recording: make one with pushlab run --record FILE or the console's Record button")


def _member_names(path: str | Path, archive: zipfile.ZipFile) -> set[str]:
    """The names of the archive's arrays (``.npy`` left off), once the zip's directory says they
    are a recording's, each once, and fit within ``MAX_ARRAY_BYTES`` together."""
    listed = archive.infolist()
    names = [info.filename.removesuffix(".npy") for info in listed]
    if not {"header", "changes"} <= set(names):
        raise _not_a_recording(path)
    known = {*STORED, "segment_first_row", "segment_base", "header", "changes"}
    unknown = sorted(name for name in names if name not in known and not _BASE.fullmatch(name))
    if unknown or len(set(names)) != len(names) or any(not info.filename.endswith(".npy") for info in listed):
        raise RecordingError(f"{path}: corrupt recording (its members are not a recording's: {', '.join(unknown) or 'one twice'})")
    total = sum(info.file_size for info in listed)
    if total > MAX_ARRAY_BYTES:
        raise RecordingError(
            f"{path}: corrupt recording (its arrays declare {total:,} bytes, more than the {MAX_ARRAY_BYTES:,} a recording may hold)"
        )
    return set(names)


def _read_json(archive: zipfile.ZipFile, name: str, limit: int):
    """The JSON text member ``name`` holds (bytes of at most ``limit``), parsed."""

    def check(found: Declared) -> None:
        if found.dtype != np.uint8 or len(found.shape) != 1:
            raise zipfile.BadZipFile(f"{name}: not a text")
        if found.nbytes > limit:
            raise OutOfBounds(f"its {name} is {found.nbytes:,} bytes, more than the {limit:,} it may be")

    return parse_json(read_member(archive, f"{name}.npy", check).tobytes(), MAX_JSON_DEPTH)


def _robots(path: str | Path, header: dict) -> int:
    """The number of robots the header's scenario has, which the per-robot arrays must have."""
    scenario = header.get("scenario")
    robots = scenario.get("robots") if isinstance(scenario, dict) else None
    if not isinstance(robots, list):
        raise RecordingError(f"{path}: the recording's header has no scenario with a list of robots")
    return len(robots)


def _check_declared(path: str | Path, found: dict[str, Declared], robots: int) -> None:
    """Refuse an array whose ``.npy`` header declares another dtype or shape than the recording's
    step count (the length of ``step``), the header's ``robots``, and the other arrays give it,
    or whose size in the zip's directory is not that; before any array's data is read."""

    def length(name: str) -> int:
        shape = found[name].shape
        return shape[0] if shape else -1

    n, obstacles, writes, segments = length("step"), length("obstacles"), length("q_segment"), length("segment_first_row")
    expected = {
        "step": (np.dtype(np.int32), (n,)),
        **{name: (np.dtype(WRITTEN.get(name, np.float32)), (n,)) for name in PER_STEP},
        **{name: (np.dtype(WRITTEN[name]), (writes,)) for name in Q_WRITES},
        "chosen": (np.dtype(np.int16), (n, robots)), "actions": (np.dtype(np.int16), (n, robots)), "box": (np.dtype(np.float32), (n, 3)),
        "robots": (np.dtype(np.float32), (n, robots, 3)), "forces": (np.dtype(np.float32), (n, robots, 2)),
        "obstacles": (np.dtype(np.float32), (obstacles, 7)), "obstacle_start": (np.dtype(np.int64), (n + 1,)),
        "segment_first_row": (np.dtype(np.int64), (segments,)), "segment_base": (np.dtype(np.int64), (segments,)),
    }  # fmt: skip
    for name in sorted(set(found) - set(expected)):  # the stored bases' tables
        k, i, part = _BASE.fullmatch(name).groups()
        states = f"base{k}_{i}_states"
        if states not in found or f"base{k}_{i}_values" not in found:
            raise RecordingError(f"{path}: corrupt recording (its base {k}'s table {i} lacks its states or its values)")
        # A block per state: the block's shape is the learner's, which app/recorded.py checks.
        rows = length(states)
        expected[name] = (np.dtype(np.int64), (rows,)) if part == "states" else (np.dtype(np.float64), (rows, *found[name].shape[1:]))
    for name, (dtype, shape) in expected.items():
        if (found[name].dtype, found[name].shape) != (dtype, shape):
            raise RecordingError(
                f"{path}: corrupt recording (its array {name} is {found[name].dtype} of shape {found[name].shape}, "
                f"where its {n:,} steps of {robots} robots need {dtype} of shape {shape})"
            )
    for member in found.values():
        member.check_size()


def _same_as(first: Declared):
    """A check that a member still declares what it did when it was first checked."""

    def check(found: Declared) -> None:
        if found != first:
            raise zipfile.BadZipFile(f"{first.name}: changed while it was read")

    return check


def _shown(value) -> str:
    """A header value in an error message: short, and a list or mapping only by its kind."""
    if isinstance(value, (list, dict)):
        return "a list" if isinstance(value, list) else "a mapping"
    return repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:37]}..."


def obstacles_at(arrays: dict[str, np.ndarray], row: int) -> tuple[Obstacle, ...]:
    """Every obstacle as step ``row`` of a loaded recording (``load_recording``'s arrays) ended."""
    start, end = arrays["obstacle_start"][row : row + 2]
    return tuple(
        Obstacle(int(oid), REMOVABLE if kind else FIXED, Shape.SQUARE if shape else Shape.CIRCLE, float(x), float(y), float(size), float(angle))
        for oid, kind, shape, x, y, angle, size in arrays["obstacles"][start:end]
    )


def within(values: np.ndarray, count: int) -> bool:
    """Is every one of ``values`` in [0, ``count``)?"""
    return bool(((values >= 0) & (values < count)).all())


class QHistory:
    """The Q tables of a recording as they were at any recorded step, rebuilt from the
    segments' starts and the writes; ``learner``: one of the recorded setup (the blocks'
    shapes and the entries that cannot be chosen), whose tables the writes and bases must fit
    (``problem``, which ``app/recorded.py`` asks)."""

    def __init__(self, arrays: dict[str, np.ndarray], learner):
        self.arrays = arrays
        self._learner_tables = learner.tables
        self.templates = [table.template for table in learner.tables]
        self.tables = len(self.templates)
        self.n_actions = learner.actions.size
        self.first_rows = arrays["segment_first_row"]
        self.bases = arrays["segment_base"]

    def problem(self, n: int, n_states: int) -> str | None:
        """What in the history of a recording of ``n`` rows does not fit the learner's tables
        or ``n_states`` states (None: nothing)."""
        a, templates = self.arrays, self.templates
        first_rows, bases = a["segment_first_row"], a["segment_base"]
        if len(first_rows) == 0 or first_rows[0] != 0 or first_rows[-1] > n or (np.diff(first_rows) < 0).any():
            return "segments that do not start at row 0 and follow one another"
        stored = sorted({int(name.split("_")[0][4:]) for name in a if name.startswith("base")})
        if stored != list(range(len(stored))) or bases[0] == CONTINUED or not ((bases >= CONTINUED) & (bases < len(stored))).all():
            return "a segment whose tables start from no stored base"
        for k in stored:
            for i, table in enumerate(self._learner_tables):
                states, values = a.get(f"base{k}_{i}_states"), a.get(f"base{k}_{i}_values")
                if states is None:
                    return f"its base {k} lacks table {i}"
                try:
                    table.check_arrays(states, values)
                except ValueError as err:
                    return f"its base {k}'s table {i}: {err}"
                if not within(states, n_states):
                    return f"its base {k}'s table {i} has a state outside the config's {n_states:,}"
            if f"base{k}_{len(templates)}_states" in a:
                return f"its base {k} has more tables than the learner's {len(templates)}"
        segment, table, entry = a["q_segment"], a["q_table"], a["q_entry"]
        if not (within(segment, len(first_rows)) and within(table, len(templates)) and within(a["q_state"], n_states)):
            return "a table write to a segment, table or state that is not there"
        sizes = np.array([t.size for t in templates])
        if not ((entry >= 0) & (entry < sizes[table])).all():
            return "a table write to an entry outside its table's block"
        # A write is made before its row's decision: the segment's last is made as the next begins.
        last_rows = np.append(first_rows[1:], n)
        if not ((a["q_row"] >= first_rows[segment]) & (a["q_row"] <= last_rows[segment])).all():
            return "a table write at a row outside its segment"
        return None

    def block(self, table: int, state: int, row: int) -> np.ndarray:
        """Table ``table``'s block of ``state`` as the decision of ``row`` saw it."""
        a = self.arrays
        segment = int(np.searchsorted(self.first_rows, row, side="right")) - 1
        first = segment
        while first > 0 and self.bases[first] == CONTINUED:
            first -= 1
        block = np.array(self.templates[table], dtype=float)
        base = int(self.bases[first]) if segment >= 0 else EMPTY
        if base >= 0:
            states = a[f"base{base}_{table}_states"]
            k = np.flatnonzero(states == state)
            if len(k):
                block = np.array(a[f"base{base}_{table}_values"][k[0]], dtype=float)
        mine = (a["q_table"] == table) & (a["q_state"] == state) & (a["q_row"] <= row) & (a["q_segment"] >= first) & (a["q_segment"] <= segment)
        entries, values = a["q_entry"][mine], a["q_value"][mine]
        if len(entries):
            latest, last = np.unique(entries[::-1], return_index=True)  # the last write to each entry counts
            block.flat[latest] = values[::-1][last]
        return block
