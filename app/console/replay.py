"""`pushlab replay FILE`: a recording played back in the console, read-only.

A ``ReplayRunner`` stands where the live console's ``LabRunner`` stands: it publishes
``Snapshot``s, here built from the recording's rows instead of a running lab (a ``LabReading``
per row, through the live console's ``build_snapshot``), so the scene and the learning views
are the live console's. The Q tables are rebuilt as each decision
saw them (``QHistory``); the GA's populations and the agents' messages are not recorded.

One cursor, a row of the recording, is shared by every browser: an operator plays, pauses,
steps, sets the speed or moves the slider, and everyone watching sees that step.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from pathlib import Path

import numpy as np

from . import commands as cmd
from .live import TRAIL_POINTS
from .owner import OwnerThread, Reply
from .replay_panel import ReplayPanel
from .rounds import RoundsSoFar
from .snapshot import RunStatus, Snapshot
from .snapshot_builder import History, build_snapshot
from ..recorded import RecordedRun
from ...core.arbitration import GA, RL
from ...core.state import StateEncoder
from ...robots.recording import EMPTY, obstacles_at
from ...robots.lab import LabReading, RobotReading

SNAPSHOT_INTERVAL = 1 / 30  # s
REPLAY = "replay"


class Recording(RecordedRun):
    """A recording as the console replays it, with what its snapshots are drawn from besides
    the arrays: the setup it was made in (the recorded lab's reading gives what does not
    change) and the Q tables' history."""

    def __init__(self, path: str | Path):
        super().__init__(path)
        seed = self.what_ran.get("seed")
        self.seed = seed if isinstance(seed, int) else 0
        self.setup = self.lab.reading()
        rewards = np.concatenate(([0.0], np.cumsum(self.arrays["reward"], dtype=float)))
        self.round_reward = rewards[self.round_last + 1] - rewards[self.round_first]
        segment = np.searchsorted(self.arrays["segment_first_row"], self.round_first, side="right") - 1
        self.round_untrained = self.arrays["segment_base"][segment] == EMPTY
        self._index_states()

    def _index_states(self) -> None:
        """Where each state was first seen, for the map of visited states."""
        encoder = StateEncoder(self.config.state)
        states, first = np.unique(self.arrays["state"], return_index=True)
        self.first_seen = first
        cells = [encoder.cell(state) for state in states.tolist()]
        self.first_cell = np.array([(c.theta_bin, c.occupied) for c in cells], dtype=int).reshape(-1, 2)

    def reading(self, row: int) -> LabReading:
        """The lab as step ``row`` ended: the world then, and the tables as its decision saw them."""
        a, setup = self.arrays, self.setup
        state, tau = int(a["state"][row]), float(a["tau"][row])
        first = int(self.round_first[self.round_of(row)])
        robots = tuple(
            RobotReading(r.name, r.kind, (float(x), float(y), float(h)), r.base, (float(fx), float(fy)), None)
            for r, (x, y, h), (fx, fy) in zip(setup.robots, a["robots"][row], a["forces"][row])
        )  # fmt: skip
        mechanisms = a["mechanism"][: row + 1]
        chosen = tuple(int(c) for c in a["chosen"][row])
        return dataclasses.replace(
            setup, round=int(a["round"][row]), step=int(a["step"][row]), box=tuple(float(v) for v in a["box"][row]), robots=robots,
            obstacles=obstacles_at(a, row), tuning=dataclasses.replace(setup.tuning, tau=tau), last_reward=float(a["reward"][row]),
            round_reward=float(a["reward"][first : row + 1].sum()), state=state, mechanism=GA if a["mechanism"][row] else RL,
            joint=chosen, q=self.learner.q_blocks([self.q.block(i, state, row) for i in range(self.q.tables)], chosen),
            sweep_ok=self.learner.sweep_ok(bool(a["removable"][row])), counts={RL: int((mechanisms == 0).sum()), GA: int(mechanisms.sum())},
        )  # fmt: skip

    def snapshot(self, row: int, version: int, *, playing: bool, speed: float, pace: float) -> Snapshot:
        """What the console shows at ``row``: the world as that step ended, the tables as its
        decision saw them; ``pace``: the steps a second the replay keeps up."""
        a, cfg = self.arrays, self.config
        k = self.round_of(row)
        first = int(self.round_first[k])
        visited = np.zeros((cfg.state.n_theta, cfg.state.n_sectors + 1), dtype=int)
        seen = self.first_cell[self.first_seen <= row]
        np.add.at(visited, (seen[:, 0], seen[:, 1]), 1)
        finished = slice(0, k)
        run = RunStatus(self.scenario.name, self.algorithm, REPLAY, self.seed, playing, speed, pace, False)
        steps = self.round_last[finished] - self.round_first[finished] + 1
        history = History(RoundsSoFar.of(steps.tolist(), self.round_reward[finished].tolist(), self.round_untrained[finished].tolist()), visited)
        return build_snapshot(
            version, self.reading(row), cfg, run, history,
            trail=np.asarray(a["box"][max(first, row + 1 - TRAIL_POINTS) : row + 1, :2], dtype=float),
            replay=f"{self.path.name} (step {row:,} of 0-{self.rows - 1:,}, over its {self.rounds_in_words()})", replay_row=row,
        )  # fmt: skip


class ReplayRunner(OwnerThread):
    """Plays a recording: ``submit`` the playback commands, read ``snapshot()``."""

    thread_name = "pushlab-replay"
    busy = "the replay is busy; try again"
    commands = cmd.CommandTable()

    def __init__(self, recording: Recording):
        super().__init__()
        self.recording = recording
        self.row = 0
        self._position = 0.0  # where playing has got to, between rows
        self.playing = False
        self.steps_per_s: float = 10.0
        self._version = 0
        self._shown: tuple | None = None
        self._played: deque[tuple[float, int]] = deque(maxlen=60)  # (time, row) while playing: the pace kept
        self._publish()

    def _loop(self) -> None:
        last = time.perf_counter()
        while not self._stop.is_set():
            self._apply_commands()
            now = time.perf_counter()
            if self.playing:
                self._position += (now - last) * self.steps_per_s
                self.row = min(int(self._position), self.recording.rows - 1)
                self._played.append((now, self.row))
                if self.row == self.recording.rows - 1:
                    self.playing = False  # the end: paused on the last step
            last = now
            self._publish()
            self._stop.wait(SNAPSHOT_INTERVAL)

    def apply(self, c: cmd.Command) -> Reply | None:
        """Carry out a playback command now, by its handler; anything else is refused: a replay is read-only."""
        reply = None
        handler = self.commands.find(c)
        if handler is None:
            reply = Reply(c.client, False, "this is a replay: it shows the recording as it was and changes nothing")
            self.replies.append(reply)
        else:
            handler(self, c)
        self._position = float(self.row)
        self._publish()
        return reply

    @commands.handles(cmd.Run)
    def _run(self, c: cmd.Run) -> None:
        if self.row == self.recording.rows - 1:
            self.row = 0  # played to the end: play again
        self.playing = True
        self._played.clear()

    @commands.handles(cmd.Pause)
    def _pause(self, c: cmd.Pause) -> None:
        self.playing = False

    @commands.handles(cmd.SingleStep)
    def _single_step(self, c: cmd.SingleStep) -> None:
        self.playing = False
        self.row = min(self.row + 1, self.recording.rows - 1)

    @commands.handles(cmd.StepBack)
    def _step_back(self, c: cmd.StepBack) -> None:
        self.playing = False
        self.row = max(self.row - 1, 0)

    @commands.handles(cmd.SetSpeed)
    def _set_speed(self, c: cmd.SetSpeed) -> None:
        self.steps_per_s = c.steps_per_s if c.steps_per_s is not None else cmd.MAX_STEPS_PER_S

    @commands.handles(cmd.Seek)
    def _seek(self, c: cmd.Seek) -> None:
        self.row = min(c.row, self.recording.rows - 1)

    @commands.handles(cmd.SeekRound)
    def _seek_round(self, c: cmd.SeekRound) -> None:
        self.row = int(self.recording.round_first[min(c.round, len(self.recording.round_first) - 1)])

    def _publish(self) -> None:
        shown = (self.row, self.playing, self.steps_per_s)
        if shown == self._shown:
            return
        pace = 0.0
        if self.playing and len(self._played) > 1:
            (t0, r0), (t1, r1) = self._played[0], self._played[-1]
            pace = (r1 - r0) / (t1 - t0) if t1 > t0 else 0.0
        self._version += 1
        self._show(self.recording.snapshot(self.row, self._version, playing=self.playing, speed=self.steps_per_s, pace=pace))
        self._shown = shown


def replay_panel(console, client, address: str | None):
    """A browser's panel in a replay (``Console``'s ``make_panel``)."""
    runner: ReplayRunner = console.runner
    recording = runner.recording
    return ReplayPanel(
        client, submit=runner.submit, access=console.access, snapshot=runner.snapshot(), rows=recording.rows,
        rounds=recording.round_of, round_count=len(recording.round_first), address=address,
    )  # fmt: skip
