"""A recording loaded to be played back (`pushlab replay`, in the console or as a film): its
arrays, checked against the config and scenario it was made under, which are rebuilt from
its header through their own schemas, and the rounds it holds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import AppConfig
from ..core.schema import ConfigError, build
from ..robots.recording import RecordingError, load_recording
from ..robots.scenario import Scenario


class RecordedRun:
    """The recording at ``path``; a file that is not one, is damaged, or does not fit the setup
    its header describes is a one-line ``RecordingError``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.header, self.arrays, self.changes = load_recording(path)
        what_ran = self.header.get("what_ran")
        self.what_ran = what_ran if isinstance(what_ran, dict) else {}
        self.config = self._rebuilt(AppConfig, "config")
        self.scenario = self._rebuilt(Scenario, "scenario")
        self.rows = len(self.arrays["step"])
        self._check()
        self._index_rounds()

    def _rebuilt(self, cls: type, key: str):
        if key not in self.header:
            raise RecordingError(f"{self.path}: the recording's header has no {key}")
        try:
            return build(cls, self.header[key])
        except ConfigError as err:
            raise err.in_file(f"{self.path} (its {key})") from None

    def _check(self) -> None:
        a, n, robots = self.arrays, self.rows, len(self.scenario.robots)
        if n == 0:
            raise RecordingError(f"{self.path}: the recording holds no steps")
        shapes = {"box": (n, 3), "robots": (n, robots, 3), "forces": (n, robots, 2), "chosen": (n, robots), "actions": (n, robots)}
        if any(a[name].shape != shape for name, shape in shapes.items()) or a["obstacles"].ndim != 2 or a["obstacles"].shape[1] != 7:
            raise RecordingError(f"{self.path}: corrupt recording (its arrays do not fit its scenario of {robots} robots)")
        if not all(np.isfinite(a[name]).all() for name in ("box", "robots", "forces", "obstacles")):
            raise RecordingError(f"{self.path}: corrupt recording (a pose or push that is not a finite number)")
        if (a["mechanism"] > 1).any() or ((a["state"] < 0) | (a["state"] >= self.config.state.n_states)).any():
            raise RecordingError(f"{self.path}: corrupt recording (a mechanism other than 0 RL, 1 GA, or a state outside the config's)")

    def _index_rounds(self) -> None:
        """The recorded rounds: runs of rows of one round (a round restarted counts again)."""
        a = self.arrays
        starts = set(np.flatnonzero(np.diff(a["round"]) != 0) + 1) | set(a["segment_first_row"].tolist()) | {0}
        self.round_first = np.array(sorted(r for r in starts if r < self.rows), dtype=np.int64)
        self.round_last = np.append(self.round_first[1:] - 1, self.rows - 1)

    def round_of(self, row: int) -> int:
        """The index of the recorded round ``row`` is in."""
        return int(np.searchsorted(self.round_first, row, side="right")) - 1

    def rounds_in_words(self) -> str:
        """How many rounds it holds, as a sentence says it: "1 round", "12 rounds"."""
        n = len(self.round_first)
        return f"{n} round{'' if n == 1 else 's'}"

    def where(self, row: int) -> str:
        """Row ``row`` as an audience counts it: its round, and its step in that round from 0."""
        return f"round {self.arrays['round'][row]} step {self.arrays['step'][row]}"
