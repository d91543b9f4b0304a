"""The console session's record: ``--knowledge-dir/sessions/<start time>/`` with
``rounds.csv`` (each finished round, as **Rounds (CSV)** exports it) and ``injections.csv``
(every injection: the operator's drops, removals and moves, accepted or refused, and the
random blocks), appended row by row as things happen, so that a session that ends abruptly
keeps its record. The folder is made at the first row (``-2``, ``-3``, ... when another
session that started in the same second has one); a knowledge folder that cannot take it
costs a warning, not the session."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from pushlab.core.files import append_csv_row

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
