"""The progress bar of long commands (run, train, experiment): rounds done, decision steps per
second, elapsed time and ETA, drawn by tqdm.

On a terminal the bar is redrawn in place after every round; into a file or a pipe it is a
plain line, written at the start, at most every few seconds and at the end, so logs stay
readable.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm

BAR = "{desc} [{bar:24}] {n}/{total} rounds{postfix} steps/s, {elapsed} elapsed, ETA {remaining}"


class Progress:
    """``update(rounds_done, steps_done)`` as work finishes; ``close()`` at the end."""

    def __init__(self, label: str, total_rounds: int, stream: TextIO | None = None, every: float = 5.0):
        self.label = label
        self.total = total_rounds
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.started = time.perf_counter()
        self._last_line = -float("inf")
        self.bar = None
        if self.stream.isatty():
            self.bar = tqdm(total=total_rounds, desc=label, file=self.stream, bar_format=BAR, ascii=".#", mininterval=0, postfix="0")
        else:
            self.update(0, 0)  # at once: the first round may take a while

    def line(self, rounds: int, steps: int) -> str:
        elapsed = time.perf_counter() - self.started
        return tqdm.format_meter(rounds, self.total, elapsed, prefix=self.label, bar_format=BAR, ascii=".#", postfix=_rate(steps, elapsed))

    def update(self, rounds: int, steps: int) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(_rate(steps, time.perf_counter() - self.started), refresh=False)
            self.bar.update(rounds - self.bar.n)
            return
        now = time.perf_counter()
        if rounds < self.total and now - self._last_line < self.every:
            return
        self._last_line = now
        self.stream.write(self.line(rounds, steps) + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _rate(steps: int, elapsed: float) -> str:
    return f"{steps / elapsed if elapsed > 0 else 0.0:,.0f}"
