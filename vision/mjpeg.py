"""The overhead camera over HTTP, served the way an IP camera serves it: an MJPEG stream.

A ``CameraServer`` calls ``frame()`` on its own producer thread, at most ``fps`` times a second,
encodes each new frame to JPEG once and shares the bytes with every viewer. Each viewer is a
thread that sends the newest frame it has not sent yet: a slow viewer skips frames, the
producer and the other viewers never wait for it, and a viewer whose socket accepts nothing
for ``viewer_timeout_s`` is dropped. Endpoints (GET and HEAD; other methods get 405):

- ``/camera.mjpg``: ``multipart/x-mixed-replace; boundary=frame``, one JPEG part per new
  frame, each with Content-Type and Content-Length (OpenCV's ``VideoCapture`` reads it through
  FFmpeg, as browsers do); at most MAX_VIEWERS at once, the next one gets 503;
- ``/snapshot.jpg``: the newest frame, 503 before the first;
- ``/healthz``: 200 ``ok``;
- ``/status``: ``status()`` as JSON;
- the ``api``'s routes, JSON in and out (GET, and POST with a JSON body of at most MAX_BODY
  bytes): what a server built on the camera adds (the plant's control, app/plant.py);
- anything else: 404.

The ``Host`` guard is the console's (DNS rebinding: a name rebound to 127.0.0.1 reaches a
loopback server): a request is served only when its Host is localhost, 127.0.0.1, ::1, the
bound address, or one of ``allow_hosts``; bound to every address (0.0.0.0, ::), any IP address
will do. Others get 403. Nothing is printed per request: what a user should know (a refused
request, ``frame()`` failing, a dropped viewer) goes to ``log`` as one line, at most
LOG_LINES a minute.
"""

from __future__ import annotations

import ipaddress
import json
import socket
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlsplit

import cv2
import numpy as np

from ..core.errors import InputError

MAX_VIEWERS = 8
VIEWER_TIMEOUT_S = 10.0  # by default, a viewer (or a request) that makes no progress this long is dropped
JOIN_TIMEOUT_S = 5.0  # close() waits this long for a slow frame() and for each thread
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
EVERY_ADDRESS = ("0.0.0.0", "::")
LOG_LINES = 10  # per LOG_WINDOW_S; the rest are counted and reported in the next window
LOG_WINDOW_S = 60.0
BOUNDARY = "frame"
MAX_BODY = 64 * 1024  # bytes of a POST's JSON body

# An api route: (the request's JSON body, None for a GET; its headers) -> (HTTP status, a JSON-able reply).
ApiRoute = Callable[[object, Mapping[str, str]], tuple[int, object]]


class CameraServerError(InputError):
    """A camera server that cannot start (bad option, address in use): one line."""


@dataclass(frozen=True)
class EncodedFrame:
    """One frame as served: its JPEG, the multipart part that carries it, its number (from 1),
    and when ``frame()`` was called for it (monotonic clock)."""

    jpeg: bytes
    part: bytes
    number: int
    taken: float


class CameraServer:
    """An MJPEG camera on ``host:port`` (port 0: a free one); see the module's docstring."""

    def __init__(
        self,
        frame: Callable[[], np.ndarray | None],
        *,
        status: Callable[[], dict],
        host: str = "127.0.0.1",
        port: int = 0,
        fps: float = 10.0,
        quality: int = 80,
        allow_hosts: tuple[str, ...] = (),
        viewer_timeout_s: float = VIEWER_TIMEOUT_S,
        log: Callable[[str], None] | None = None,
        api: Mapping[tuple[str, str], ApiRoute] | None = None,
    ):
        """``frame``: the newest BGR (or grey) uint8 image, or None when there is none yet; it may be
        slow. ``status``: what ``/status`` shows, JSON-serialisable (called on the request's thread). ``allow_hosts``: more names
        clients may reach the server by. ``viewer_timeout_s``: how long a viewer (or a request) may
        make no progress before it is dropped. ``log``: one-line notices. ``api``: (method, path) ->
        route, served besides the camera's endpoints."""
        if not (_is_number(fps) and 0 < fps <= 120):
            raise CameraServerError(f"camera server: fps must be in (0, 120], got {fps!r}")
        if not (_is_number(quality) and isinstance(quality, int) and 1 <= quality <= 100):
            raise CameraServerError(f"camera server: JPEG quality must be an integer in 1..100, got {quality!r}")
        if not (_is_number(port) and isinstance(port, int) and 0 <= port < 65536):
            raise CameraServerError(f"camera server: port must be in 0..65535, got {port!r}")
        if not (_is_number(viewer_timeout_s) and viewer_timeout_s > 0):
            raise CameraServerError(f"camera server: viewer_timeout_s must be a positive number of seconds, got {viewer_timeout_s!r}")
        if not isinstance(host, str):
            raise CameraServerError(f"camera server: host must be an address or name, like 127.0.0.1, got {host!r}")
        self.frame = frame
        self.status = status
        self.api = dict(api or {})
        self.host = host
        self.port = port
        self.period_s = 1.0 / fps
        self.quality = quality
        self.viewer_timeout_s = viewer_timeout_s
        self.hosts = frozenset((*LOOPBACK_NAMES, _canonical(host), *(_allowed_host(h) for h in allow_hosts)))
        self.any_address = host in EVERY_ADDRESS
        self.notices = Notices(log)
        self._newest: EncodedFrame | None = None
        self._changed = threading.Condition()
        self._stopping = threading.Event()
        self._wake = threading.Event()  # a frame is due now (``nudge``, or closing)
        self._viewers = threading.BoundedSemaphore(MAX_VIEWERS)
        self._viewer_count = 0
        self._server: _Server | None = None
        self._threads: list[threading.Thread] = []

    # -- life ------------------------------------------------------------------------------------

    def start(self) -> CameraServer:
        """Listen, and start the producer and the server's threads."""
        assert self._server is None, "a camera server starts once"
        try:
            self._server = _Server(self)
        except (OSError, OverflowError) as e:
            raise CameraServerError(f"camera server: cannot listen on {_bracketed(self.host)}:{self.port}: {_reason(e)}") from None
        self._threads = [
            threading.Thread(target=self._produce, name="camera producer", daemon=True),
            threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.1}, name="camera server", daemon=True),
        ]
        for thread in self._threads:
            thread.start()
        return self

    def close(self) -> None:
        """Stop serving, end every viewer's stream, join every thread and free the port."""
        if self._stopping.is_set():
            return
        self._stopping.set()
        self._wake.set()
        with self._changed:
            self._changed.notify_all()
        server = self._server
        if server is None:
            return
        server.shutdown()  # serve_forever returns: no new connection from here on
        server.end_connections()
        deadline = time.monotonic() + JOIN_TIMEOUT_S
        for thread in (*self._threads, *server.handlers()):
            thread.join(timeout=max(0.0, deadline - time.monotonic()))
        server.server_close()
        stuck = [t.name for t in (*self._threads, *server.handlers()) if t.is_alive()]
        if stuck:
            self.notices(f"camera server: closed, but {', '.join(stuck)} did not stop within {JOIN_TIMEOUT_S:g} s")

    def __enter__(self) -> CameraServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def address(self) -> tuple[str, int]:
        """The (host, port) the server listens on; the port is the one chosen when 0 was asked."""
        assert self._server is not None, "the camera server has not started"
        host, port = self._server.server_address[:2]
        return host, port

    def url(self, path: str = "/camera.mjpg") -> str:
        """The address of ``path`` on this server (bound to every address: by its loopback name)."""
        host, port = self.address
        host = {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(host, host)
        return f"http://{_bracketed(host)}:{port}{path}"

    # -- frames ----------------------------------------------------------------------------------

    def newest(self) -> EncodedFrame | None:
        """The newest encoded frame, or None before the first."""
        with self._changed:
            return self._newest

    def _wait_newer(self, number: int, timeout_s: float) -> EncodedFrame | None:
        """The newest frame if it is later than frame ``number``, waiting up to ``timeout_s``; None
        if none came or the server is closing."""
        with self._changed:
            self._changed.wait_for(lambda: self._stopping.is_set() or (self._newest is not None and self._newest.number > number), timeout_s)
            newest = self._newest
        if self._stopping.is_set() or newest is None or newest.number <= number:
            return None
        return newest

    def _produce(self) -> None:
        due = time.monotonic()
        number = 0
        while not self._stopping.is_set():
            encoded = self._encode(number + 1)
            if encoded is not None:
                number = encoded.number
                with self._changed:
                    self._newest = encoded
                    self._changed.notify_all()
            # A slow frame() delays the next call; the producer never bursts to catch up.
            due = max(due + self.period_s, time.monotonic())
            self._wake.wait(max(0.0, due - time.monotonic()))
            self._wake.clear()

    def nudge(self) -> None:
        """The scene has changed: produce a frame now rather than at the next tick."""
        self._wake.set()

    def taken_after(self, moment: float, timeout_s: float) -> bool:
        """Wait until the frame served was taken after ``moment`` (monotonic clock): it shows the
        scene as it was then or later. False: none within ``timeout_s``."""
        self.nudge()
        with self._changed:
            return self._changed.wait_for(lambda: self._stopping.is_set() or (self._newest is not None and self._newest.taken > moment), timeout_s)

    @property
    def viewers(self) -> int:
        """Stream viewers now."""
        with self._changed:
            return self._viewer_count

    def _encode(self, number: int) -> EncodedFrame | None:
        taken = time.monotonic()
        try:
            image = self.frame()
        except Exception as e:  # the plant's trouble, not the server's: say so and keep serving
            self.notices(f"camera server: frame() failed: {_reason(e)}")
            return None
        if image is None:
            return None
        if not (isinstance(image, np.ndarray) and image.dtype == np.uint8 and (image.ndim == 2 or image.ndim == 3 and image.shape[2] == 3) and image.size):
            self.notices(f"camera server: frame() gave {_describe(image)}, not a BGR or grey uint8 image")
            return None
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
        if not ok:
            self.notices(f"camera server: a {image.shape[1]}x{image.shape[0]} frame could not be encoded as JPEG")
            return None
        jpeg = data.tobytes()
        head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n".encode("ascii")
        return EncodedFrame(jpeg, head + jpeg + b"\r\n", number, taken)

    # -- requests --------------------------------------------------------------------------------

    def _refusal(self, hosts: list[str]) -> str | None:
        """Why a request with these Host headers is refused, or None."""
        if len(hosts) != 1:
            return "no Host header" if not hosts else "more than one Host header"
        try:
            name = urlsplit("//" + hosts[0].strip()).hostname
        except ValueError:  # e.g. an unclosed IPv6 bracket
            name = None
        if name and (_canonical(name) in self.hosts or self.any_address and _is_address(name)):
            return None
        return f"Host {hosts[0][:60]!r} is not a name of this camera"

    @property
    def _closing(self) -> bool:
        """``close`` has been called: streams end."""
        return self._stopping.is_set()

    def _take_viewer(self) -> bool:
        """A place for one more stream viewer, if there is one (give it back with ``_leave_viewer``)."""
        taken = self._viewers.acquire(blocking=False)
        if taken:
            with self._changed:
                self._viewer_count += 1
        return taken

    def _leave_viewer(self) -> None:
        with self._changed:
            self._viewer_count -= 1
        self._viewers.release()


class _Handler(BaseHTTPRequestHandler):
    """One request; the camera's answers go through ``_send``, errors of the protocol through
    ``send_error`` in one line of text."""

    server: _Server
    server_version = "PushLab-camera"
    sys_version = ""
    protocol_version = "HTTP/1.0"  # one request per connection, as IP cameras answer
    error_message_format = "%(code)d %(message)s\n"
    error_content_type = "text/plain; charset=utf-8"

    def setup(self) -> None:
        self.timeout = self.server.camera.viewer_timeout_s  # the socket's: a request that stalls ends
        super().setup()

    def do_GET(self) -> None:
        camera = self.server.camera
        why = camera._refusal(self.headers.get_all("Host") or [])
        if why is not None:
            camera.notices(f"camera server: refused {self.command} {self.path[:60]!r} from {self.client_address[0]}: {why}")
            self._send(HTTPStatus.FORBIDDEN, f"Forbidden: {why}.\n")
            return
        path = urlsplit(self.path).path
        route = ROUTES.get(path)
        if route is not None:
            route(self, camera)
        elif ("GET", path) in camera.api:
            self._answer(camera.api["GET", path], None)
        else:
            self._send(HTTPStatus.NOT_FOUND, f"Not found: this camera serves {', '.join([*ROUTES, *(p for _, p in camera.api)])}.\n")

    do_HEAD = do_GET

    def do_POST(self) -> None:
        camera = self.server.camera
        why = camera._refusal(self.headers.get_all("Host") or [])
        route = camera.api.get(("POST", urlsplit(self.path).path))
        if why is not None:
            self._send(HTTPStatus.FORBIDDEN, f"Forbidden: {why}.\n")
        elif route is None:
            self._not_allowed()
        else:
            length = self.headers.get("Content-Length", "")
            if not length.isdigit() or int(length) > MAX_BODY:
                self._send(HTTPStatus.BAD_REQUEST, f"Bad request: a JSON body of at most {MAX_BODY} bytes, with its Content-Length.\n")
                return
            try:
                body = json.loads(self.rfile.read(int(length)))
            except (ValueError, RecursionError):
                self._send(HTTPStatus.BAD_REQUEST, "Bad request: the body is not JSON.\n")
                return
            self._answer(route, body)

    def _answer(self, route: ApiRoute, body: object) -> None:
        status, reply = route(body, self.headers)
        self._send(HTTPStatus(status), json.dumps(reply, allow_nan=False) + "\n", content_type="application/json")

    def __getattr__(self, name: str):
        # BaseHTTPRequestHandler answers a method it has no do_ for with 501; every method but GET and HEAD gets 405.
        if name.startswith("do_"):
            return self._not_allowed
        raise AttributeError(name)

    def _not_allowed(self) -> None:
        self._send(HTTPStatus.METHOD_NOT_ALLOWED, f"Method {self.command[:20]} not allowed: GET or HEAD.\n", {"Allow": "GET, HEAD"})

    def _send(self, status: HTTPStatus, body: bytes | str, headers: dict[str, str] | None = None, content_type: str = "text/plain; charset=utf-8") -> None:
        data = body.encode("utf-8") if isinstance(body, str) else body
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(data)))
        self.send_header("Cache-Control", "no-store")
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(data)

    def stream(self, camera: CameraServer) -> None:
        if not camera._take_viewer():
            camera.notices(f"camera server: refused a stream viewer from {self.client_address[0]}: {MAX_VIEWERS} are watching")
            self._send(HTTPStatus.SERVICE_UNAVAILABLE, f"Busy: at most {MAX_VIEWERS} viewers watch the stream at once.\n", {"Retry-After": "5"})
            return
        try:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            if self.command == "HEAD":
                return
            sent = 0
            while not camera._closing:
                encoded = camera._wait_newer(sent, timeout_s=1.0)
                if encoded is not None:
                    self.wfile.write(encoded.part)
                    sent = encoded.number
        except TimeoutError:
            camera.notices(f"camera server: dropped a stream viewer at {self.client_address[0]}: it took nothing for {camera.viewer_timeout_s:g} s")
        except OSError:  # the viewer went away, or close() ended the connection
            pass
        finally:
            camera._leave_viewer()

    def snapshot(self, camera: CameraServer) -> None:
        encoded = camera.newest()
        if encoded is None:
            self._send(HTTPStatus.SERVICE_UNAVAILABLE, "No frame yet: the camera has not produced one.\n", {"Retry-After": "1"})
        else:
            self._send(HTTPStatus.OK, encoded.jpeg, content_type="image/jpeg")

    def healthz(self, camera: CameraServer) -> None:
        self._send(HTTPStatus.OK, "ok\n")

    def status(self, camera: CameraServer) -> None:
        try:
            body = json.dumps(camera.status(), allow_nan=False)
        except Exception as e:  # a status that fails or is not JSON is reported, not served half
            camera.notices(f"camera server: status() failed: {_reason(e)}")
            self._send(HTTPStatus.INTERNAL_SERVER_ERROR, f"Status unavailable: {_reason(e)}\n")
            return
        self._send(HTTPStatus.OK, body + "\n", content_type="application/json")

    def log_message(self, format: str, *args) -> None:
        pass  # nothing per request: notices go to the camera's log


ROUTES: dict[str, Callable[[_Handler, CameraServer], None]] = {
    "/camera.mjpg": _Handler.stream,
    "/snapshot.jpg": _Handler.snapshot,
    "/healthz": _Handler.healthz,
    "/status": _Handler.status,
}


class _Server(ThreadingHTTPServer):
    """The HTTP server, keeping its handler threads and their sockets so that ``close`` can end
    the connections and join the threads (ThreadingHTTPServer forgets daemon threads)."""

    daemon_threads = True

    def __init__(self, camera: CameraServer):
        self.camera = camera
        self.address_family = socket.AF_INET6 if ":" in camera.host else socket.AF_INET
        self._lock = threading.Lock()
        self._open: dict[threading.Thread, socket.socket] = {}
        super().__init__((camera.host, camera.port), _Handler)

    def process_request(self, request, client_address) -> None:
        thread = threading.Thread(target=self.process_request_thread, args=(request, client_address), name=f"camera viewer {client_address[0]}", daemon=True)
        with self._lock:
            self._open[thread] = request
        thread.start()

    def process_request_thread(self, request, client_address) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            with self._lock:
                self._open.pop(threading.current_thread(), None)

    def handlers(self) -> list[threading.Thread]:
        with self._lock:
            return list(self._open)

    def end_connections(self) -> None:
        """Shut every open connection, so that a handler blocked on its socket returns."""
        with self._lock:
            sockets = list(self._open.values())
        for sock in sockets:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:  # already closed by the other side
                pass

    def handle_error(self, request, client_address) -> None:
        error = sys.exc_info()[1]
        if not isinstance(error, OSError):  # a client that vanished is no news
            self.camera.notices(f"camera server: a request from {client_address[0]} failed: {_reason(error)}")


class Notices:
    """One-line notices to ``log``, at most LOG_LINES per LOG_WINDOW_S: clients can make the server
    complain as often as they like, and must not fill the log."""

    def __init__(self, log: Callable[[str], None] | None, clock: Callable[[], float] = time.monotonic):
        self.log = log
        self.clock = clock
        self._lock = threading.Lock()
        self._window_start = -float("inf")
        self._lines = 0
        self._held = 0

    def __call__(self, line: str) -> None:
        if self.log is None:
            return
        out = []
        with self._lock:
            now = self.clock()
            if now - self._window_start >= LOG_WINDOW_S:
                if self._held:
                    out.append(f"camera server: {self._held} more notices in the last {LOG_WINDOW_S:g} s not shown")
                self._window_start, self._lines, self._held = now, 0, 0
            if self._lines < LOG_LINES:
                self._lines += 1
                out.append(line)
            else:
                self._held += 1
        for text in out:
            self.log(text)


def _allowed_host(text) -> str:
    if not isinstance(text, str) or not text.strip() or any(c in text for c in "/?#@ "):
        raise CameraServerError(f"camera server: an allowed host must be a host name or address, like lab-pc or 192.168.1.20, got {text!r}")
    return _canonical(text)


def _canonical(name: str) -> str:
    """A host as compared: lower case, an address in its standard form without brackets, a name without a final dot."""
    name = name.strip().lower()
    name = name[1:-1] if name.startswith("[") and name.endswith("]") else name
    try:
        return str(ipaddress.ip_address(name))
    except ValueError:
        return name.rstrip(".")


def _is_address(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _bracketed(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def _reason(error: BaseException) -> str:
    text = str(error).splitlines()[0] if str(error) else ""
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _describe(value) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of {value.dtype} with shape {value.shape}"
    return f"a {type(value).__name__}"
