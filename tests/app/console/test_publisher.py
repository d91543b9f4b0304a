"""The console's publisher outlives a publish that fails: it logs it and publishes on."""

from __future__ import annotations

import logging
import time

from pushlab.app.console import commands as cmd
from tests.app.console.test_console_security import make_console


def test_a_failed_publish_is_logged_and_publishing_goes_on(tmp_path, caplog):
    console = make_console(tmp_path)
    try:
        update, calls = console.views.update, []

        def fails_once(*snaps):
            calls.append(snaps[0].version)
            if len(calls) == 1:
                raise RuntimeError("deque mutated during iteration")
            update(*snaps)

        console.views.update = fails_once
        with caplog.at_level(logging.ERROR, logger="pushlab.console"):
            console.runner.submit(cmd.SetSpeed(None, None))
            console.runner.submit(cmd.Run(None))
            deadline = time.monotonic() + 60
            while len(calls) < 3 and time.monotonic() < deadline:
                time.sleep(0.05)
        assert len(calls) >= 3 and console._thread.is_alive()
        assert "a publish failed; publishing goes on" in caplog.text and "deque mutated" in caplog.text
        assert "round" in console.views.rounds_caption.content  # the views show the lab again
    finally:
        console.stop()
