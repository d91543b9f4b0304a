"""A recording as frames, written as a GIF or an MP4 for slides and reports (`pushlab replay`).

Each frame is one recorded decision step: the scene as that step ended (the box, the robots
as discs, every obstacle where it then was, from ``robots/recording.py``) rendered by the
simulator's overhead camera with the recording's own vision profile, then, for an audience,
the arena's walls and the goal zone (in the console's colours), the box's path through the
round so far, the robots' names (an arm's base and its line to the end effector too) and a
caption drawn on top. The camera itself is left as vision uses it; only its degradations are off
(no noise, blur, uneven light or tilt): slides want the floor sharp and true, and without
noise no random draw enters at all, so the same recording gives the same bytes.

Both files are written from one pass over the frames into a scratch folder, then moved into
place together (``core.files.write_atomically``): an error or Ctrl-C on the way leaves no file.
The GIF is written a frame at a time, only the part that changed since the last frame, with
one palette for the whole film (the marker colours and their blends), so memory stays that
of one frame however long the recording.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np
from PIL import GifImagePlugin, Image

from .console.scene import GOAL, WALL
from .recorded import RecordedRun
from ..core.errors import InputError
from ..core.files import write_atomically
from ..core.schema import ConfigError
from ..core.world import Box, WorldView
from ..robots.recording import RecordingError, obstacles_at
from ..robots.scenario import ARM, ROBOT_RADIUS
from ..vision.profile import load_profile
from ..vision.virtual_camera import Scene, VirtualCamera

BANNER_BGR, TEXT_BGR, BANNER_OPACITY = (45, 45, 45), (255, 255, 255), 5 / 7  # the palette's shades are sevenths
GOAL_BGR = GOAL[::-1]  # the console's goal and walls: a film and the console read alike
WALL_BGR = PATH_BGR = NAME_BGR = WALL[::-1]  # one grey for the lines and names: the GIF's palette holds 256 colours
MECHANISMS = ("RL", "GA")  # the recording's mechanism codes
BLEND_LEVELS = 6  # shades between any two of the film's colours, for the edges: 9 colours, 225 in all


class Replay(RecordedRun):
    """The recording at ``path``, as the camera films it."""

    def __init__(self, path: str | Path):
        super().__init__(path)
        try:
            profile = load_profile(self.config.vision_profile)
        except ConfigError as err:
            raise RecordingError(f"{path}: the vision profile its config names: {err}") from None
        self.markers = profile.markers
        clean = dataclasses.replace(profile.virtual_camera, noise_sigma=0.0, blur_sigma=0.0, gain=1.0, gradient=0.0, tilt_deg=0.0)
        # Scenes are handed to ``render`` one by one; the camera's live source, clock and noise
        # stream are never read (no noise is drawn), but it takes them.
        self.camera = VirtualCamera(lambda: self.scene(0), self.markers, clean, np.random.default_rng(0), clock=lambda: 0.0)
        arena = self.scenario.arena
        self._to_pixels = self.camera.calibration(arena.width, arena.height).to_pixels

    def scene(self, row: int) -> Scene:
        """What the camera sees as step ``row`` ended."""
        s = self.scenario
        x, y, angle = (float(v) for v in self.arrays["box"][row])
        box = Box(x, y, angle, s.box.width, s.box.height)
        view = WorldView(s.arena.width, s.arena.height, box, s.goal.x, s.goal.y, obstacles_at(self.arrays, row))
        # Every robot kind is a disc of the one radius (robots/world.py); an arm's is its end effector.
        return Scene(view, tuple((float(rx), float(ry), ROBOT_RADIUS) for rx, ry, _ in self.arrays["robots"][row]))

    def frame(self, row: int) -> np.ndarray:
        """Step ``row`` as the camera renders it, with the overlay for an audience (BGR)."""
        image = self.camera.render(self.scene(row))
        self._draw_overlay(image, row)
        return image

    def _draw_overlay(self, image: np.ndarray, row: int) -> None:
        a, s = self.arrays, self.scenario
        width = image.shape[1]
        thick = 1 + width // 800
        font = 0.45 + 0.15 * width / 950
        unit = float(np.linalg.norm(self._to_pixels([[1.0, 0.0]]) - self._to_pixels([[0.0, 0.0]])))
        # The walls on the arena's edges; the frame ends there, so half of each line is in it.
        corners = self._to_pixels([[0.0, 0.0], [s.arena.width, s.arena.height]])
        cv2.rectangle(image, _px(corners[0]), _px(corners[1]), WALL_BGR, 2 * (thick + 1))
        goal = self._to_pixels([[s.goal.x, s.goal.y]])[0]
        cv2.circle(image, _px(goal), max(3, round(s.goal.tolerance * unit)), GOAL_BGR, thick + 1, cv2.LINE_AA)
        cv2.drawMarker(image, _px(goal), GOAL_BGR, cv2.MARKER_CROSS, 4 * thick + 6, thick, cv2.LINE_AA)
        _text(image, "goal", goal + (s.goal.tolerance * unit + 4, 5 * thick), GOAL_BGR, font, thick)
        # The box centre's path from the round's first step to this one.
        path = self._to_pixels(a["box"][self.round_first[self.round_of(row)] : row + 1, :2].astype(float))
        cv2.polylines(image, [np.round(path).astype(np.int32).reshape(-1, 1, 2)], False, PATH_BGR, thick, cv2.LINE_AA)
        box = self._to_pixels([a["box"][row, :2].astype(float)])[0]
        for entry, (x, y, _) in zip(s.robots, a["robots"][row]):
            at = self._to_pixels([[float(x), float(y)]])[0]
            if entry.kind == ARM:  # the camera sees the end effector; the base and the arm's line show what it is
                base = self._to_pixels([[entry.x, entry.y]])[0]
                cv2.line(image, _px(base), _px(at), PATH_BGR, thick, cv2.LINE_AA)
                cv2.drawMarker(image, _px(base), PATH_BGR, cv2.MARKER_SQUARE, 4 * thick + 6, thick + 1, cv2.LINE_AA)
            # The name goes on the robot's side away from the box, so that it hides no marker.
            (w, h), _ = cv2.getTextSize(entry.name, cv2.FONT_HERSHEY_SIMPLEX, 0.8 * font, thick)
            away = (at - box) / max(float(np.linalg.norm(at - box)), 1e-9)
            centre = at + away * (ROBOT_RADIUS * unit + 4 + 0.5 * max(w, h))
            _text(image, entry.name, centre + (-0.5 * w, 0.5 * h), NAME_BGR, 0.8 * font, thick)
        arrived = math.dist(a["box"][row, :2], (s.goal.x, s.goal.y)) <= s.goal.tolerance
        caption = f"{s.name}   {self.where(row)}   strategy: {MECHANISMS[a['mechanism'][row]]}{'   at the goal' if arrived else ''}"
        (w, h), base = cv2.getTextSize(caption, cv2.FONT_HERSHEY_SIMPLEX, font, thick)
        # A see-through banner: what lies under the caption stays in view.
        banner = image[: h + base + 12, : w + 16]
        banner[:] = cv2.addWeighted(banner, 1 - BANNER_OPACITY, np.full_like(banner, BANNER_BGR), BANNER_OPACITY, 0.0)
        _text(image, caption, (8, h + 6), TEXT_BGR, font, thick)

    def palette(self) -> list[tuple[int, int, int]]:
        """The film's colours, RGB: the floor, the markers and the overlay's, and the shades
        between any two of them (where a marker's edge covers part of a pixel)."""
        m = self.markers
        bgr = [m.floor_bgr, m.box.paint_bgr, m.robot.paint_bgr, m.fixed.paint_bgr, m.removable.paint_bgr, BANNER_BGR, TEXT_BGR, GOAL_BGR, WALL_BGR]
        base = np.array(list(dict.fromkeys(tuple(c[::-1]) for c in bgr)), dtype=float)
        shades = [a + (b - a) * k / (BLEND_LEVELS + 1) for a, b in itertools.combinations(base, 2) for k in range(1, BLEND_LEVELS + 1)]
        colours = [tuple(int(round(v)) for v in c) for c in (*base, *shades)]
        assert len(colours) <= 256, "a GIF holds 256 colours"
        return colours


def _px(point) -> tuple[int, int]:
    return (int(round(point[0])), int(round(point[1])))


def _text(image: np.ndarray, text: str, at, colour, scale: float, thick: int) -> None:
    cv2.putText(image, text, _px(at), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thick, cv2.LINE_AA)


class _GifFile:
    """A looping GIF written frame by frame: after the first, each frame holds only the
    rectangle that changed (the rest shows through from the frame before)."""

    def __init__(self, f: BinaryIO, palette: list[tuple[int, int, int]], fps: float):
        self._f = f
        self._palette = Image.new("P", (1, 1))
        self._palette.putpalette([v for colour in palette for v in colour])
        self._duration_ms = 10 * round(100 / fps)  # a GIF counts delays in hundredths of a second
        self._previous: np.ndarray | None = None

    def add(self, frame_bgr: np.ndarray) -> None:
        image = Image.fromarray(np.ascontiguousarray(frame_bgr[..., ::-1])).quantize(palette=self._palette, dither=Image.Dither.NONE)
        indices = np.asarray(image)
        if self._previous is None:
            # Pillow's own frame-by-frame writers (getheader, getdata): save_all would hold every frame.
            header, _ = GifImagePlugin.getheader(image, info={"loop": 0, "duration": self._duration_ms})
            self._f.write(b"".join(header))
            offset = (0, 0)
        else:
            rows, cols = np.nonzero(indices != self._previous)
            # A frame identical to the last still counts (one frame per step): its top-left pixel.
            y0, y1, x0, x1 = (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1) if rows.size else (0, 1, 0, 1)
            offset = (int(x0), int(y0))
            image = image.crop((int(x0), int(y0), int(x1), int(y1)))
        # Disposal 1: the frame stays, for the next one's rectangle to be drawn over.
        self._f.write(b"".join(GifImagePlugin.getdata(image, offset, duration=self._duration_ms, disposal=1)))
        self._previous = indices

    def close(self) -> None:
        self._f.write(b";")  # the GIF trailer
        self._f.close()


class _Mp4File:
    """An MP4 (MPEG-4 part 2, ``mp4v``) written by OpenCV's VideoWriter."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float, target: Path):
        self._writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not self._writer.isOpened():
            raise InputError(f"{target}: OpenCV cannot write an MP4 video here (its mp4v writer did not open)")

    def add(self, frame_bgr: np.ndarray) -> None:
        self._writer.write(frame_bgr)

    def close(self) -> None:
        self._writer.release()


def write_videos(replay: Replay, rows: Iterable[int], fps: float, *, gif: Path | None = None, mp4: Path | None = None) -> int:
    """Render ``rows`` of ``replay`` once, one frame each, into the GIF and/or the MP4 asked
    for, at ``fps`` frames per second; the files appear complete, together, or not at all.
    Returns the number of frames."""
    targets = {path: kind for path, kind in ((gif, "gif"), (mp4, "mp4")) if path is not None}
    with tempfile.TemporaryDirectory(prefix="pushlab-replay-") as scratch:
        scratches = {target: Path(scratch) / f"film.{kind}" for target, kind in targets.items()}
        try:
            frames = _render(replay, rows, fps, {scratches[target]: (kind, target) for target, kind in targets.items()})
        except OSError as err:  # the scratch folder's disk, full or failing
            raise InputError(f"cannot write the films in {scratch} ({err.strerror})") from None
        write_atomically({target: _copy_of(path) for target, path in scratches.items()})
    return frames


def _render(replay: Replay, rows: Iterable[int], fps: float, films: dict[Path, tuple[str, Path]]) -> int:
    """Write ``rows`` into each scratch file of ``films`` (path -> kind, the target it is for)."""
    size = (replay.camera.config.width, replay.camera.config.height)
    opened: list[_GifFile | _Mp4File] = []
    frames = 0
    try:
        for path, (kind, target) in films.items():
            opened.append(_GifFile(open(path, "wb"), replay.palette(), fps) if kind == "gif" else _Mp4File(path, size, fps, target))
        for row in rows:
            frame = replay.frame(row)
            for film in opened:
                film.add(frame)
            frames += 1
    finally:
        for film in opened:
            film.close()
    return frames


def _copy_of(path: Path):
    """What writes a copy of the file at ``path``, for ``write_atomically``."""

    def write(f: BinaryIO) -> None:
        with open(path, "rb") as source:
            shutil.copyfileobj(source, f, 1 << 20)

    return write
