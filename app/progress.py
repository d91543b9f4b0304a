"""A progress line for long commands: rounds done, decision steps per second, ETA.

On a terminal the line is redrawn in place; into a file or a pipe a new line is written
at most every few seconds, so logs stay readable.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def duration(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}" if hours else f"{rest // 60}:{rest % 60:02d}"


class Progress:
    """``update(rounds_done, steps_done)`` as work finishes; ``close()`` at the end."""

    WIDTH = 24

    def __init__(self, label: str, total_rounds: int, stream: TextIO | None = None, every: float = 5.0):
        self.label = label
        self.total = total_rounds
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.live = self.stream.isatty()
        self.started = time.perf_counter()
        self._last_print = -float("inf")
        self._line = ""
        self.update(0, 0)  # at once: the first round may take a while

    def line(self, rounds: int, steps: int) -> str:
        elapsed = time.perf_counter() - self.started
        done = rounds / self.total if self.total else 1.0
        filled = int(self.WIDTH * done)
        eta = elapsed / rounds * (self.total - rounds) if rounds else float("nan")
        eta_text = duration(eta) if rounds else "?"
        rate = steps / elapsed if elapsed > 0 else 0.0
        return (
            f"{self.label} [{'#' * filled}{'.' * (self.WIDTH - filled)}] {rounds}/{self.total} rounds, "
            f"{rate:,.0f} steps/s, {duration(elapsed)} elapsed, ETA {eta_text}"
        )

    def update(self, rounds: int, steps: int) -> None:
        now = time.perf_counter()
        final = rounds >= self.total
        if not self.live and not final and now - self._last_print < self.every:
            return
        self._last_print = now
        self._line = self.line(rounds, steps)
        if self.live:
            self.stream.write("\r" + self._line + "\x1b[K")
        else:
            self.stream.write(self._line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.live and self._line:
            self.stream.write("\n")
            self.stream.flush()
