"""The console's guard in front of viser's server: which requests it answers, and how the
server's complaints about clients reach the log.

Why a guard: viser checks neither ``Origin`` nor ``Host``. A browser lets any page it shows
open a websocket to any address (the same-origin policy does not cover websockets), and on
loopback every browser operates: a page the lab user visits could open ``ws://127.0.0.1:8080``
and drive the console, and a host name rebound to 127.0.0.1 (DNS rebinding) reaches the page
and the websocket alike. So, as Jupyter does, a request (websocket upgrade or page load) gets
HTTP 403 and one log line unless

- its ``Host`` is one of the console's names: localhost, 127.0.0.1, [::1], the address it is
  bound to, or one given with --allow-host. Bound to every address (0.0.0.0, ::), any IP
  address will do: a rebound name is a name, never an address;
- its ``Origin``, when it has one, is the console's own address as the browser reached it
  (``http://`` or ``https://``, then exactly the ``Host``), or one given with --allow-origin.

A request without ``Origin`` is judged by ``Host`` alone: browsers send one with every
websocket upgrade, so such a request comes from a program (curl, a script), which could send
whatever headers it likes anyway. The guard keeps other sites' pages out, not local programs.

Why a patch: viser builds its websockets server in a closure of its background thread
(``viser.infra._infra``: ``websockets.asyncio.server.serve(..., process_request=viser_http_server)``)
and takes no hook for it. The console builds its ``ViserServer`` inside ``guarded(guard)``,
which sets the guard under a lock; viser's module sees ``websockets`` through ``_Overlay``,
whose ``asyncio.server.serve`` puts the pending guard before viser's own ``process_request``
and sends the server's errors (websockets' log, viser's event loop) to the console's log as
one line each, rate-limited: a client sending garbage would otherwise fill the log with
tracebacks. Other servers, and every other use of websockets, are left alone.

The same patch paces what each connection sends: the server reads at most MESSAGES_PER_S
messages a second from one connection (after a burst of MESSAGE_BURST) and leaves the rest
unread, so TCP makes a flooding client wait. A flood then costs the console the messages it
reads, a few hundred a second, not the tens of thousands a client can send.
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import logging
import threading
import time
from urllib.parse import urlsplit

import websockets.asyncio.server
from viser.infra import _infra

from .addresses import EVERY_ADDRESS, LOOPBACK_NAMES, allowed_host, allowed_origin, canonical, host_name, is_address
from .rate import Rate

log = logging.getLogger("pushlab.console")

MESSAGES_PER_S = 200.0  # per connection: a browser sends a few dozen a second (camera, a slider dragged)
MESSAGE_BURST = 400
LOG_LINES = 10  # lines a console writes about its clients per LOG_WINDOW; the others are counted
LOG_WINDOW = 60.0  # s


# -- the guard --------------------------------------------------------------------------------------


class Guard:
    """What one console's server answers; see the module's docstring."""

    def __init__(self, host: str, allow_hosts=(), allow_origins=()):
        self.hosts = frozenset((*LOOPBACK_NAMES, canonical(host_name(host)), *map(allowed_host, allow_hosts)))
        self.any_address = host in EVERY_ADDRESS
        self.origins = frozenset(map(allowed_origin, allow_origins))
        self.log = OneLineLog()

    def why_not(self, headers) -> str | None:
        """Why a request with these headers is refused, or None."""
        hosts, origins = headers.get_all("Host"), headers.get_all("Origin")
        if len(hosts) != 1:
            return "no Host header" if not hosts else "more than one Host header"
        if not self._known_host(hosts[0]):
            return f"Host {_short(hosts[0])} is not a name of this console (--allow-host adds one)"
        if not origins:
            return None
        if len(origins) > 1:
            return "more than one Origin header"
        origin, host = origins[0].strip().lower(), hosts[0].strip().lower()
        if origin in self.origins or origin in (f"http://{host}", f"https://{host}"):
            return None
        return f"Origin {_short(origins[0])} is not this console's address (--allow-origin adds one)"

    def _known_host(self, host: str) -> bool:
        try:
            name = urlsplit("//" + host.strip()).hostname
        except ValueError:  # e.g. an unclosed IPv6 bracket
            return False
        return bool(name) and (canonical(name) in self.hosts or (self.any_address and is_address(name)))

    def before(self, inner):
        """A ``process_request`` that refuses what ``why_not`` refuses, then asks ``inner`` (viser's)."""

        def process_request(connection, request):
            why = self.why_not(request.headers)
            if why is not None:
                upgrade = any(value.strip().lower() == "websocket" for value in request.headers.get_all("Upgrade"))
                self.log(f"refused a {'websocket upgrade' if upgrade else 'page request'} from {_peer(connection)}: {why}")
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"Forbidden: {why}.\n")
            return None if inner is None else inner(connection, request)

        return process_request

    def loop_error(self, loop, context: dict) -> None:
        """viser's event loop's exception handler: one line, not a traceback."""
        self.log(f"viser: {context.get('message', 'error')}{_cause(context.get('exception'))}")


class OneLineLog:
    """Writes to the console's log, at most LOG_LINES lines per LOG_WINDOW seconds: a client can
    make the server complain as often as it likes, and must not fill the log."""

    def __init__(self, clock=time.monotonic):
        self._clock = clock
        self._lock = threading.Lock()
        self._window_start = -float("inf")
        self._lines = self._left_out = 0

    def __call__(self, text: str) -> None:
        with self._lock:
            now = self._clock()
            if now - self._window_start >= LOG_WINDOW:
                self._window_start, self._lines = now, 0
            if self._lines >= LOG_LINES:
                self._left_out += 1
                return
            self._lines += 1
            left_out, self._left_out = self._left_out, 0
        log.warning("console: %s%s", _one_line(text), f" ({left_out} more lines left out before this one)" if left_out else "")


class _ErrorsAsLines(logging.Logger):
    """The logger the console's websockets server writes to: an error becomes one line of the
    console's log (its traceback dropped); the rest (connections opening, closing) is dropped."""

    def __init__(self, say: OneLineLog):
        super().__init__("pushlab.console.websockets", logging.ERROR)
        self._say = say

    def handle(self, record: logging.LogRecord) -> None:
        if self.filter(record):  # viser adds a filter of its own noise
            error = record.exc_info[1] if record.exc_info else None
            self._say(f"{_peer(getattr(record, 'websocket', None))}: {record.getMessage()}{_cause(error)}")


def _peer(connection) -> str:
    address = getattr(connection, "remote_address", None)
    if not address:
        return "a client"
    host, port = address[0], address[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _cause(error: BaseException | None) -> str:
    if error is None:
        return ""
    text = str(error)
    return f" ({type(error).__name__}: {text})" if text else f" ({type(error).__name__})"


def _one_line(text: str, limit: int = 300) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _short(value: str) -> str:
    return repr(_one_line(value, 80))


# -- the patch --------------------------------------------------------------------------------------


class _Overlay:
    """``module`` with some attributes replaced: what viser's ``_infra`` sees as ``websockets``."""

    def __init__(self, module, **replaced):
        self.__dict__.update(replaced)
        self._module = module

    def __getattr__(self, name: str):  # only for the attributes not replaced
        return getattr(self._module, name)


_building = threading.Lock()
_pending: Guard | None = None  # the guard of the console whose server is being built


@contextlib.contextmanager
def guarded(guard: Guard):
    """Build a console's ``ViserServer`` inside this: its server then answers only what ``guard`` lets through."""
    global _pending
    with _building:
        if not isinstance(_infra.websockets, _Overlay):
            real = _infra.websockets
            _infra.websockets = _Overlay(real, asyncio=_Overlay(real.asyncio, server=_Overlay(real.asyncio.server, serve=_serve)))
        _pending = guard
        try:
            yield
        finally:
            _pending = None


def _serve(handler, *args, **kwargs):
    """viser's call of ``websockets.asyncio.server.serve`` (in its event loop, once per port it
    tries), with the pending guard, if any, in front of it."""
    guard = _pending
    if guard is not None:
        kwargs["process_request"] = guard.before(kwargs.get("process_request"))
        kwargs["logger"] = _ErrorsAsLines(guard.log)
        asyncio.get_running_loop().set_exception_handler(guard.loop_error)
        handler = _paced(handler, guard)
    return websockets.asyncio.server.serve(handler, *args, **kwargs)


def _paced(handler, guard: Guard):
    """viser's connection handler, with each connection's ``recv`` (viser's only read) waiting
    while the connection has sent more than its rate."""

    async def paced_handler(connection):
        rate, recv, told = Rate(MESSAGES_PER_S, MESSAGE_BURST), connection.recv, False

        async def paced_recv(*args, **kwargs):
            nonlocal told
            while not rate.allow():
                if not told:
                    told = True
                    guard.log(f"{_peer(connection)} sends over {MESSAGES_PER_S:g} messages a second: read at that pace")
                await asyncio.sleep(1.0 / MESSAGES_PER_S)
            return await recv(*args, **kwargs)

        connection.recv = paced_recv
        await handler(connection)

    return paced_handler
