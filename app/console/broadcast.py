"""What viser sends every browser, encoded once for all of them.

viser 1.1 gives each browser its own producer task over the server's broadcast buffer, and each
producer encodes the window of messages it takes (every message walked into a dict, msgpack,
zstd) for its browser alone: fifty browsers, fifty encodings of the same scene update, all
on viser's event loop and under the interpreter lock the lab's runner needs. That per-browser
encoding was most of what fifty browsers cost the lab (bench/bench_console.py).

``share_encoding(server)`` replaces viser's producer with one that keeps the last windows it
encoded for that server's broadcast buffer: a browser whose window holds the same messages as
one encoded a moment ago (browsers that keep up take the same windows) sends those bytes. A
browser's own messages (its panel) and other servers' broadcasts are encoded as viser does.
The bytes are viser's wire format exactly (``_encode_window``); an encoding is shared only
while it is fresh (``FRESH_S``), since the browser paces its drawing by the window's timestamp.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import msgspec.msgpack  # msgspec and zstandard: what viser 1.1 encodes with (its own dependencies)
import viser
import zstandard
from viser.infra import _infra
from viser.infra._async_message_buffer import AsyncMessageBuffer
from viser.infra._messages import Message

KEPT_WINDOWS = 16  # the windows kept; a browser further behind than these has its windows encoded anew
FRESH_S = 0.25  # s: an encoding older than this is not shared (its timestamp paces the browser's drawing)
_SHARED = "_pushlab_shared_windows"  # the attribute of a broadcast buffer that holds its encoded windows

_viser_producer = _infra._message_producer
_install_lock = threading.Lock()


@dataclass(frozen=True)
class _Encoded:
    """One window as sent: its messages (held, so that their ids name no other message while
    it is kept), its bytes and when they were encoded."""

    messages: tuple[Message, ...]
    data: bytes
    at: float


class SharedWindows:
    """The last windows encoded for one broadcast buffer, by the ids of their messages.
    Used from viser's event loop only (every producer of a server runs there)."""

    def __init__(self, kept: int = KEPT_WINDOWS, fresh_s: float = FRESH_S, clock=time.perf_counter):
        self.kept, self.fresh_s, self._clock = kept, fresh_s, clock
        self._windows: OrderedDict[tuple[int, ...], _Encoded] = OrderedDict()
        self._zstd = zstandard.ZstdCompressor(level=1)
        self.encoded = self.shared = 0  # windows encoded, and sent again from an encoding

    def encode(self, window) -> bytes:
        """The bytes of ``window`` (a sequence of messages): those of the same window encoded
        within ``fresh_s``, or a new encoding."""
        key, now = tuple(map(id, window)), self._clock()
        found = self._windows.get(key)
        if found is not None and now - found.at <= self.fresh_s:
            self.shared += 1
            return found.data
        data = _encode_window(window, self._zstd)
        self.encoded += 1
        self._windows[key] = _Encoded(tuple(window), data, now)
        self._windows.move_to_end(key)
        while len(self._windows) > self.kept:
            self._windows.popitem(last=False)
        return data


def _encode_window(window, zstd: zstandard.ZstdCompressor) -> bytes:
    """A window of messages in viser 1.1's wire format (``viser.infra._infra._message_producer``):
    zstd-compressed msgpack with the numpy arrays after it, each 8-byte aligned."""
    binary_buffers: list = []
    serialized = tuple(message.as_serializable_dict(binary_buffers) for message in window)
    inner = msgspec.msgpack.encode(
        {"messages": serialized, "timestampSec": time.perf_counter(), "binaryBufferLengths": tuple(b.nbytes for b in binary_buffers)}
    )
    compressed = zstd.compress(inner)
    parts = [len(inner).to_bytes(8, "little"), len(compressed).to_bytes(8, "little"), compressed]
    _infra._append_aligned_buffers(parts, binary_buffers, 16 + len(compressed))
    return b"".join(parts)


async def _producer(websocket, buffer: AsyncMessageBuffer, client_id: int, backlog_done_message: Message | None = None) -> None:
    """viser's producer (windows of ``buffer`` sent to one browser), with the encodings of a
    shared broadcast buffer's windows shared."""
    shared: SharedWindows | None = getattr(buffer, _SHARED, None)
    if shared is None:
        await _viser_producer(websocket, buffer, client_id, backlog_done_message)
        return
    windows = buffer.window_generator(client_id, backlog_done_message=backlog_done_message)
    try:
        while not buffer.done:
            try:
                window = await windows.__anext__()
            except StopAsyncIteration:
                break
            await websocket.send(shared.encode(window))
    finally:
        await windows.aclose()  # as viser does: the generator's cleanup runs now, not at a later collection


def share_encoding(server: viser.ViserServer) -> SharedWindows:
    """Encode ``server``'s broadcast windows once for all its browsers (call before any connects)."""
    buffer = server._websock_server.get_message_buffer()
    with _install_lock:
        if _infra._message_producer is not _producer:
            _infra._message_producer = _producer
        shared = getattr(buffer, _SHARED, None)
        if shared is None:
            shared = SharedWindows()
            setattr(buffer, _SHARED, shared)
    return shared
