"""What a browser can take home: the session's rounds as CSV, and the scene as a PNG as that
browser draws it. Both are read-only, so a watcher may export too."""

from __future__ import annotations

import threading

import cv2
import viser

from .snapshot import Snapshot
from ...core.files import csv_bytes

RENDER_TIMEOUT = 30.0  # s: software WebGL is slow, but a frame comes well within this


ROUND_COLUMNS = ("round", "steps", "total_reward", "reward_per_step", "started_untrained")


def round_row(number: int, steps: int, reward: float, untrained: bool) -> list:
    """A finished round as the rounds' CSV files have it (numbered from 1, as the Rounds tab)."""
    return [number, steps, f"{reward:.6f}", f"{reward / max(steps, 1):.6f}", int(untrained)]


def rounds_csv(snap: Snapshot) -> bytes:
    """One row per finished round of this run that the console keeps (the last
    ``rounds.HISTORY_ROUNDS``; the session's own rounds.csv on disk has every one)."""
    rounds = snap.rounds
    rows = zip(rounds.steps, rounds.rewards, rounds.untrained)
    return csv_bytes([list(ROUND_COLUMNS), *(round_row(i, *row) for i, row in enumerate(rows, start=rounds.first))])


def send_scene_png(client: viser.ClientHandle, on_failure) -> None:
    """Ask ``client`` for a render of its view and send it back as ``scene.png``; in a thread of
    its own, since the render arrives on the event loop that a callback would block.
    ``on_failure(reason)`` when the browser sends no frame."""

    def render() -> None:
        try:
            width, height = client.camera.image_width, client.camera.image_height
            image = client.get_render(height=height, width=width, transport_format="png", timeout=RENDER_TIMEOUT)
        except (AssertionError, TimeoutError) as error:  # no camera reported yet, or no frame in time
            on_failure(f"the browser sent no picture ({type(error).__name__})")
            return
        ok, png = cv2.imencode(".png", cv2.cvtColor(image[..., :3], cv2.COLOR_RGB2BGR))
        if ok:
            client.send_file_download("scene.png", png.tobytes(), save_immediately=True)

    threading.Thread(target=render, name="pushlab-scene-png", daemon=True).start()
