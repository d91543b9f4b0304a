"""The console's runner: one thread owns the live lab (``live.LiveLab``, or compare mode's
pair of them) and steps it, applying the browsers' commands between steps and publishing
its snapshots (``owner.OwnerThread``)."""

from __future__ import annotations

import time

from . import commands as cmd
from .live import LiveLab
from .owner import OwnerThread, Reply

SNAPSHOT_INTERVAL = 1 / 30  # s: no view is refreshed more often than this
MENU_CHECK_INTERVAL = 1.0  # s: how often the runner looks for knowledge bases copied into its folder


class LabRunner(OwnerThread):
    """Runs the live lab's rounds in its own thread; ``submit`` commands, read ``snapshot()``.
    ``live``: what it runs, built from the arguments by ``runs`` (``LiveLab``'s); ``config``: the
    lab config it was started with (what the panels offer is bounded by it)."""

    thread_name = "pushlab-runner"
    runs = LiveLab

    def __init__(self, config, scenario, **options):
        super().__init__()
        self.config = config
        self.live = self.runs(config, scenario, **options)
        self.robots = options.get("robots")  # robots over the network (None: simulated here)
        self.replies = self.live.replies
        self._snapshot_at = 0.0
        self._menu_checked_at = 0.0
        self._publish(force=True)

    def stop(self) -> None:
        super().stop()
        if self._thread is None or not self._thread.is_alive():
            self.live.close()

    def apply(self, command: cmd.Command) -> Reply | None:
        return self.live.apply(command)

    def _loop(self) -> None:
        live = self.live
        next_due = time.perf_counter()
        while not self._stop.is_set():
            timeout = 0.05 if not live.stepping else max(0.0, next_due - time.perf_counter())
            self._apply_commands(timeout)
            now = time.perf_counter()
            if live.stepping and now >= next_due:
                live.advance()
                interval = 0.0 if live.steps_per_s is None else 1.0 / live.steps_per_s
                next_due = max(next_due + interval, now) if live.running else now
            self._publish()

    def _publish(self, force: bool = False) -> None:
        now = time.perf_counter()
        if now - self._menu_checked_at >= MENU_CHECK_INTERVAL:
            self._menu_checked_at = now  # a file saved or copied into the knowledge folder, also while paused
            self.live.refresh_menu()
        if not (self.live.dirty and (force or now - self._snapshot_at >= SNAPSHOT_INTERVAL)):
            return
        self._show(*self.live.snapshots())
        self._snapshot_at = now
