"""The coordinator's side of the wire: a robot driven over ``pushlab-robot/1`` (docs/robot-protocol.md).

A ``NetworkDriver`` is a ``RobotDriver`` like the simulator's, and the only code in the
coordinator that knows the wire. ``connect()`` shakes hands (a one-line ``RobotLinkError`` when
the robot cannot be reached or refuses); then a reader thread owns the connection: it reads the
robot's messages into a bounded buffer, checks each with robots/protocol.py, answers pings,
pings when it has sent nothing for 100 ms, and when the link is lost reconnects with a capped
back-off and a fresh hello. What it learns (the last ``done``, the latest ``state``, the round
trip, the link's faults) is kept under one lock and read through ``feedback()`` and ``link``.

An act pending when the link drops is lost: ``wait_done`` returns False at its deadline, and the
robot, having stopped on the closed connection, holds until the next act.
"""

from __future__ import annotations

import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from ..core.errors import InputError
from .drivers import Command, HoldCommand, RobotDriver, RobotFeedback
from .protocol import (
    MAX_LINE, PROTO, Code, Done, Op, ProtocolError, Role, Telemetry, Welcome, act_params, done_of, encode, parse, state_of, welcome_of,
)  # fmt: skip

PING_AFTER_S = 0.1  # a ping goes out when nothing else was sent for this long
BACKOFF_FIRST_S = 0.25
BACKOFF_MAX_S = 4.0
POLL_S = 0.05  # the reader wakes at least this often


class RobotLinkError(InputError):
    """A robot that cannot be reached, refuses the connection, or speaks something else."""


@dataclass(frozen=True)
class LinkStatus:
    """The link to one robot, as the console shows it."""

    connected: bool
    reconnects: int  # links re-established since the first
    reconnecting: bool
    round_trip_s: float | None  # the latest ping's, None before the first pong
    telemetry_age_s: float | None  # since the latest state, None before the first
    degraded: bool  # connected, but the telemetry is older than degraded_after_s
    trips: int  # the robot's watchdog trips, from its state
    estop: bool  # the robot's e-stop is latched, from its state
    gone: bool  # down for longer than give_up_after_s
    last_error: str  # "" while nothing went wrong


class _Link:
    """One connection to the robot, after its welcome: the socket and the bytes not yet a line."""

    def __init__(self, sock: socket.socket, welcome: Welcome):
        self.sock = sock
        self.welcome = welcome
        self.inbox = bytearray()
        self.last_seq = -1  # the robot's


class NetworkDriver(RobotDriver):
    """One robot over the network.

    Args:
        name, kind: the robot as the coordinator knows it; its welcome must agree.
        host, port: where the robot server listens.
        client: the name this coordinator gives in its hello.
        connect_timeout_s: for the TCP connection, the welcome and the first state.
        give_up_after_s: a link down this long is reported ``gone`` (it keeps trying).
        degraded_after_s: telemetry older than this is reported ``degraded``.
        clock: monotonic seconds; ``wait_done``'s deadline is on it.
    """

    def __init__(self, name: str, kind: str, host: str, port: int, *, client: str = "pushlab", connect_timeout_s: float = 2.0,
                 give_up_after_s: float = 10.0, degraded_after_s: float = 1.0, clock: Callable[[], float] = time.monotonic):  # fmt: skip
        self.name, self.kind = name, kind
        self.host, self.port = host, port
        self.client = client
        self.connect_timeout_s = connect_timeout_s
        self.give_up_after_s = give_up_after_s
        self.degraded_after_s = degraded_after_s
        self._clock = clock
        self._lock = threading.Condition()
        self._send_lock = threading.Lock()  # one message on the socket at a time
        self._link: _Link | None = None
        self._welcome: Welcome | None = None
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        self._seq = 0
        self._sent = 0.0
        self._command: Command = HoldCommand(None)
        self._pending_seq: int | None = None
        self._done: Done | None = None  # the pending act's, once it arrived
        self._done_at = 0.0
        self._state: Telemetry | None = None
        self._state_at: float | None = None
        self._ping: tuple[int, float] | None = None  # seq and time of the ping awaiting its pong
        self._round_trip: float | None = None
        self._reconnects = 0
        self._down_since: float | None = None
        self._last_error = ""

    # -- the face ---------------------------------------------------------------------------

    def connect(self) -> None:
        """Shake hands with the robot and start the reader; RobotLinkError (one line) when it cannot."""
        if self._thread is not None:
            raise RuntimeError(f"{self.name} is connected already")
        link = self._open()  # raises RobotLinkError
        with self._lock:
            self._link = link
        self._thread = threading.Thread(target=self._run, name=f"robot-link-{self.name}", daemon=True)
        self._thread.start()

    @property
    def can_sweep(self) -> bool:
        """From the robot's welcome (its kind's default before the first)."""
        return super().can_sweep if self._welcome is None else self._welcome.caps.can_sweep

    def send(self, command: Command) -> None:
        """Keep ``command``: it is the one ``start_act`` sends, in force until the next."""
        self._command = command

    def start_act(self, max_s: float) -> None:
        """Send the act of the command in force, to run at most ``max_s``; ``wait_done`` waits for it."""
        primitive, params = act_params(self._command)
        with self._lock:
            self._done = None
            self._pending_seq = self._send(Op.ACT, {"primitive": str(primitive), "params": params, "max_s": max_s})

    def wait_done(self, deadline: float) -> bool:
        """Wait until the act's ``done`` arrives or ``deadline`` (on the driver's clock) passes.

        True when it arrived and the robot executed the act; False at the deadline (a lost
        link, a slow robot) or when the robot refused or cut it short (``link.last_error`` says why).
        """
        with self._lock:
            while self._done is None:  # set only by the done of the act pending
                left = deadline - self._clock()
                if left <= 0:
                    return False
                self._lock.wait(min(left, POLL_S))
            if not self._done.ok:
                self._last_error = f"robot {self.name} did not do the act: {self._done.reason}"
            return self._done.ok

    def feedback(self) -> RobotFeedback:
        """The latest: position, force and phase from the newer of the last done and the last state;
        the period's mean force and the sweep's end from the last done."""
        with self._lock:
            done, state = self._done, self._state
            if done is None and state is None:
                raise RobotLinkError(f"robot {self.name} at {self.host}:{self.port}: no feedback yet")
            if state is None or (done is not None and self._done_at >= self._state_at):
                return done.feedback
            mean, sweep_done = ((0.0, 0.0), False) if done is None else (done.feedback.mean_force_on_box, done.feedback.sweep_done)
            return RobotFeedback(self.name, state.position, state.force_on_box, mean, state.phase, sweep_done)

    def estop(self) -> None:
        """Latch the robot's e-stop: it stops and refuses every act until ``clear``."""
        with self._lock:
            self._send(Op.ESTOP, {})

    def clear(self) -> None:
        """Unlatch the robot's e-stop; it stays stopped until the next act."""
        with self._lock:
            self._send(Op.CLEAR, {})

    def close(self) -> None:
        """Say bye, stop the reader and close the connection."""
        with self._lock:
            self._send(Op.BYE, {})
        self._closing.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None
        with self._lock:
            if self._link is not None:
                self._link.sock.close()
                self._link = None

    @property
    def link(self) -> LinkStatus:
        """The link now."""
        with self._lock:
            now = self._clock()
            age = None if self._state_at is None else now - self._state_at
            connected = self._link is not None
            state = self._state
            return LinkStatus(
                connected, self._reconnects, self._thread is not None and not connected and not self._closing.is_set(), self._round_trip, age,
                connected and (age is None or age > self.degraded_after_s), 0 if state is None else state.trips,
                False if state is None else state.estop,
                self._down_since is not None and now - self._down_since > self.give_up_after_s, self._last_error,
            )  # fmt: skip

    def describe(self) -> str:
        """The link in a few words, e.g. "connected, 1.2 ms", "reconnecting (3)", "degraded: no telemetry for 1.4 s"."""
        link = self.link
        if link.gone:
            return f"gone: down for over {self.give_up_after_s:g} s ({link.last_error})"
        if link.reconnecting:
            return f"reconnecting ({link.reconnects})"
        if link.degraded:
            return f"degraded: no telemetry for {link.telemetry_age_s or 0.0:.1f} s"
        words = "connected" if link.round_trip_s is None else f"connected, {1000 * link.round_trip_s:.1f} ms"
        if link.trips:
            words += f", {link.trips} watchdog trip{'s' if link.trips > 1 else ''}"
        return words + (", e-stop latched" if link.estop else "")

    # -- the connection ---------------------------------------------------------------------

    def _where(self) -> str:
        return f"robot {self.name} at {self.host}:{self.port}"

    def _open(self) -> _Link:
        """A new connection: TCP, hello, welcome, the first state. RobotLinkError when any fails."""
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout_s)
        except OSError as error:
            raise RobotLinkError(f"{self._where()}: cannot connect: {error.strerror or error}") from None
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            deadline = self._clock() + self.connect_timeout_s
            with self._send_lock:  # seq runs on across connections, so no answer on a new one matches an old act
                seq, self._seq, self._sent = self._seq, self._seq + 1, self._clock()
                sock.sendall(encode({"op": str(Op.HELLO), "seq": seq, "t": self._sent, "proto": PROTO, "client": self.client, "role": str(Role.CONTROL)}))
            link = _Link(sock, None)
            first = self._next_message(link, deadline)
            if first["op"] == Op.BUSY:
                raise RobotLinkError(f"{self._where()}: busy: another controller ({_text(first.get('holder'))}) has it")
            if first["op"] == Op.ERROR:
                raise RobotLinkError(f"{self._where()}: refused the connection: {_text(first.get('code'))}: {_text(first.get('reason'))}")
            if first["op"] != Op.WELCOME:
                raise RobotLinkError(f"{self._where()}: answered hello with {first['op']}, not welcome")
            link.welcome = welcome_of(first)
            if (link.welcome.robot, link.welcome.kind) != (self.name, self.kind):
                raise RobotLinkError(f"{self._where()}: is the {link.welcome.kind} {link.welcome.robot}, not the {self.kind} {self.name}")
            while (message := self._next_message(link, deadline))["op"] != Op.STATE:
                pass
            state = state_of(message)
            sock.settimeout(self.connect_timeout_s)  # for sends; the reader waits in select
        except ProtocolError as error:
            sock.close()
            raise RobotLinkError(f"{self._where()}: a bad message: {error}") from None
        except RobotLinkError:
            sock.close()
            raise
        except OSError as error:
            sock.close()
            raise RobotLinkError(f"{self._where()}: the handshake failed: {error.strerror or error}") from None
        with self._lock:
            self._welcome = link.welcome
            self._state, self._state_at = state, self._clock()
        return link

    def _next_message(self, link: _Link, deadline: float) -> dict:
        """The robot's next message within ``deadline`` (RobotLinkError past it), frame and order checked."""
        while (end := link.inbox.find(b"\n")) < 0:
            if len(link.inbox) >= MAX_LINE:
                raise ProtocolError(Code.FRAME, f"no end of line within {MAX_LINE:,} bytes")
            left = deadline - self._clock()
            if left <= 0:
                raise RobotLinkError(f"{self._where()}: no answer within {self.connect_timeout_s:g} s")
            link.sock.settimeout(left)
            try:
                data = link.sock.recv(MAX_LINE)
            except TimeoutError:
                continue
            if not data:
                raise RobotLinkError(f"{self._where()}: closed the connection")
            link.inbox += data
        line = bytes(link.inbox[: end + 1])
        del link.inbox[: end + 1]
        message = parse(line)
        if message["seq"] <= link.last_seq:
            raise ProtocolError(Code.ORDER, f"seq {message['seq']} after {link.last_seq}")
        link.last_seq = message["seq"]
        return message

    def _send(self, op: Op, fields: dict) -> int | None:
        """Send one message (the caller holds ``_lock``); its seq, or None when the link is down."""
        link = self._link
        if link is None:
            return None
        with self._send_lock:
            seq = self._seq
            self._seq += 1
            self._sent = self._clock()
            try:
                link.sock.sendall(encode({"op": str(op), "seq": seq, "t": self._sent, **fields}))
            except OSError as error:
                self._fault(f"sending failed: {error.strerror or error}")
                return None
        return seq

    def _fault(self, why: str) -> None:
        """The link is broken: the reader closes it and reconnects (the caller holds ``_lock``)."""
        if self._link is None:
            return
        self._last_error = f"{self._where()}: {why}"
        try:
            self._link.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    # -- the reader thread ------------------------------------------------------------------

    def _run(self) -> None:
        backoff = BACKOFF_FIRST_S
        while not self._closing.is_set():
            link = self._link
            if link is None:
                if self._closing.wait(backoff):
                    return
                try:
                    link = self._open()
                except RobotLinkError as error:
                    with self._lock:
                        self._last_error = str(error)
                    backoff = min(2 * backoff, BACKOFF_MAX_S)
                    continue
                with self._lock:
                    self._link, self._down_since = link, None
                    self._reconnects += 1
                backoff = BACKOFF_FIRST_S
                continue
            if not self._read(link):
                with self._lock:
                    self._link = None
                    self._down_since = self._clock()
                    self._ping = None
                    self._lock.notify_all()
                link.sock.close()

    def _read(self, link: _Link) -> bool:
        """Read and handle what arrived within POLL_S, ping if due; False when the link is lost."""
        try:
            ready, _, _ = select.select([link.sock], [], [], POLL_S)
            if ready:
                data = link.sock.recv(MAX_LINE)
                if not data:
                    with self._lock:
                        if not self._closing.is_set():
                            self._last_error = self._last_error or f"{self._where()}: the robot closed the connection"
                    return False
                link.inbox += data
            while (end := link.inbox.find(b"\n")) >= 0:
                line = bytes(link.inbox[: end + 1])
                del link.inbox[: end + 1]
                self._handle(link, line)
            if len(link.inbox) >= MAX_LINE:
                raise ProtocolError(Code.FRAME, f"no end of line within {MAX_LINE:,} bytes")
        except ProtocolError as error:
            with self._lock:
                self._last_error = f"{self._where()}: a bad message, the link is reset: {error}"
            return False
        except (OSError, ValueError, TypeError, KeyError) as error:
            with self._lock:
                self._last_error = self._last_error or f"{self._where()}: the link broke: {error}"
            return False
        with self._lock:
            if self._clock() - self._sent >= PING_AFTER_S and self._ping is None:
                seq = self._send(Op.PING, {})
                if seq is not None:
                    self._ping = (seq, self._clock())
            elif self._ping is not None and self._clock() - self._ping[1] > self.degraded_after_s:
                self._ping = None  # lost: the next one measures
        return True

    def _handle(self, link: _Link, line: bytes) -> None:
        message = parse(line)
        if message["seq"] <= link.last_seq:
            raise ProtocolError(Code.ORDER, f"seq {message['seq']} after {link.last_seq}")
        link.last_seq = message["seq"]
        op = message["op"]
        with self._lock:
            if op == Op.STATE:
                self._state, self._state_at = state_of(message), self._clock()
            elif op == Op.DONE:
                done = done_of(self.name, message)
                if done.re == self._pending_seq:
                    self._done, self._done_at = done, self._clock()
                    self._lock.notify_all()
            elif op == Op.PING:
                self._send(Op.PONG, {"re": message["seq"]})
            elif op == Op.PONG:
                if self._ping is not None and message.get("re") == self._ping[0]:
                    self._round_trip = self._clock() - self._ping[1]
                    self._ping = None
            elif op == Op.ERROR:
                self._last_error = f"{self._where()}: the robot refused a message: {_text(message.get('code'))}: {_text(message.get('reason'))}"
            else:
                raise ProtocolError(Code.ORDER, f"{op}: not a message a robot sends now")


def _text(value: object, limit: int = 200) -> str:
    """A field from the robot, shown in one line."""
    text = " ".join(str(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
