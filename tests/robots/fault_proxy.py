"""A TCP proxy between a coordinator and a robot that makes the network worse, on purpose.

``FaultProxy(target_host, target_port)`` listens on 127.0.0.1:0 and forwards each connection
line by line, both ways, adding a delay, a jitter drawn from an explicit ``np.random.Generator``,
optionally the loss of whole lines, and cuts: ``cut(seconds)`` drops every connection and
refuses new ones for that long. Lines keep their order, as TCP would. Each direction of each
connection has a reader thread and a writer thread, all daemons, stopped and joined by ``close()``.
"""

from __future__ import annotations

import heapq
import socket
import threading
import time

import numpy as np

MAX_BUFFER = 1 << 20  # bytes without a newline a direction holds before it passes them on as they are


class _Pipe:
    """One direction of one connection: lines read from ``source``, written to ``sink`` when due."""

    def __init__(self, proxy: FaultProxy, source: socket.socket, sink: socket.socket, name: str):
        self.proxy, self.source, self.sink = proxy, source, sink
        self.queue: list[tuple[float, int, bytes]] = []
        self.ready = threading.Condition()
        self.count = 0
        self.last_due = 0.0
        self.ended = False
        self.threads = [
            threading.Thread(target=self._read, name=f"proxy-read-{name}", daemon=True),
            threading.Thread(target=self._write, name=f"proxy-write-{name}", daemon=True),
        ]
        for thread in self.threads:
            thread.start()

    def _read(self) -> None:
        buffer = bytearray()
        try:
            while data := self.source.recv(65536):
                buffer += data
                while (end := buffer.find(b"\n")) >= 0 or len(buffer) > MAX_BUFFER:
                    cut = end + 1 if end >= 0 else len(buffer)
                    self._queue(bytes(buffer[:cut]))
                    del buffer[:cut]
        except OSError:
            pass
        self._queue(b"")  # the end: the writer closes its side

    def _queue(self, line: bytes) -> None:
        delay, lost = self.proxy._draw()
        if lost and line:
            return
        with self.ready:
            # in order, like TCP: never before the line ahead of it
            self.last_due = max(self.last_due, time.monotonic() + delay)
            heapq.heappush(self.queue, (self.last_due, self.count, line))
            self.count += 1
            self.ready.notify()

    def _write(self) -> None:
        while True:
            with self.ready:
                while not self.queue or self.queue[0][0] > time.monotonic():
                    self.ready.wait(None if not self.queue else self.queue[0][0] - time.monotonic())
                _, _, line = heapq.heappop(self.queue)
            if not line:
                break
            try:
                self.sink.sendall(line)
            except OSError:
                break
        self.proxy._end(self)

    def join(self) -> None:
        for thread in self.threads:
            thread.join(timeout=5.0)


class FaultProxy:
    """A line-by-line TCP proxy with delay, jitter, line loss and cuts.

    Args:
        target_host, target_port: the robot server.
        delay_s: added to every line, each way.
        jitter_s: a further uniform delay in [0, jitter_s), drawn from ``rng``.
        loss: the probability that a line is dropped.
        rng: the generator of jitter and loss (default: seeded 0).
    """

    def __init__(self, target_host: str, target_port: int, *, delay_s: float = 0.0, jitter_s: float = 0.0, loss: float = 0.0,
                 rng: np.random.Generator | None = None):  # fmt: skip
        self.target = (target_host, target_port)
        self.delay_s, self.jitter_s, self.loss = delay_s, jitter_s, loss
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._lock = threading.Lock()
        self._cut_until = 0.0
        self._pairs: list[tuple[socket.socket, socket.socket, _Pipe, _Pipe]] = []
        self._done_pipes: list[_Pipe] = []
        self._closed = False
        self._listener = socket.create_server(("127.0.0.1", 0))
        self._listener.settimeout(0.05)
        self.accepted = 0
        self._thread = threading.Thread(target=self._accept, name="proxy-accept", daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        return self._listener.getsockname()[:2]

    def cut(self, seconds: float) -> None:
        """Drop every connection now and refuse new ones for ``seconds``."""
        with self._lock:
            self._cut_until = time.monotonic() + seconds
            pairs, self._pairs = self._pairs, []
        for client, server, *_ in pairs:
            _shut(client)
            _shut(server)

    def close(self) -> None:
        """Close every connection and the port; join every thread."""
        self._closed = True
        self._thread.join(timeout=5.0)
        self.cut(0.0)
        self._listener.close()
        with self._lock:
            pipes = list(self._done_pipes)
        for pipe in pipes:
            pipe.join()

    def _draw(self) -> tuple[float, bool]:
        with self._lock:
            jitter = self.jitter_s * self._rng.random() if self.jitter_s > 0 else 0.0
            lost = self.loss > 0 and self._rng.random() < self.loss
        return self.delay_s + jitter, lost

    def _accept(self) -> None:
        while not self._closed:
            try:
                client, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if time.monotonic() < self._cut_until:
                client.close()  # refused while cut
                continue
            try:
                server = socket.create_connection(self.target, timeout=2.0)
            except OSError:
                client.close()
                continue
            client.settimeout(None)
            server.settimeout(None)
            for sock in (client, server):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.accepted += 1
            up = _Pipe(self, client, server, f"up-{self.accepted}")
            down = _Pipe(self, server, client, f"down-{self.accepted}")
            with self._lock:
                self._pairs.append((client, server, up, down))
                self._done_pipes += [up, down]

    def _end(self, pipe: _Pipe) -> None:
        """One direction ended: the whole connection goes, as a cut would take it."""
        with self._lock:
            pairs = [p for p in self._pairs if pipe in p[2:]]
            self._pairs = [p for p in self._pairs if pipe not in p[2:]]
        for client, server, *_ in pairs:
            _shut(client)
            _shut(server)


def _shut(sock: socket.socket) -> None:
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    sock.close()
