"""A recording loaded to be played back (`pushlab replay`, in the console or as a film): its
arrays, checked against the config and scenario it was made under, which are rebuilt from
its header through their own schemas, and the rounds it holds.

The console and the films check a recording here, once and alike: ``robots/recording.py``
reads its arrays within bounds, of the dtypes and shapes they must have; here every number
must mean something in the recorded setup (a state, an action, a table's entry, a segment's
row in range; poses, sizes and rewards finite; steps and rounds in order), so that whatever a
replay draws from them, at any row, it can."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import AppConfig
from ..core.qlearning import ALGORITHMS
from ..core.schema import ConfigError, build
from ..robots.lab import Lab
from ..robots.recording import QHistory, RecordingError, load_recording, within
from ..robots.scenario import Scenario


class RecordedRun:
    """The recording at ``path``; a file that is not one, is damaged, or does not fit the setup
    its header describes is a one-line ``RecordingError``. ``lab``: one of the recorded setup,
    built from its config and scenario and never stepped; ``learner``: its learner, whose
    tables the recorded ones are; ``q``: the recorded tables' history."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.header, self.arrays, self.changes = load_recording(path)
        what_ran = self.header.get("what_ran")
        self.what_ran = what_ran if isinstance(what_ran, dict) else {}
        self.config = self._rebuilt(AppConfig, "config")
        self.scenario = self._rebuilt(Scenario, "scenario")
        self.algorithm = self.what_ran.get("algorithm", self.config.learning.algorithm)
        if self.algorithm not in ALGORITHMS:
            raise RecordingError(f"{path}: its header names no known algorithm ({str(self.algorithm)[:40]!r})")
        self.lab = Lab(self.config, self.scenario, np.random.SeedSequence(0), algorithm=self.algorithm)
        self.learner = self.lab.learner
        self.q = QHistory(self.arrays, self.learner)
        self.rows = len(self.arrays["step"])
        if self.rows == 0:
            raise RecordingError(f"{self.path}: the recording holds no steps")
        self._index_rounds()
        problem = self._problem()
        if problem is not None:
            raise RecordingError(f"{self.path}: corrupt recording ({problem})")

    def _rebuilt(self, cls: type, key: str):
        if key not in self.header:
            raise RecordingError(f"{self.path}: the recording's header has no {key}")
        try:
            return build(cls, self.header[key])
        except ConfigError as err:
            raise err.in_file(f"{self.path} (its {key})") from None

    def _problem(self) -> str | None:
        """What in the arrays does not fit the recorded setup or the other arrays (None: nothing).
        The checks go in an order where each may index by what those before it passed."""
        a, n = self.arrays, self.rows
        n_states, n_actions = self.config.state.n_states, self.q.n_actions
        if not all(np.isfinite(a[name]).all() for name in ("box", "robots", "forces", "obstacles", "reward", "tau", "q_value")):
            return "a pose, push, obstacle, reward, temperature or table value that is not a finite number"
        if not (within(a["mechanism"], 2) and within(a["removable"], 2)):
            return "a mechanism other than 0 RL, 1 GA, or a removable flag other than 0 or 1"
        if not within(a["state"], n_states):
            return f"a state outside the config's {n_states:,}"
        if not (within(a["chosen"], n_actions) and within(a["actions"], n_actions)):
            return f"an action outside the {n_actions} its robots have (0 to {n_actions - 1})"
        if (a["round"] < 0).any() or (np.diff(a["round"]) < 0).any():
            return "rounds that are negative or go backwards"
        later = np.ones(n, dtype=bool)
        later[self.round_first] = False  # a recorded round's first step may be any
        if (a["step"] < 0).any() or (np.diff(a["step"]) <= 0)[later[1:]].any():
            return "steps that are negative or do not go forwards within their round"
        obstacles, start = a["obstacles"], a["obstacle_start"]
        if start[0] != 0 or start[-1] != len(obstacles) or (np.diff(start) < 0).any():
            return "obstacle rows that do not follow one another"
        ids, kinds, shapes, sizes = obstacles[:, 0], obstacles[:, 1], obstacles[:, 2], obstacles[:, 6]
        if not (within(ids, 2**24) and (ids == np.round(ids)).all() and within(kinds, 2) and within(shapes, 2)) or (sizes <= 0).any():
            return "an obstacle whose id, kind (0 fixed, 1 removable), shape (0 circle, 1 square) or size (above 0) is not one"
        return self.q.problem(n, n_states)

    def _index_rounds(self) -> None:
        """The recorded rounds: runs of rows of one round (a round restarted counts again)."""
        a = self.arrays
        starts = set(np.flatnonzero(np.diff(a["round"]) != 0) + 1) | set(a["segment_first_row"].tolist()) | {0}
        self.round_first = np.array(sorted(r for r in starts if 0 <= r < self.rows), dtype=np.int64)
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
