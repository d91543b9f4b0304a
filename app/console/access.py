"""Who may operate the console. On loopback everyone may; on a lab network only browsers that
gave the operator token; the others can watch.

Guessing the token is slow, and no guesser can keep the operator out:

- after a wrong token, the next check from the same browser waits FIRST_DELAY seconds,
  doubling with each wrong token (at most MAX_DELAY), one check at a time per browser;
- after LOCKOUT wrong tokens from one address within MEMORY_S seconds, by any number of
  browsers, the address is locked out: every check from it waits MAX_DELAY, a new browser's
  first one too, so reconnecting gains a guesser nothing. The lock-out ends once MEMORY_S
  seconds pass with fewer wrong tokens, and the server's terminal says how to end it at once;
- a right token is never refused: at worst it waits MAX_DELAY, however many guessers share
  its address (a NAT, a proxy, everyone reaching a 0.0.0.0 console through 127.0.0.1).

The wait is the caller's to take (``begin_check`` says how long; the panel sleeps on viser's
event loop), so it holds up neither the server nor other browsers.
"""

from __future__ import annotations

import hmac
import logging
import secrets
import threading
import time
from collections import Counter, defaultdict, deque

from .addresses import LOOPBACK_NAMES

log = logging.getLogger("pushlab.console")

MIN_TOKEN = 16  # characters of an operator token given with --token
FIRST_DELAY = 0.5  # s before the check that follows one wrong token
MAX_DELAY = 30.0  # s
LOCKOUT = 10  # wrong tokens from one address within MEMORY_S, after which its every check waits MAX_DELAY
MEMORY_S = 600.0  # s an address's wrong tokens are remembered


class TokenRefused(Exception):
    """A token that is not checked at all; the message says why, in one line."""


def needs_token(host: str) -> bool:
    return host not in LOOPBACK_NAMES


def new_token() -> str:
    return secrets.token_urlsafe(12)


def delay(wrong: int) -> float:
    """Seconds before a token is checked, after ``wrong`` wrong ones."""
    return 0.0 if wrong == 0 else min(MAX_DELAY, FIRST_DELAY * 2 ** (wrong - 1))


class Access:
    """``token`` None: every client operates. Otherwise a client operates once it gave the token.

    Wrong tokens are counted per browser (``client_id``), for as long as it is connected, and
    per ``address`` (its IP address, None when unknown) over the last MEMORY_S seconds."""

    def __init__(self, token: str | None, clock=time.monotonic):
        self.token = token
        self._clock = clock
        self._operators: set[int] = set()
        self._wrong: Counter[int] = Counter()  # by browser
        self._wrong_at: defaultdict[str, deque[float]] = defaultdict(deque)  # by address: when, the last LOCKOUT
        self._checking: set[int] = set()  # browsers whose token check is under way
        self._lock = threading.Lock()

    def may_operate(self, client_id: int) -> bool:
        if self.token is None:
            return True
        with self._lock:
            return client_id in self._operators

    def begin_check(self, client_id: int, address: str | None = None) -> float:
        """Start checking a token from this browser: the seconds to wait before ``grant``, or
        ``TokenRefused`` when this browser's own check is under way."""
        with self._lock:
            if client_id in self._checking:
                raise TokenRefused("this browser's token check is under way: the token in the field is checked when it ends")
            self._checking.add(client_id)
            wait = delay(self._wrong[client_id])
            return MAX_DELAY if self._locked_out(address) else wait

    def grant(self, client_id: int, token: str, address: str | None = None) -> bool:
        """End the check: True (and the client operates from now on) when ``token`` is the
        operator token, whatever others at its address did."""
        if self.token is None:
            return True
        with self._lock:
            self._checking.discard(client_id)
            if isinstance(token, str) and hmac.compare_digest(token.encode(), self.token.encode()):
                del self._wrong[client_id]
                self._operators.add(client_id)
                return True
            self._wrong[client_id] += 1
            if address is not None:
                was_locked_out = self._locked_out(address)
                times = self._wrong_at[address]
                times.append(self._clock())
                if len(times) > LOCKOUT:
                    times.popleft()
                if not was_locked_out and self._locked_out(address):
                    log.warning(
                        "console: %d wrong operator tokens from %s within %.0f minutes: every token check from there now waits %.0f s "
                        "(the right token still unlocks) until %.0f minutes pass without so many; to shut a guesser out at once, "
                        "restart the console with a new token (--token, or none for a new random one)",
                        LOCKOUT, address, MEMORY_S / 60, MAX_DELAY, MEMORY_S / 60,
                    )  # fmt: skip
            return False

    def forget(self, client_id: int) -> None:
        """The browser left: its rights, its count and its check go (its address's count stays)."""
        with self._lock:
            self._operators.discard(client_id)
            self._checking.discard(client_id)
            del self._wrong[client_id]

    def _locked_out(self, address: str | None) -> bool:
        """LOCKOUT wrong tokens from ``address`` within the last MEMORY_S seconds (the lock held)."""
        times = self._wrong_at.get(address) if address is not None else None
        if not times:
            return False
        if len(times) == LOCKOUT and self._clock() - times[0] <= MEMORY_S:
            return True
        if self._clock() - times[-1] > MEMORY_S:
            del self._wrong_at[address]  # all forgotten: the address's entry goes
        return False
