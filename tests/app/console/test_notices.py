"""Refusals over the notice rate are held and counted into the next notice: a burst of them
costs a few notifications, and the operator is told of every one."""

from __future__ import annotations

import re

import pytest

from pushlab.app.console import panel
from pushlab.app.console.notices import Notice, RefusalNotices
from tests.app.console.test_console_security import TOKEN, Client, make_console, wait_for


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def lab_console(tmp_path):
    """With an operator token: a browser that did not give it watches, and its presses are refused."""
    console = make_console(tmp_path, token=TOKEN)
    yield console
    console.stop()


def counted(notice: Notice) -> int:
    """How many refusals a notice tells of: "Refused (x7)" tells of 7."""
    match = re.search(r" \(x(\d+)\)$", notice.title)
    return int(match.group(1)) if match else 1


def test_a_burst_beyond_the_rate_is_told_in_one_notice_with_its_count():
    clock = Clock()
    notices = RefusalNotices(0.5, 3, clock)
    shown = [notices.refused("Refused", f"seed must be in [0, 9], got {k}") for k in range(10)]
    assert [n.body for n in shown if n is not None] == ["seed must be in [0, 9], got 0", "seed must be in [0, 9], got 1", "seed must be in [0, 9], got 2"]
    assert notices.held() is None  # the rate allows none yet: still held
    clock.now = 1.9
    assert notices.held() is None
    clock.now = 2.0
    assert notices.held() == Notice("Refused (x7)", "seed must be in [0, 9], got 9 (6 more refused for other reasons)")
    clock.now = 100.0
    assert notices.held() is None  # told once: nothing held now


def test_held_refusals_ride_on_the_next_one_and_name_other_reasons():
    clock = Clock()
    notices = RefusalNotices(0.5, 1, clock)
    assert notices.refused("Too fast", "At most 30 commands a second") == Notice("Too fast", "At most 30 commands a second")
    assert notices.refused("Too fast", "At most 30 commands a second") is None
    assert notices.refused("Too fast", "At most 30 commands a second") is None
    clock.now = 2.0
    assert notices.refused("Too fast", "At most 30 commands a second") == Notice("Too fast (x3)", "At most 30 commands a second")
    assert notices.refused("Watching only", "Enter the operator token") is None
    clock.now = 4.0
    assert notices.refused("Refused", "seed must be a whole number") == Notice("Refused (x2)", "seed must be a whole number (1 more refused for other reasons)")


def test_a_watchers_burst_of_refused_presses_is_told_in_full(lab_console, monkeypatch):
    """Every press of a watcher is refused; the notices shown, at the rate, add up to all of them."""
    monkeypatch.setattr(panel, "NOTICES_PER_S", 20.0)  # the held ones told within a fraction of a second
    watcher = Client(lab_console)
    presses = 40
    for _ in range(presses):
        watcher.set(watcher.panel.run_buttons, "Run")

    def told() -> list[Notice]:
        return [Notice(title, body) for _, title, body in watcher.told]

    wait_for(lambda: sum(counted(n) for n in told()) >= presses, "every refusal told")
    assert sum(counted(n) for n in told()) == presses
    assert len(told()) < presses and any(counted(n) > 1 for n in told())  # collapsed: fewer notices than refusals
    assert {n.body for n in told()} == {"Enter the operator token to control the run."}
    assert {n.title.split(" (x")[0] for n in told()} == {"Watching only"}
    assert not lab_console.runner.live.running
