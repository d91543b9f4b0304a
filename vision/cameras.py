"""Camera sources: OpenCV ``VideoCapture`` (device index, video file, stream URL) and a folder of images.

A frame is fresh only by what it carries, never because ``read()`` returned True: OpenCV keeps
reporting success with the last buffer after some cameras are unplugged. ``Freshness`` decides:
a frame with a timestamp is fresh when its stamp is later than the last fresh one's; a frame
without one is fresh when its content differs (a live sensor's noise changes every frame; a
frozen buffer repeats byte for byte).
"""

from __future__ import annotations

import hashlib
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..core.errors import InputError
# A source that fails is reported here in one line; OpenCV's and FFmpeg's own messages would go
# straight to stderr. (FFmpeg reads its level when first loaded, so this is set on import.)
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
STREAM_READ_TIMEOUT_S = 2.0  # a stream that sends nothing this long is opened again
STREAM_REOPEN_S = 0.5  # between attempts to open a stream again


class CameraError(InputError):
    """A camera that cannot be opened or read: one line, naming the source."""


@dataclass(frozen=True)
class Frame:
    """An image (BGR uint8, as OpenCV reads it) and its timestamp in seconds, when the source has one."""

    image: np.ndarray
    stamp: float | None


class Freshness:
    """Tells new frames from repeats, by timestamp or by content."""

    def __init__(self):
        self._stamp: float | None = None
        self._digest: bytes | None = None

    def is_fresh(self, frame: Frame | None) -> bool:
        if frame is None or not isinstance(frame.image, np.ndarray):
            return False
        if frame.stamp is not None:
            fresh = self._stamp is None or frame.stamp > self._stamp
            if fresh:
                self._stamp = frame.stamp
            return fresh
        digest = hashlib.blake2b(np.ascontiguousarray(frame.image).data, digest_size=16).digest()
        fresh = digest != self._digest
        self._digest = digest
        return fresh


class VideoCaptureCamera:
    """An OpenCV ``VideoCapture``: a device index ("0"), a video file or a stream URL.

    A video file gives its frames in order, one per ``read``, stamped with their position; after
    the last one it repeats it with the same stamp (the frames have stopped). A live source
    (device, stream) is read by a thread that keeps only the newest frame, so the world state is
    never built from a frame that waited in the driver's buffer while the learner deliberated.
    A device's frame is stamped with the driver's timestamp when there is one, else freshness
    goes by content. A stream URL's frame (``http://host:port/camera.mjpg``, ``rtsp://...``) is
    stamped with its arrival time: FFmpeg gives a frame only when one came over the network, and
    its own stamps are no help (an MJPEG stream's count frames at an assumed 25 per second, and
    every stream's restart when it is opened again).

    A stream that sends nothing for STREAM_READ_TIMEOUT_S is opened again, every
    STREAM_REOPEN_S, for as long as the camera is open: FFmpeg gives up on a stream after a read
    times out, and a plant or IP camera that restarts comes back at the same URL. The reader
    thread owns a live source's capture and releases it itself: releasing it while the thread
    is inside ``read`` crashes OpenCV.
    """

    def __init__(self, source: str, *, open_timeout_s: float, clock: Callable[[], float] = time.monotonic):
        self.name = source
        target: int | str = int(source) if source.isdigit() else source
        self.live = not (isinstance(target, str) and "://" not in target)
        self.stream = isinstance(target, str) and "://" in target
        if not self.live and not Path(target).is_file():
            raise CameraError(f"camera {source!r}: no such device index, video file or stream URL")
        self._target = target
        self._capture = self._open(open_timeout_s)
        if not self._capture.isOpened():
            self._capture.release()
            raise CameraError(f"camera {source!r}: cannot be opened (is it connected, and not in use by another program?)")
        self._lock = threading.Lock()
        self._latest: Frame | None = None
        self._arrived: float | None = None
        self._running = True
        self._thread = None
        self.finished = False  # a video file whose frames have all been read
        self._pending = None  # a file's first frame, read to check the file
        if not self.live:
            self._pending = self._grab()
            if self._pending is None:
                self.close()
                raise CameraError(f"camera {source!r}: opened, but holds no frame OpenCV can decode")
            return
        self._thread = threading.Thread(target=self._read_forever, name=f"camera {source}", daemon=True)
        self._thread.start()
        deadline = clock() + open_timeout_s
        while self.read() is None:
            if clock() > deadline:
                self.close()
                raise CameraError(f"camera {source!r}: opened, but gave no frame within {open_timeout_s:g} s")
            time.sleep(0.01)

    def _open(self, open_timeout_s: float) -> cv2.VideoCapture:
        if not self.stream:
            return cv2.VideoCapture(self._target)
        timeouts = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, max(1, round(1000 * open_timeout_s)), cv2.CAP_PROP_READ_TIMEOUT_MSEC, round(1000 * STREAM_READ_TIMEOUT_S)]
        return cv2.VideoCapture(self._target, cv2.CAP_ANY, timeouts)

    def _grab(self) -> Frame | None:
        ok, image = self._capture.read()
        if not ok:
            return None
        if self.stream:
            return Frame(image, time.monotonic())
        stamp = self._capture.get(cv2.CAP_PROP_POS_MSEC)
        return Frame(image, stamp / 1000.0 if stamp > 0 or not self.live else None)

    def _read_forever(self) -> None:
        try:
            while self._running:
                frame = self._grab()
                if frame is not None:
                    with self._lock:
                        self._latest, self._arrived = frame, frame.stamp if self.stream else time.monotonic()
                elif self.stream:
                    time.sleep(STREAM_REOPEN_S)
                    if self._running:
                        self._capture.release()
                        self._capture = self._open(STREAM_READ_TIMEOUT_S)
                else:
                    time.sleep(0.01)
        finally:
            self._capture.release()

    def read(self) -> Frame | None:
        """The newest frame (a file: the next one), or None before the first."""
        if not self.live:
            frame, self._pending = self._pending or self._grab(), None
            self.finished = frame is None
            if frame is not None:
                self._latest, self._arrived = frame, time.monotonic()
            return self._latest
        with self._lock:
            return self._latest

    @property
    def age_s(self) -> float | None:
        """Seconds since the newest frame arrived (monotonic clock), or None before the first."""
        with self._lock:
            arrived = self._arrived
        return None if arrived is None else time.monotonic() - arrived

    def close(self) -> None:
        """Stop reading and release the source (a live one's reader thread releases it as it ends)."""
        self._running = False
        if self._thread is None:
            self._capture.release()
        elif self._thread.is_alive():
            self._thread.join(timeout=STREAM_READ_TIMEOUT_S + STREAM_REOPEN_S + 1.0)


class FolderCamera:
    """The images of a folder, in name order, one per ``read``; each stamped with its index.

    After the last image, ``read`` returns the last frame again with the same stamp: the
    frames stop, and the world state goes stale as with a camera that stops sending.
    """

    def __init__(self, folder: str | Path):
        self.name = str(folder)
        path = Path(folder)
        if not path.is_dir():
            raise CameraError(f"image folder {self.name!r}: no such folder")
        self.paths = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.paths:
            raise CameraError(f"image folder {self.name!r}: holds no images ({', '.join(IMAGE_SUFFIXES)})")
        self._next = 0
        self._last: Frame | None = None

    @property
    def finished(self) -> bool:
        """Every image has been read."""
        return self._next >= len(self.paths)

    def read(self) -> Frame | None:
        if self._next < len(self.paths):
            image = cv2.imread(str(self.paths[self._next]), cv2.IMREAD_COLOR)
            # An unreadable file is a frame with nothing in it: the detector says so.
            self._last = Frame(image if image is not None else np.zeros((0, 0, 3), np.uint8), float(self._next))
            self._next += 1
        return self._last

    def close(self) -> None:
        pass


def open_camera(source: str, *, open_timeout_s: float) -> VideoCaptureCamera | FolderCamera:
    """A folder of images, or anything ``VideoCapture`` opens (device index, file, URL)."""
    if Path(source).is_dir():
        return FolderCamera(source)
    return VideoCaptureCamera(source, open_timeout_s=open_timeout_s)
