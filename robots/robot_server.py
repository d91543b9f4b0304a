"""The robot's side of the wire: one robot served on ``pushlab-robot/1`` (docs/robot-protocol.md).

A ``RobotServer`` puts a ``MotorBackend`` on a TCP port. One thread does everything, over
non-blocking sockets and a selector: it accepts, reads each connection into a bounded buffer,
answers, writes what each connection has pending without waiting for it, and ticks (the act in
force ended? the watchdog? telemetry due?). So a slow or silent client never stalls the others,
the telemetry or the watchdog, and the back end is called from that one thread only.

The server is the last hop before the motors, so it is where the Safety section is enforced:
the watchdog, refusals (each with a reason, the robot holding), clamping to the robot's caps,
the latched e-stop, one controller at a time.
"""

from __future__ import annotations

import math
import secrets
import selectors
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from .drivers import Command, HoldCommand, Phase, RobotFeedback, SweepCommand
from .motors import MotorBackend
from .protocol import MAX_LINE, PROTO, Code, Op, ProtocolError, Role, act_of, act_params, encode, feedback_to_wire, hello_of, parse

MAX_OBSERVERS = 16
MAX_CONNECTIONS = 64  # open at once, handshakes included: beyond it a connection is told and closed
IDLE_S = 5.0  # a connection that sends nothing this long is closed (clients ping every 100 ms)
PING_AFTER_S = 0.1  # a ping goes out when nothing else was sent for this long
MAX_PENDING = 256 * 1024  # bytes waiting to go to one client: beyond it the client is not reading
CLOSE_GRACE_S = 1.0  # how long a closing connection may take to flush its last message
TICK_S = 0.01  # the loop wakes at least this often
STOPPED = HoldCommand(None)


@dataclass(frozen=True)
class RobotStatus:
    """What the robot server is doing, for the plant's ``status`` listing."""

    name: str
    kind: str
    address: tuple[str, int]
    controller: str | None  # the controlling client's name
    observers: int
    phase: Phase
    last_act: str | None  # the primitive of the last act executed
    force: tuple[float, float]  # on the box, now
    trips: int  # watchdog trips since the server started
    clamped: int  # commands clamped since the server started
    refused: int  # messages refused since the server started
    estop: bool


class _Connection:
    """One client's socket and what the server knows of it."""

    def __init__(self, sock: socket.socket, peer: str, now: float):
        self.sock = sock
        self.peer = peer
        self.inbox = bytearray()  # received, not yet a whole line
        self.outbox = bytearray()  # to send
        self.role: Role | None = None  # None until its hello is welcomed
        self.client = ""
        self.last_seq = -1  # the client's
        self.seq = 0  # ours, on this connection
        self.min_delay: float | None = None  # arrival minus t, the smallest seen
        self.heard = now  # last bytes received
        self.sent = now  # last message sent
        self.closing_since: float | None = None  # set when it is told its last message


@dataclass
class _PendingAct:
    """An act in force whose ``done`` is not sent yet."""

    connection: _Connection
    seq: int
    executed: Command
    ends_after: int  # backend.periods() at which its period is over
    deadline: float  # arrival + max_s


class RobotServer:
    """One robot on the protocol: handshake, commands, telemetry, watchdog, refusals, clamping.

    Args:
        backend: the robot's motors and sensors.
        host, port: where to listen (port 0: a free port, see ``address``).
        watchdog_s: the robot stops this long after the last valid message from its controller.
        state_hz: telemetry to every client, this many times a second.
        clock: monotonic seconds; the messages' ``t`` and every deadline.
    """

    def __init__(self, backend: MotorBackend, *, host: str = "127.0.0.1", port: int = 0, watchdog_s: float = 0.5,
                 state_hz: float = 10.0, clock: Callable[[], float] = time.monotonic):  # fmt: skip
        if not (math.isfinite(watchdog_s) and watchdog_s > 0 and math.isfinite(state_hz) and state_hz > 0):
            raise ValueError(f"watchdog_s and state_hz must be > 0, got {watchdog_s} and {state_hz}")
        self.backend = backend
        self._host, self._port = host, port
        self.watchdog_s = watchdog_s
        self.state_hz = state_hz
        self._clock = clock
        self.session = secrets.token_hex(4)
        self._lock = threading.Lock()  # the loop's state, against status() from other threads
        self._selector = selectors.DefaultSelector()
        self._listener: socket.socket | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._connections: dict[socket.socket, _Connection] = {}
        self._controller: _Connection | None = None
        self._pending: _PendingAct | None = None
        self._seq_exec: int | None = None
        self._last_act: str | None = None
        self._armed = False  # an act is in force: the watchdog watches
        self._heard_controller = 0.0  # last valid message from the controller
        self._watchdog_fault = False
        self._estop = False
        self._trips = self._clamped = self._refused = 0
        self._feedback: RobotFeedback | None = None
        self._next_state = 0.0
        self._handlers = {
            Op.HELLO: self._on_second_hello, Op.ACT: self._on_act, Op.STOP: self._on_stop, Op.ESTOP: self._on_estop,
            Op.CLEAR: self._on_clear, Op.BYE: self._on_bye, Op.PING: self._on_ping, Op.PONG: self._on_pong,
        }  # fmt: skip

    # -- the face ---------------------------------------------------------------------------

    def start(self) -> None:
        """Bind, stop the robot (it starts stopped) and serve in a daemon thread."""
        family = socket.AF_INET6 if ":" in self._host else socket.AF_INET
        listener = socket.socket(family, socket.SOCK_STREAM)
        try:
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind((self._host, self._port))
            listener.listen(16)
            listener.setblocking(False)
        except OSError:
            listener.close()
            raise
        self._listener = listener
        self._address = listener.getsockname()[:2]
        self.backend.stop()
        self._feedback = self.backend.read()
        self._next_state = self._clock()
        self._selector.register(listener, selectors.EVENT_READ, "listener")
        self._wake_r.setblocking(False)
        self._selector.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._thread = threading.Thread(target=self._serve, name=f"robot-server-{self.backend.name}", daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        """The host and port it listens on."""
        assert self._listener is not None, "start() first"
        return self._address

    def status(self) -> RobotStatus:
        """A snapshot of what the server is doing."""
        with self._lock:
            feedback = self._feedback
            return RobotStatus(
                self.backend.name, self.backend.kind, self.address, self._controller.client if self._controller else None,
                sum(c.role == Role.OBSERVE for c in self._connections.values()), feedback.phase, self._last_act,
                feedback.force_on_box, self._trips, self._clamped, self._refused, self._estop,
            )  # fmt: skip

    def close(self) -> None:
        """Stop the robot, close every connection and the port, join the thread."""
        self._stopping = True
        if self._thread is not None:
            try:
                self._wake_w.send(b"x")
            except OSError:
                pass
            self._thread.join(timeout=10.0)
            self._thread = None
        with self._lock:
            for connection in list(self._connections.values()):
                self._drop(connection)
            if self._listener is not None:
                self.backend.stop()
        self._selector.close()
        for sock in (self._listener, self._wake_r, self._wake_w):
            if sock is not None:
                sock.close()

    # -- the loop ---------------------------------------------------------------------------

    def _serve(self) -> None:
        while not self._stopping:
            for key, events in self._selector.select(timeout=TICK_S):
                with self._lock:
                    if key.data == "listener":
                        self._accept()
                    elif key.data == "wake":
                        self._wake_r.recv(64)
                    elif (connection := self._connections.get(key.fileobj)) is not None:
                        if events & selectors.EVENT_READ:
                            self._read(connection)
                        if events & selectors.EVENT_WRITE and connection.sock in self._connections:
                            self._flush(connection)
            with self._lock:
                self._tick(self._clock())

    def _accept(self) -> None:
        try:
            sock, peer = self._listener.accept()
        except (BlockingIOError, InterruptedError, ConnectionAbortedError):
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        connection = _Connection(sock, f"{peer[0]}:{peer[1]}", self._clock())
        self._connections[sock] = connection
        self._selector.register(sock, selectors.EVENT_READ, "client")
        if len(self._connections) > MAX_CONNECTIONS:
            self._refuse(connection, ProtocolError(Code.ORDER, f"this robot has {MAX_CONNECTIONS} connections open already"), final=True)

    def _read(self, connection: _Connection) -> None:
        if connection.closing_since is not None:
            return
        try:
            data = connection.sock.recv(MAX_LINE)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(connection)
            return
        now = self._clock()
        connection.heard = now
        connection.inbox += data
        while connection.closing_since is None and connection.sock in self._connections:
            end = connection.inbox.find(b"\n")
            if end < 0:
                break
            line = bytes(connection.inbox[: end + 1])
            del connection.inbox[: end + 1]
            self._receive(connection, line, now)
        if len(connection.inbox) >= MAX_LINE and connection.closing_since is None:
            # no newline within a message's size: the robot does not read on to find one
            self._refuse(connection, ProtocolError(Code.FRAME, f"no end of line within {MAX_LINE:,} bytes"), final=True)

    def _tick(self, now: float) -> None:
        if self._pending is not None:
            self._end_act_if_over(now)
        if self._armed and self._controller is not None and now - self._heard_controller > self.watchdog_s:
            self._trip()
        for connection in list(self._connections.values()):
            if connection.closing_since is not None:
                if not connection.outbox or now - connection.closing_since > CLOSE_GRACE_S:
                    self._drop(connection)
            elif now - connection.heard > IDLE_S:
                self._refuse(connection, ProtocolError(Code.SILENT, f"nothing heard for {IDLE_S} s"), final=True)
        if now >= self._next_state:
            self._next_state = max(self._next_state + 1.0 / self.state_hz, now)
            self._feedback = self.backend.read()
            state = self._state()
            for connection in self._welcomed():
                self._send(connection, Op.STATE, state)
        for connection in self._welcomed():
            if now - connection.sent >= PING_AFTER_S:
                self._send(connection, Op.PING, {})

    # -- messages in ------------------------------------------------------------------------

    def _receive(self, connection: _Connection, line: bytes, now: float) -> None:
        try:
            message = parse(line)
            if connection.role is None:
                self._on_hello(connection, message)
                return
            if message["seq"] <= connection.last_seq:
                raise ProtocolError(Code.ORDER, f"seq: {message['seq']} after {connection.last_seq}: it must increase", message["seq"])
            connection.last_seq = message["seq"]
            delay = now - message["t"]
            connection.min_delay = delay if connection.min_delay is None else min(connection.min_delay, delay)
            handler = self._handlers.get(message["op"])
            if handler is None or (connection.role == Role.OBSERVE and message["op"] not in (Op.PING, Op.PONG, Op.BYE)):
                raise ProtocolError(Code.ORDER, f"{message['op']}: not a message a robot takes from {'an observer' if connection.role == Role.OBSERVE else 'a client'}", message["seq"])
            handler(connection, message, now)
            if connection is self._controller:
                self._heard_controller = now
        except ProtocolError as error:
            self._refuse(connection, error, final=connection.role is None)  # a failed handshake ends the connection

    def _on_hello(self, connection: _Connection, message: dict) -> None:
        if message["op"] != Op.HELLO:
            raise ProtocolError(Code.ORDER, f"{message['op']} before hello: a client speaks hello first", message["seq"])
        connection.last_seq = message["seq"]
        hello = hello_of(message)
        if hello.role == Role.CONTROL and self._controller is not None:
            self._send(connection, Op.BUSY, {"holder": self._controller.client}, re=message["seq"])
            connection.closing_since = self._clock()
            return
        if hello.role == Role.OBSERVE and sum(c.role == Role.OBSERVE for c in self._connections.values()) >= MAX_OBSERVERS:
            self._send(connection, Op.BUSY, {"holder": f"{MAX_OBSERVERS} observers"}, re=message["seq"])
            connection.closing_since = self._clock()
            return
        connection.role, connection.client = hello.role, hello.client
        connection.min_delay = self._clock() - message["t"]
        if hello.role == Role.CONTROL:
            self._controller = connection
            self._heard_controller = self._clock()
        backend = self.backend
        self._send(connection, Op.WELCOME, {
            "proto": PROTO, "robot": backend.name, "kind": backend.kind, "caps": backend.caps.to_wire(), "watchdog_s": self.watchdog_s,
            "period_s": backend.period_s, "state_hz": self.state_hz, "session": self.session,
        }, re=message["seq"])  # fmt: skip
        self._send(connection, Op.STATE, self._state())

    def _on_second_hello(self, connection: _Connection, message: dict, now: float) -> None:
        raise ProtocolError(Code.ORDER, "hello: this connection said hello already", message["seq"])

    def _on_act(self, connection: _Connection, message: dict, now: float) -> None:
        re = message["seq"]
        try:
            act = act_of(message)
            if self._estop:
                raise ProtocolError(Code.ESTOP, "the e-stop is latched: clear it first", re)
            late = now - message["t"] - connection.min_delay
            if late > act.max_s:
                raise ProtocolError(Code.STALE, f"arrived {late:.3f} s late, over its max_s {act.max_s}", re)
        except ProtocolError as error:
            self._refused += 1
            self._halt(f"{error.code}: a refused act")
            self._send(connection, Op.DONE, self._done(re, False, f"{error.code}: {error.reason}", STOPPED))
            return
        self._end_pending(True, "")
        executed = self.backend.caps.clamp(act.command)
        if executed != act.command:
            self._clamped += 1
        self.backend.execute(executed)
        # the first period that begins after the act arrived ends one period later
        ends_after = self.backend.periods() + (2 if self.backend.period_running() else 1)
        self._pending = _PendingAct(connection, re, executed, ends_after, now + act.max_s)
        self._seq_exec, self._last_act = re, str(act_params(executed)[0])
        self._armed, self._watchdog_fault = True, False

    def _on_stop(self, connection: _Connection, message: dict, now: float) -> None:
        self._halt("stop: a stop arrived")
        self._send(connection, Op.DONE, self._done(message["seq"], True, "", STOPPED))

    def _on_estop(self, connection: _Connection, message: dict, now: float) -> None:
        self._estop = True
        self._halt("estop: an e-stop arrived")
        self._send(connection, Op.DONE, self._done(message["seq"], True, "", STOPPED))

    def _on_clear(self, connection: _Connection, message: dict, now: float) -> None:
        self._estop = False
        self._send(connection, Op.DONE, self._done(message["seq"], True, "", STOPPED))

    def _on_bye(self, connection: _Connection, message: dict, now: float) -> None:
        if connection is self._controller:
            self._halt("bye: the controller left")  # a goodbye, not a trip
        self._drop(connection)

    def _on_ping(self, connection: _Connection, message: dict, now: float) -> None:
        self._send(connection, Op.PONG, {}, re=message["seq"])

    def _on_pong(self, connection: _Connection, message: dict, now: float) -> None:
        """Nothing to do: a pong is a sign of life, which the caller records."""

    def _refuse(self, connection: _Connection, error: ProtocolError, *, final: bool = False) -> None:
        """Tell the client why its message was refused; the robot holds if it came from the controller."""
        self._refused += 1
        if connection is self._controller:
            self._halt(f"{error.code}: a refused message")
        fields = {"code": str(error.code), "reason": error.reason}
        self._send(connection, Op.ERROR, fields, re=error.re)
        if final:
            connection.closing_since = self._clock()

    # -- the robot --------------------------------------------------------------------------

    def _halt(self, why: str) -> None:
        """Stop the robot: zero force, hold where it is; the act in force ends, cut short."""
        self._end_pending(False, why)
        self.backend.stop()
        self._armed = False

    def _trip(self) -> None:
        self._trips += 1
        self._watchdog_fault = True
        self._halt(f"watchdog: nothing from the controller for {self.watchdog_s} s")

    def _end_act_if_over(self, now: float) -> None:
        pending = self._pending
        over = self.backend.periods() >= pending.ends_after
        if over and isinstance(pending.executed, SweepCommand) and self.backend.period_running():
            # A sweep runs on until the sweeper is back where periods run on their own. A lockstep
            # back end runs no period until its acts are in: there the sweep's act ends with its
            # period, as a step does in the simulator, or no robot would be given its next act.
            over = self.backend.read().sweep_done
        if over or now >= pending.deadline:
            self._end_pending(True, "")

    def _end_pending(self, ok: bool, reason: str) -> None:
        pending, self._pending = self._pending, None
        if pending is not None and pending.connection.sock in self._connections:
            self._send(pending.connection, Op.DONE, self._done(pending.seq, ok, reason, pending.executed))

    def _done(self, re: int, ok: bool, reason: str, executed: Command) -> dict:
        self._feedback = self.backend.read()
        primitive, params = act_params(executed)
        return {"re": re, "ok": ok, "reason": reason, "executed": {"primitive": str(primitive), "params": params}, "feedback": feedback_to_wire(self._feedback)}

    def _state(self) -> dict:
        feedback = self._feedback
        return {
            "seq_exec": self._seq_exec, "phase": str(feedback.phase), "force_on_box": list(feedback.force_on_box),
            "position": list(feedback.position), "faults": ["watchdog"] if self._watchdog_fault else [],
            "clamped": self._clamped, "estop": self._estop, "trips": self._trips,
        }  # fmt: skip

    # -- messages out -----------------------------------------------------------------------

    def _welcomed(self) -> list[_Connection]:
        return [c for c in self._connections.values() if c.role is not None and c.closing_since is None]

    def _send(self, connection: _Connection, op: Op, fields: dict, re: int | None = None) -> None:
        message = {"op": str(op), "seq": connection.seq, "t": self._clock()}
        if re is not None:
            message["re"] = re
        message.update(fields)
        connection.seq += 1
        connection.outbox += encode(message)
        connection.sent = self._clock()
        if len(connection.outbox) > MAX_PENDING:
            # it does not read: no last word would reach it
            self._drop(connection)
            return
        self._flush(connection)

    def _flush(self, connection: _Connection) -> None:
        try:
            sent = connection.sock.send(connection.outbox) if connection.outbox else 0
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError:
            self._drop(connection)
            return
        del connection.outbox[:sent]
        events = selectors.EVENT_READ | (selectors.EVENT_WRITE if connection.outbox else 0)
        if self._selector.get_key(connection.sock).events != events:
            self._selector.modify(connection.sock, events, "client")

    def _drop(self, connection: _Connection) -> None:
        """Close a connection; the controller's closing stops the robot at once."""
        if self._connections.pop(connection.sock, None) is None:
            return
        if connection is self._controller:
            self._controller = None
            if self._armed:
                self._trip()
            else:
                self._halt("the controller left")
        try:
            self._selector.unregister(connection.sock)
        except (KeyError, ValueError):
            pass
        connection.sock.close()
