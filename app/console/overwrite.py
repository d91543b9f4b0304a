"""Saving over a file only when the operator asked twice.

The console's saves (**Save this floor as a scenario**, **Save the tables as they are**) write
into the knowledge folder, where a user's own files live too. A save whose file exists is
refused, saying so ("floor-3.yaml exists in the knowledge folder: press Save again within 10 s
to replace it"); the same browser pressing the same save of the same name again within
CONFIRM_S s replaces it. A press within DOUBLE_PRESS_S s of the first is the same press (a
double click), and confirms nothing: replacing takes a press after the notice could be read.

The lab refuses (``refuse_existing``, on the runner's thread, which writes the files); each
browser's panel knows its own presses (``SecondPress``, one per save button) and sends the
command with ``replace`` set on a second press.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

CONFIRM_S = 10.0  # s: how long after a press the same press replaces an existing file
DOUBLE_PRESS_S = 0.5  # s: presses closer than this are one press clicked twice


class FileExists(ValueError):
    """A save refused because its file exists and the operator did not confirm replacing it."""


def refuse_existing(paths: Sequence[Path]) -> None:
    """``FileExists`` naming those of ``paths`` that exist already, if any does."""
    existing = [path.name for path in paths if path.exists()]
    if existing:
        names, them = (existing[0], "it") if len(existing) == 1 else (" and ".join(existing), "them")
        exist = "exists" if len(existing) == 1 else "exist"
        raise FileExists(f"{names} {exist} in the knowledge folder: press Save again within {CONFIRM_S:g} s to replace {them}")


class SecondPress:
    """One save button of one browser: ``replaces(name)`` is True for a press of ``name`` that
    follows a press of the same name by DOUBLE_PRESS_S to CONFIRM_S seconds."""

    def __init__(self, clock=time.monotonic):
        self._clock = clock
        self._first: tuple[str, float] | None = None  # the name pressed first, and when

    def replaces(self, name: str) -> bool:
        now = self._clock()
        if self._first is not None and self._first[0] == name:
            elapsed = now - self._first[1]
            if elapsed < DOUBLE_PRESS_S:
                return False  # the first press clicked twice: its window goes on
            if elapsed <= CONFIRM_S:
                self._first = None
                return True
        self._first = (name, now)
        return False
