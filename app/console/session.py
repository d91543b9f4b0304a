"""The console session's record: ``--knowledge-dir/sessions/<start time>/`` with
``rounds.csv`` (each finished round, as **Rounds (CSV)** exports it) and ``injections.csv``
(every injection: the operator's drops, removals and moves, accepted or refused, and the
random blocks), appended row by row as things happen, so that a session that ends abruptly
keeps its record, and the recordings the operator makes with **Record**
(``recording-1.npz``, ...). The folder is made at the first row (``-2``, ``-3``, ... when
another session that started in the same second has one); a knowledge folder that cannot
take the rows costs a warning, not the session."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from ...core.files import Content, append_csv_row
from ...robots.injection import InjectionLog
from ...robots.recording import Recorder

MAX_RECORDED_STEPS = 100_000  # a recording stops (and is saved) here: about 10 MB, and its memory bounded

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
