"""Who may operate the console. On loopback everyone may; on a lab network only browsers that
gave the operator token; the others can watch.

Guessing the token is slow: after a wrong token, the next check of a token from the same
browser, or from any browser at the same address, waits FIRST_DELAY seconds, doubling with
each wrong token (at most MAX_DELAY), one check at a time; after LOCKOUT wrong tokens the
address is locked out until the console restarts. The wait is the caller's to take
(``begin_check`` says how long; the panel sleeps on viser's event loop), so it holds up
neither the server nor other browsers.
"""

from __future__ import annotations

import hmac
import logging
import secrets
import threading
from collections import Counter

from .addresses import LOOPBACK_NAMES

log = logging.getLogger("pushlab.console")

MIN_TOKEN = 16  # characters of an operator token given with --token
FIRST_DELAY = 0.5  # s before the check that follows one wrong token
MAX_DELAY = 30.0  # s
LOCKOUT = 10  # wrong tokens from one address, after which its tokens are no longer checked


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

    Wrong tokens are counted per browser (``client_id``) and per ``address`` (its IP address,
    None when unknown): a guesser gains nothing by reconnecting or by opening many connections."""

    def __init__(self, token: str | None):
        self.token = token
        self._operators: set[int] = set()
        self._wrong: Counter[tuple] = Counter()
        self._checking: dict[int, tuple] = {}  # browsers whose token check is under way: their keys
        self._lock = threading.Lock()

    def may_operate(self, client_id: int) -> bool:
        if self.token is None:
            return True
        with self._lock:
            return client_id in self._operators

    def begin_check(self, client_id: int, address: str | None = None) -> float:
        """Start checking a token from this browser: the seconds to wait before ``grant``, or
        ``TokenRefused`` (the address is locked out, or a check of its is under way)."""
        keys = _keys(client_id, address)
        with self._lock:
            wrong = max(self._wrong[key] for key in keys)
            if wrong >= LOCKOUT:
                raise TokenRefused(f"{LOCKOUT} wrong tokens{f' from {address}' if address else ''}: locked out until the console restarts")
            busy = {key for checking in self._checking.values() for key in checking}
            if busy.intersection(keys):
                raise TokenRefused("a token check is under way: wait for its answer")
            self._checking[client_id] = keys
        return delay(wrong)

    def grant(self, client_id: int, token: str, address: str | None = None) -> bool:
        """End the check: True (and the client operates from now on) when ``token`` is the
        operator token and the address is not locked out."""
        if self.token is None:
            return True
        keys = _keys(client_id, address)
        with self._lock:
            self._checking.pop(client_id, None)
            if max(self._wrong[key] for key in keys) >= LOCKOUT:
                return False
            if not isinstance(token, str) or not hmac.compare_digest(token.encode(), self.token.encode()):
                self._wrong.update(keys)
                if address is not None and self._wrong[("address", address)] == LOCKOUT:
                    log.warning("console: %d wrong operator tokens from %s: locked out until the console restarts", LOCKOUT, address)
                return False
            for key in keys:
                del self._wrong[key]
            self._operators.add(client_id)
        return True

    def forget(self, client_id: int) -> None:
        """The browser left: its rights, its count and its check go (its address's count stays)."""
        with self._lock:
            self._operators.discard(client_id)
            self._checking.pop(client_id, None)
            del self._wrong[("browser", client_id)]


def _keys(client_id: int, address: str | None) -> tuple:
    return (("browser", client_id),) if address is None else (("browser", client_id), ("address", address))
