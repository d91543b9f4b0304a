"""The console on a lab that something else steps: an environment's agents (``pushlab.env`` with
``render_mode="human"`` and ``human_port``).

A ``WatchedRunner`` stands where the live console's ``LabRunner`` stands, but owns no lab: the
environment's thread hands it each world step (``show``), and it publishes the snapshot of it
(the live console's ``build_snapshot``), so the scene and the learning views are the live
console's. Nothing can be changed from a browser: the agents choose, the console shows.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from . import commands as cmd
from .live import TRAIL_POINTS
from .owner import OwnerThread, Reply
from .panel import BELOW_VIEWS, BrowserPanel
from .rounds import RoundLog
from .server import Console
from .snapshot import RunStatus, Snapshot
from .snapshot_builder import History, build_snapshot
from ...core.state import StateEncoder
from ...robots.lab import Lab, LabReading

DRIVEN = "an environment's agents drive this lab: the console shows each step and changes nothing"


class WatchedRunner(OwnerThread):
    """Publishes the snapshots of the lab ``show`` is handed; refuses every command."""

    thread_name = "pushlab-watched"

    def __init__(self, lab: Lab, scenario: str):
        super().__init__()
        self.config = lab.config
        self.scenario = scenario
        self.rounds = RoundLog()
        self.encoder = StateEncoder(self.config.state)
        self._visited: set[int] = set()
        self._grid = np.zeros((self.config.state.n_theta, self.config.state.n_sectors + 1), dtype=int)
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._version = 0
        self._last: LabReading | None = None
        self._shown_at: deque[float] = deque(maxlen=30)  # when the last steps came: the pace the status line tells
        self.show(lab)

    def show(self, lab: Lab) -> None:
        """The lab as a world step (or a new round) left it; called by the environment's thread."""
        reading = lab.reading()
        last = self._last
        if last is not None and reading.round != last.round:  # the environment moved on to its next round
            self.rounds.add(last.step, last.round_reward, False)
            self._trail.clear()
        self._last = reading
        self._trail.append(reading.box[:2])
        if reading.state not in self._visited:
            self._visited.add(reading.state)
            cell = self.encoder.cell(reading.state)
            self._grid[cell.theta_bin, cell.occupied] += 1
        self._version += 1
        self._shown_at.append(time.perf_counter())
        times = self._shown_at
        pace = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 0.0
        run = RunStatus(self.scenario, "the environment's agents", "environment", 0, True, None, pace, False)
        history = History(self.rounds.so_far, self._grid.copy())
        self._show(build_snapshot(self._version, reading, self.config, run, history, trail=np.array(self._trail, dtype=float).reshape(-1, 2)))

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._apply_commands(0.05)

    def apply(self, c: cmd.Command) -> Reply:
        reply = Reply(c.client, False, DRIVEN)
        self.replies.append(reply)
        return reply


class WatchedPanel(BrowserPanel):
    """A browser's panel: the views, and a word on who drives."""

    def __init__(self, client, *, submit, access, snapshot: Snapshot, address: str | None = None):
        super().__init__(client, submit=submit, access=access, address=address)
        self._snapshot = snapshot
        with client.gui.add_folder("Environment", order=BELOW_VIEWS):
            client.gui.add_markdown(
                "A PettingZoo or Gymnasium environment (`pushlab.env`) runs this lab: its agents choose the robots' actions, "
                "and the floor and the views show every world step. Nothing can be changed here."
            )
        self.add_export()

    def click(self, snapshot: Snapshot, x: float, y: float, shift: bool) -> None:
        self._refuse("Environment", "An environment's agents drive this lab: obstacles cannot be dropped or removed here.")

    def sync(self, snap: Snapshot) -> None:
        self._snapshot = snap


def watched_panel(console: Console, client, address: str | None) -> WatchedPanel:
    """A browser's panel on a watched lab (``Console``'s ``make_panel``)."""
    runner = console.runner
    return WatchedPanel(client, submit=runner.submit, access=console.access, snapshot=runner.snapshot(), address=address)


class WatchedConsole:
    """The console on 127.0.0.1:``port`` showing ``lab`` and every lab ``show`` is handed after it."""

    def __init__(self, lab: Lab, scenario: str, port: int):
        self.runner = WatchedRunner(lab, scenario)
        self.console = Console(self.runner, host="127.0.0.1", port=port, make_panel=watched_panel)
        self.console.start()

    @property
    def url(self) -> str:
        return self.console.url

    def show(self, lab: Lab) -> None:
        self.runner.show(lab)

    def close(self) -> None:
        self.console.stop()
