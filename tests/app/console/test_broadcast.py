"""The console's broadcast windows, encoded once for every browser: viser's wire format, the
same bytes for the same window while they are fresh, and real browsers that get the scene."""

from __future__ import annotations

import asyncio
import threading

import msgspec
import numpy as np
import zstandard
from viser import _messages
from viser.infra._async_message_buffer import AsyncMessageBuffer

from pushlab.app.console import broadcast
from pushlab.app.console import commands as cmd
from pushlab.app.console.broadcast import SharedWindows
from tests.app.console.test_console_security import CAMERA, encode, make_console, open_socket, wait_for


def scene_update(name: str, k: float) -> _messages.SceneNodeUpdateMessage:
    """A scene node's points: a message with an array, sent after the msgpack part."""
    return _messages.SceneNodeUpdateMessage(name, {"points": np.full((2, 2, 3), k, np.float32), "visible": True})


def decoded(data: bytes) -> tuple[dict, bytes]:
    """A window as the browser reads it: its msgpack part and the arrays' bytes after it (from
    the first 8-byte boundary after the msgpack part)."""
    inner_size, compressed_size = int.from_bytes(data[:8], "little"), int.from_bytes(data[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[16 : 16 + compressed_size], max_output_size=inner_size)
    arrays_at = -(-(16 + compressed_size) // 8) * 8
    return msgspec.msgpack.decode(inner), data[arrays_at:]


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def viser_window(messages) -> bytes:
    """What viser's own producer sends for one window of ``messages``."""

    async def produce() -> bytes:
        buffer = AsyncMessageBuffer(asyncio.get_running_loop(), persistent_messages=True)
        for message in messages:
            buffer.push(message)
        sent: list[bytes] = []

        class Socket:
            async def send(self, data: bytes) -> None:
                sent.append(data)
                buffer.set_done()

        await asyncio.wait_for(broadcast._viser_producer(Socket(), buffer, 0), timeout=10)
        return sent[0]

    return asyncio.run(produce())


def test_a_window_is_encoded_as_viser_encodes_it():
    window = [scene_update("/world/trail", 1.0), _messages.RemoveSceneNodeMessage("/world/obstacles/3"), scene_update("/world/head", 2.0)]
    ours, theirs = decoded(SharedWindows().encode(window)), decoded(viser_window(window))
    assert ours[1] == theirs[1] and len(ours[1]) == 2 * 48  # both arrays, the second aligned as viser aligns it
    ours[0].pop("timestampSec"), theirs[0].pop("timestampSec")
    assert ours[0] == theirs[0] and len(ours[0]["messages"]) == 3


def test_the_same_window_is_encoded_once_while_fresh():
    clock = Clock()
    shared = SharedWindows(kept=2, fresh_s=0.25, clock=clock)
    first, second = [scene_update("/a", 1.0)], [scene_update("/a", 1.0), scene_update("/b", 2.0)]
    data = shared.encode(first)
    assert shared.encode(list(first)) is data and (shared.encoded, shared.shared) == (1, 1)
    other = shared.encode(second)  # other messages (equal or not): another window
    assert other != data and (shared.encoded, shared.shared) == (2, 1)
    clock.now = 0.3  # stale: its timestamp would tell the browser the window is older than it is
    assert shared.encode(first) is not data and shared.encoded == 3
    shared.encode([scene_update("/c", 3.0)])  # a third window: the oldest kept (``second``) goes
    assert shared.encode(second) is not other and (shared.encoded, shared.shared) == (5, 1)


def test_browsers_get_the_scene_from_one_encoding(tmp_path):
    console = make_console(tmp_path)
    seen: list[set[str]] = [set(), set()]
    sockets = [open_socket(console) for _ in seen]
    try:
        for ws, names in zip(sockets, seen):
            threading.Thread(target=read, args=(ws, names), daemon=True).start()
            ws.send(encode(CAMERA))
        wait_for(lambda: len(console.panels) == 2, "both browsers")
        shared_before = console.shared_windows.shared
        console.runner.submit(cmd.Run(None))
        wait_for(lambda: all("/world/label" in names for names in seen) and console.shared_windows.shared > shared_before, "the label, sent once for both")
    finally:
        for ws in sockets:
            ws.close()
        console.stop()


def read(ws, names: set[str]) -> None:
    """The names of the scene nodes the server updates, as long as the connection lasts."""
    try:
        for data in ws:
            for message in decoded(data)[0]["messages"]:
                if message.get("type") == "SceneNodeUpdateMessage":
                    names.add(message["name"])
    except Exception:  # noqa: BLE001 - the connection closed, however it did
        pass
