"""The thread that owns what a console shows: a running lab (``runner.LabRunner``) or a
recording played back (``replay.ReplayRunner``).

Browser callbacks never touch what it owns: they queue commands (``submit``), which the
thread carries out between its own work (``apply``), and they read the snapshots it
publishes (``snapshot``). Replies to the operator who asked go out through ``replies``.
"""

from __future__ import annotations

import queue
import threading
from collections import deque
from dataclasses import dataclass

from . import commands as cmd
from .snapshot import Snapshot


@dataclass(frozen=True)
class Reply:
    client: int | None  # None: the lab's own news, for every browser
    ok: bool
    text: str


class OwnerThread:
    """``start`` runs ``_loop`` in a thread of its own; ``submit`` commands, read ``snapshot()``."""

    thread_name = "pushlab-console"
    busy = "the lab is busy; try again"
    robots = None  # robots over the network it drives (``NetworkRobots``): the console shows their links and an E-STOP

    def __init__(self):
        self.replies: deque[Reply] = deque(maxlen=100)
        self._commands: queue.Queue[cmd.Command] = queue.Queue(maxsize=1000)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._snapshots: tuple[Snapshot, ...] = ()

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name=self.thread_name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)

    def submit(self, command: cmd.Command) -> None:
        """Queue a command (already checked by its constructor); never blocks a caller."""
        try:
            self._commands.put_nowait(command)
        except queue.Full:
            self.replies.append(Reply(command.client, False, self.busy))

    def snapshot(self) -> Snapshot:
        """The first lab's snapshot (the only one but in compare mode)."""
        with self._lock:
            return self._snapshots[0]

    def snapshots(self) -> tuple[Snapshot, ...]:
        """The snapshots shown: one per lab (compare mode shows two side by side)."""
        with self._lock:
            return self._snapshots

    def _show(self, *snapshots: Snapshot) -> None:
        """Publish ``snapshots`` to the browsers' readers."""
        with self._lock:
            self._snapshots = snapshots

    def _apply_commands(self, timeout: float = 0.0) -> None:
        """Carry out the queued commands, waiting up to ``timeout`` s for the first."""
        try:
            command = self._commands.get(timeout=timeout) if timeout > 0 else self._commands.get_nowait()
        except queue.Empty:
            return
        while True:
            self.apply(command)
            try:
                command = self._commands.get_nowait()
            except queue.Empty:
                return

    def _loop(self) -> None:
        raise NotImplementedError

    def apply(self, command: cmd.Command) -> Reply | None:
        raise NotImplementedError
