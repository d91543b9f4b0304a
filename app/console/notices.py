"""The refusals one browser is told of: within a rate, and none of them lost.

A browser that keeps provoking refusals (a flood, a held key, a watcher pressing buttons) must
not cost the console a notification each, so they are shown at a bounded rate (``rate.Rate``).
But an operator must never miss that something was refused: a refusal over the rate is held
and counted, and the next notice shown carries them all, "Refused (x3)" with the last reason
(and how many were for other reasons), whether it comes with the next refusal or once the
rate allows one again (``held``, asked for by the console's publisher a few times a second).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from .rate import Rate


@dataclass(frozen=True)
class Notice:
    """One notification to show: its title and its text."""

    title: str
    body: str


class RefusalNotices:
    """``refused`` says what to show of a refusal now (None: held, counted); ``held`` what to
    show of those held once the rate allows it. Safe to call from any thread."""

    def __init__(self, per_s: float, burst: int, clock=time.monotonic):
        self._rate = Rate(per_s, burst, clock)
        self._lock = threading.Lock()
        self._held: list[Notice] = []

    def refused(self, title: str, body: str) -> Notice | None:
        """The notice to show for this refusal (with the refusals held before it), or None
        when the rate allows none now: then it is held until one is shown."""
        with self._lock:
            self._held.append(Notice(title, body))
            return self._collapse() if self._rate.allow() else None

    def held(self) -> Notice | None:
        """The refusals held, as one notice, if there are some and the rate allows it now."""
        with self._lock:
            if not self._held or not self._rate.allow():
                return None
            return self._collapse()

    def _collapse(self) -> Notice:
        """The refusals held as one notice, the last one's reason shown; none held after it."""
        held, self._held = self._held, []
        last = held[-1]
        if len(held) == 1:
            return last
        same = sum(1 for notice in held if notice == last)
        title = last.title if all(notice.title == last.title for notice in held) else "Refused"
        others = len(held) - same
        body = last.body if others == 0 else f"{last.body} ({others} more refused for other reasons)"
        return Notice(f"{title} (x{len(held)})", body)
