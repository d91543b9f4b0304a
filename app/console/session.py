"""The console session's record: ``--knowledge-dir/sessions/<start time>/`` with
``rounds.csv`` (each finished round, as **Rounds (CSV)** exports it) and ``injections.csv``
(every injection: the operator's drops, removals and moves, accepted or refused, and the
random blocks), appended row by row as things happen, so that a session that ends abruptly
keeps its record, and the recordings the operator makes with **Record**
(``recording-1.npz``, ...). The folder is made at the first row (``-2``, ``-3``, ... when
another session that started in the same second has one); a knowledge folder that cannot
take the rows costs a warning, not the session, and one that cannot take a recording does
not lose it (``RecordingSaver``)."""

from __future__ import annotations

import logging
import tempfile
import time
from collections import deque
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path

from ...core.files import Content, FileError, append_csv_row, write_atomically
from ...robots.injection import InjectionLog
from ...robots.recording import Recorder

MAX_RECORDED_STEPS = 100_000  # a recording stops (and is saved) here: about 10 MB, and its memory bounded
MAX_UNSAVED = 3  # recordings kept in memory while no folder takes them; the oldest goes beyond

log = logging.getLogger("pushlab.console")


def start_time() -> str:
    """Now, as a session folder is named: ``2026-12-17T18-05-03``."""
    return time.strftime("%Y-%m-%dT%H-%M-%S")


class SessionRecord:
    def __init__(self, knowledge_dir: Path, folder: Path | None = None):
        """``folder``: where to record, instead of a new ``sessions/<start time>``."""
        self.knowledge_dir = knowledge_dir
        self.started = start_time()
        self.folder = folder
        self._made = False
        self.broken = False  # could not be written: the record stopped

    def append(self, name: str, columns: tuple[str, ...], row) -> None:
        if self.broken:
            return
        try:
            if not self._made:
                self._make()
            append_csv_row(self.folder / name, columns, row)
        except OSError as err:
            self.broken = True
            log.warning("console: %s: cannot be written (%s); the session's record stops here", self.folder or self.knowledge_dir, err.strerror)

    def new_file(self, stem: str, suffix: str) -> Path:
        """A path for a new file in the session's folder: ``<stem>-1<suffix>``, ``-2``, ..."""
        if not self._made:
            self._make()
        k = 1
        while (self.folder / f"{stem}-{k}{suffix}").exists():
            k += 1
        return self.folder / f"{stem}-{k}{suffix}"

    def _make(self) -> None:
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
        else:
            for k in range(1, 1000):
                folder = self.knowledge_dir / "sessions" / (self.started if k == 1 else f"{self.started}-{k}")
                try:
                    folder.mkdir(parents=True)
                except FileExistsError:
                    continue
                self.folder = folder
                break
            else:
                raise FileExistsError(17, "too many sessions started this second")
        self._made = True


class SessionRecording:
    """A recording the operator started: the steps of the lab running then, from its next
    step on, and of every lab after it (rounds that end, restart or load a knowledge base),
    until it is saved. ``changes_from``: where its injections start in the session's log."""

    def __init__(self, lab, round_index: int, header: dict, changes_from: int):
        self.recorder = Recorder()
        self.header = header
        self.changes_from = changes_from
        self.lab, self.round = None, round_index
        self.lab_replaced(lab, round_index)

    @property
    def steps(self) -> int:
        return self.recorder.steps

    def lab_replaced(self, lab, round_index: int) -> None:
        """``lab`` runs now: the one before has made all its steps."""
        if self.lab is not None:
            self._finish_lab()
        self.recorder.attach(lab)
        lab.recorder = self.recorder
        self.lab, self.round = lab, round_index

    def _finish_lab(self) -> None:
        self.recorder.round_finished(self.round, self.lab.records)
        self.lab.recorder = None

    def content(self, injections: InjectionLog) -> Content:
        """The recording as it ends now, for ``write_atomically``; the lab goes on unrecorded."""
        self._finish_lab()
        self.recorder.detach()
        changes = InjectionLog()
        changes.rows = injections.rows[self.changes_from :]
        return self.recorder.content(self.header, changes)


@dataclass(frozen=True)
class EndedRecording:
    """A recording stopped and not yet written: what writes it, and its steps."""

    content: Content
    steps: int


def _temporary_folder() -> Path:
    return Path(tempfile.mkdtemp(prefix="pushlab-recording-"))


class RecordingSaver:
    """Writes the recordings that end: into the session's folder (``recording-1.npz``, ...);
    when that folder cannot take one (disk full, folder removed, read-only), into a new
    temporary folder (``tempfile``, e.g. ``/tmp/pushlab-recording-k2j4/recording.npz``); when
    that fails too, keeps it in memory (at most MAX_UNSAVED) and tries again with the next
    recording saved, or when the console stops. Each ``save`` says what became of it."""

    def __init__(self, record: SessionRecord, temporary_folder: Callable[[], Path] = _temporary_folder):
        self.record = record
        self._temporary_folder = temporary_folder
        self.unsaved: deque[EndedRecording] = deque()  # oldest first
        self.last: str | None = None  # where the last one went, and its steps (the line under the button)

    def save(self, ended: EndedRecording, *, stopping: bool = False) -> str:
        """Write ``ended`` (after those kept in memory); what to tell the operator.
        ``stopping``: as for ``retry``."""
        self.unsaved.append(ended)
        dropped = ""
        if len(self.unsaved) > MAX_UNSAVED:
            lost = self.unsaved.popleft()
            dropped = f"; the oldest recording kept in memory ({lost.steps:,} steps) is lost: at most {MAX_UNSAVED} are kept"
        return self.retry(stopping=stopping) + dropped

    def retry(self, *, stopping: bool) -> str:
        """Write the recordings kept in memory, oldest first, until one cannot be written;
        ``stopping``: the console stops, and what is not written now is lost."""
        told = []
        while self.unsaved:
            ended = self.unsaved[0]
            try:
                told.append(self._write(ended))
            except (OSError, FileError) as err:
                then = "it is lost" if stopping else "it is kept in memory and saved with the next recording, or when the console stops"
                told.append(f"a recording of {ended.steps:,} steps could not be saved in {self._folder()} nor in a temporary folder ({_reason(err)}): {then}")
                if stopping:
                    self.unsaved.clear()
                else:
                    self.last = f"not saved yet, kept in memory ({ended.steps:,} steps)"
                break
            self.unsaved.popleft()
        return "; ".join(told)

    def _write(self, ended: EndedRecording) -> str:
        """``ended`` into the session's folder, or else into a temporary one; what to tell of it."""
        try:
            path = self.record.new_file("recording", ".npz")
            write_atomically({path: ended.content})
        except (OSError, FileError) as err:
            why = f"the recording could not be saved in {self._folder()} ({_reason(err)}); saved instead in a temporary folder: "
            folder = self._temporary_folder()
            path = folder / "recording.npz"
            try:
                write_atomically({path: ended.content})
            except (OSError, FileError):
                with suppress(OSError):
                    folder.rmdir()  # no empty folder left for each try
                raise
        else:
            why = ""
        self.last = f"{path} ({ended.steps:,} steps)"
        return f"{why}recording saved: {self.last}; pushlab replay {path} shows it"

    def _folder(self) -> Path:
        return self.record.folder or self.record.knowledge_dir / "sessions"


def _reason(err: OSError | FileError) -> str:
    """Why a write failed, in a few words (``FileError`` names the path already)."""
    if isinstance(err, FileError):
        return err.reason
    return err.strerror or str(err)
