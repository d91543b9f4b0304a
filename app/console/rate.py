"""A token bucket, the console's one way of bounding how often something may happen."""

from __future__ import annotations

import threading
import time


class Rate:
    """``allow()`` is True ``burst`` times at once, then ``per_s`` times a second."""

    def __init__(self, per_s: float, burst: int, clock=time.monotonic):
        self.per_s, self.burst, self._clock = per_s, burst, clock
        self._tokens, self._at = float(burst), clock()
        self._lock = threading.Lock()

    def allow(self) -> bool:
        with self._lock:
            now = self._clock()
            self._tokens = min(self.burst, self._tokens + (now - self._at) * self.per_s)
            self._at = now
            if self._tokens < 1:
                return False
            self._tokens -= 1
            return True
