"""A bare protocol client for the wire's tests: real sockets, the messages as dicts."""

from __future__ import annotations

import json
import socket
import struct
import time

from pushlab.robots.protocol import PROTO

QUIET = ("state", "ping", "pong")  # telemetry and keep-alives, skipped by ``reply``


class WireClient:
    """One connection to a robot server; ``send`` numbers messages, ``reply`` waits for the next answer."""

    def __init__(self, address: tuple[str, int]):
        self.sock = socket.create_connection(address, timeout=5.0)
        self.seq = 0
        self.buffer = b""
        self.seen: list[dict] = []  # every message received

    def send(self, op: str, **fields) -> int:
        seq = self.seq
        self.seq += 1
        self.raw(json.dumps({"op": op, "seq": seq, "t": time.monotonic(), **fields}).encode() + b"\n")
        return seq

    def raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def hello(self, role: str = "control", client: str = "tester") -> dict:
        self.send("hello", proto=PROTO, client=client, role=role)
        return self.reply()

    def next(self, deadline_s: float = 5.0) -> dict | None:
        """The next message, or None when the robot closed the connection."""
        end = time.monotonic() + deadline_s
        while b"\n" not in self.buffer:
            left = end - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no message within {deadline_s} s; seen {[m['op'] for m in self.seen[-5:]]}")
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(65536)
            except ConnectionResetError:
                data = b""
            if not data:
                return None
            self.buffer += data
        line, self.buffer = self.buffer.split(b"\n", 1)
        message = json.loads(line)
        self.seen.append(message)
        return message

    def reply(self, deadline_s: float = 5.0) -> dict | None:
        """The next message that is not telemetry or a keep-alive (None: closed)."""
        while (message := self.next(deadline_s)) is not None and message["op"] in QUIET:
            pass
        return message

    def wait_for(self, predicate, deadline_s: float = 5.0) -> dict:
        end = time.monotonic() + deadline_s
        while time.monotonic() < end:
            message = self.next(end - time.monotonic())
            assert message is not None, "the robot closed the connection"
            if predicate(message):
                return message
        raise TimeoutError(f"no such message within {deadline_s} s")

    def close(self, abrupt: bool = False) -> None:
        if abrupt:  # a reset, as a killed process's socket would give: no goodbye
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        self.sock.close()


def wait_until(condition, deadline_s: float = 10.0) -> float:
    """Seconds until ``condition()`` held (it is polled; AssertionError past the deadline)."""
    start = time.monotonic()
    while not condition():
        assert time.monotonic() - start < deadline_s, f"not within {deadline_s} s"
        time.sleep(0.002)
    return time.monotonic() - start
