"""Who may operate the console. On loopback everyone may; on a lab network only browsers that
gave the operator token; the others can watch."""

from __future__ import annotations

import hmac
import secrets
import threading

LOOPBACK = ("127.0.0.1", "localhost", "::1")


def needs_token(host: str) -> bool:
    return host not in LOOPBACK


def new_token() -> str:
    return secrets.token_urlsafe(12)


class Access:
    """``token`` None: every client operates. Otherwise a client operates once it gave the token."""

    def __init__(self, token: str | None):
        self.token = token
        self._operators: set[int] = set()
        self._lock = threading.Lock()

    def may_operate(self, client_id: int) -> bool:
        if self.token is None:
            return True
        with self._lock:
            return client_id in self._operators

    def grant(self, client_id: int, token: str) -> bool:
        """True (and the client operates from now on) when ``token`` is the operator token."""
        if self.token is None:
            return True
        if not isinstance(token, str) or not hmac.compare_digest(token.encode(), self.token.encode()):
            return False
        with self._lock:
            self._operators.add(client_id)
        return True

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._operators.discard(client_id)
