"""The progress bar: what it says, redrawn on a terminal, and how often it writes into a file."""

from __future__ import annotations

import io
import re

from pushlab.app.progress import Progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_line_gives_rounds_rate_and_eta():
    progress = Progress("train", 10, stream=io.StringIO())
    progress.started -= 20.0  # as if 20 s had passed
    line = progress.line(4, 8000)
    assert line.startswith("train [#########...............] 4/10 rounds, ")
    rate = float(re.search(r"([\d,]+) steps/s", line).group(1).replace(",", ""))
    assert 390 <= rate <= 400  # 8000 steps in a little over 20 s
    assert "00:20 elapsed" in line and "ETA 00:30" in line  # 6 rounds to go at 5 s a round


def test_into_a_file_it_writes_the_start_then_at_most_every_few_seconds_and_the_end():
    stream = io.StringIO()
    progress = Progress("run", 3, stream=stream, every=3600)
    progress.update(1, 10)
    progress.update(2, 20)  # within the interval: not written
    progress.update(3, 30)  # the last one always is
    lines = stream.getvalue().splitlines()
    assert [re.search(r"(\d+)/3 rounds", line).group(1) for line in lines] == ["0", "3"]


def test_on_a_terminal_it_redraws_one_line():
    stream = Terminal()
    progress = Progress("run", 2, stream=stream)
    progress.update(1, 10)
    progress.update(2, 20)
    progress.close()
    text = stream.getvalue()
    assert text.count("\r") >= 3 and text.endswith("\n") and text.count("\n") == 1
    assert "2/2 rounds" in text.rsplit("\r", 1)[1]
