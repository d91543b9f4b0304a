"""The camera over HTTP (vision/mjpeg.py): an MJPEG stream read by OpenCV and by a raw client,
the snapshot, health and status, the limits (viewers, Host), and close().

Every server listens on 127.0.0.1 (or ::1), port 0, and is closed by its test; every wait is
bounded by a deadline and waits on what it is waiting for.
"""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time

import cv2
import numpy as np
import pytest

from pushlab.core.world import Box, WorldView
from pushlab.vision.cameras import CameraError, Freshness, VideoCaptureCamera
from pushlab.vision.detector import BlobDetector
from pushlab.vision.mjpeg import MAX_VIEWERS, CameraServer, CameraServerError, Notices
from pushlab.vision.virtual_camera import Scene, VirtualCamera

WIDTH, HEIGHT, SIDE, STEP = 320, 240, 40, 8
DEADLINE_S = 10.0


class MovingSquare:
    """Frames of a red square that moves STEP pixels right on every call (and wraps); it keeps
    the x of every square it drew. ``paused``: it gives None (no new frame)."""

    def __init__(self, colour=(0, 0, 255)):
        self.colour = colour
        self.drawn: list[int] = []
        self.paused = threading.Event()
        self._lock = threading.Lock()

    def __call__(self) -> np.ndarray | None:
        if self.paused.is_set():
            return None
        with self._lock:
            x = (len(self.drawn) * STEP) % (WIDTH - SIDE)
            self.drawn.append(x)
        image = np.full((HEIGHT, WIDTH, 3), 200, np.uint8)
        image[100:100 + SIDE, x:x + SIDE] = self.colour
        return image


def square_x(image: np.ndarray, colour=(0, 0, 255)) -> float:
    """The left edge of the square, from the pixels near its colour (JPEG blurs edges a little)."""
    near = np.abs(image.astype(int) - colour).sum(axis=2) < 120
    columns = np.flatnonzero(near.any(axis=0))
    assert columns.size, "no square in the frame"
    return float(columns.mean() - (SIDE - 1) / 2)


def until(condition, what: str, deadline_s: float = DEADLINE_S, every_s: float = 0.01):
    """Waits until ``condition()`` is truthy and returns it; fails after ``deadline_s``."""
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(every_s)
    pytest.fail(f"waited {deadline_s:g} s for {what}")


@pytest.fixture
def serve():
    """Starts camera servers (closed at the end): serve(frame, **options) -> (server, notices)."""
    servers = []

    def start(frame, **options):
        notices: list[str] = []
        options.setdefault("status", lambda: {"round": 3, "phase": "pushing"})
        server = CameraServer(frame, log=notices.append, **options).start()
        servers.append(server)
        return server, notices

    yield start
    for server in servers:
        server.close()


def request(server: CameraServer, method: str, path: str, host: str | None = None) -> tuple[int, dict, bytes]:
    """(status, headers, body) of one request; ``host`` replaces the Host header ('' sends none)."""
    address, port = server.address
    connection = http.client.HTTPConnection(address, port, timeout=DEADLINE_S)
    try:
        connection.putrequest(method, path, skip_host=host is not None)
        if host:
            connection.putheader("Host", host)
        connection.endheaders()
        response = connection.getresponse()
        body = b"" if method == "HEAD" else response.read()
        return response.status, {k.lower(): v for k, v in response.getheaders()}, body
    finally:
        connection.close()


class StreamClient:
    """A raw socket reading /camera.mjpg part by part."""

    def __init__(self, server: CameraServer, *, receive_buffer: int | None = None):
        self.sock = socket.socket(socket.AF_INET6 if ":" in server.address[0] else socket.AF_INET)
        if receive_buffer is not None:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
        self.sock.settimeout(DEADLINE_S)
        self.sock.connect(server.address[:2])
        self.sock.sendall(f"GET /camera.mjpg HTTP/1.1\r\nHost: localhost:{server.address[1]}\r\n\r\n".encode())
        self.file = self.sock.makefile("rb")
        self.status = int(self.file.readline().split()[1])
        self.headers = self._headers()
        self.received = 0

    def _headers(self) -> dict[str, str]:
        headers = {}
        while (line := self.file.readline().decode("latin-1").strip()):
            key, _, value = line.partition(":")
            headers[key.strip().lower()] = value.strip()
        return headers

    def part(self) -> tuple[dict[str, str], bytes]:
        boundary = self.file.readline()
        if not boundary:
            raise EOFError("the server ended the stream")
        assert boundary == b"--frame\r\n", boundary
        headers = self._headers()
        jpeg = self.file.read(int(headers["content-length"]))
        assert self.file.read(2) == b"\r\n"
        self.received += len(jpeg)
        return headers, jpeg

    def image(self) -> np.ndarray:
        return cv2.imdecode(np.frombuffer(self.part()[1], np.uint8), cv2.IMREAD_COLOR)

    def close(self) -> None:
        self.file.close()
        self.sock.close()


@pytest.fixture
def clients():
    opened: list[StreamClient] = []

    def connect(server, **options) -> StreamClient:
        client = StreamClient(server, **options)
        opened.append(client)
        return client

    yield connect
    for client in opened:
        client.close()


# -- the stream ----------------------------------------------------------------------------------


def test_videocapture_reads_the_stream_and_the_square_moves(serve):
    square = MovingSquare()
    server, notices = serve(square, fps=20.0)
    url = server.url()
    assert url == f"http://127.0.0.1:{server.address[1]}/camera.mjpg"
    camera = VideoCaptureCamera(url, open_timeout_s=DEADLINE_S)
    try:
        fresh, xs = Freshness(), []
        end = time.monotonic() + DEADLINE_S
        while len(xs) < 6 and time.monotonic() < end:
            frame = camera.read()
            if fresh.is_fresh(frame):
                assert frame.image.shape == (HEIGHT, WIDTH, 3)
                xs.append(square_x(frame.image))
            time.sleep(0.005)
        assert len(xs) == 6, f"{len(xs)} fresh frames in {DEADLINE_S:g} s"
        assert 0 <= camera.age_s < 1.0
    finally:
        camera.close()
    # Every decoded square is one that was drawn, to a pixel, and they move right.
    assert all(min(abs(x - d) for d in square.drawn) <= 1.0 for x in xs)
    drawn_index = [min(range(len(square.drawn)), key=lambda i: abs(square.drawn[i] - x)) for x in xs]
    assert drawn_index == sorted(drawn_index) and len(set(drawn_index)) == 6
    assert notices == []


def test_stream_parts_carry_type_and_length_at_most_fps_a_second(serve, clients):
    server, _ = serve(MovingSquare(), fps=20.0)
    client = clients(server)
    assert client.status == 200
    assert client.headers["content-type"] == "multipart/x-mixed-replace; boundary=frame"
    start = time.monotonic()
    xs = []
    for _ in range(8):
        headers, jpeg = client.part()
        assert headers["content-type"] == "image/jpeg" and int(headers["content-length"]) == len(jpeg)
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (HEIGHT, WIDTH, 3)
        xs.append(square_x(image))
    # 8 parts at 20 a second take at least 7 periods; each one is a new frame.
    assert time.monotonic() - start >= 7 / 20 * 0.9
    assert all(b != a for a, b in zip(xs, xs[1:]))


def test_virtual_camera_frames_over_http_give_the_box_where_it_is(profile, serve):
    x = [300.0]
    cam = VirtualCamera(
        lambda: Scene(WorldView(950, 700, Box(x[0], 250.0, 0.3, 120, 80), 800, 580, ())),
        profile.markers, profile.virtual_camera, np.random.default_rng(7), clock=time.monotonic,
    )
    server, notices = serve(lambda: cam.read().image, fps=10.0, quality=90)
    detector = BlobDetector(profile)
    camera = VideoCaptureCamera(server.url(), open_timeout_s=DEADLINE_S)
    try:
        first = detector.detect(camera.read().image)
        assert first.ok and first.box.x == pytest.approx(300.0, abs=1.0) and first.box.y == pytest.approx(250.0, abs=1.0)
        x[0] = 520.0
        moved = until(lambda: (d := detector.detect(camera.read().image)).ok and abs(d.box.x - 520.0) < 1.0 and d, "the box seen at x = 520")
        assert moved.box.y == pytest.approx(250.0, abs=1.0)
    finally:
        camera.close()
    assert notices == []


def test_the_ninth_viewer_is_refused_and_a_place_frees_when_one_leaves(serve, clients):
    server, notices = serve(MovingSquare(), fps=20.0)
    viewers = [clients(server) for _ in range(MAX_VIEWERS)]
    assert [v.status for v in viewers] == [200] * MAX_VIEWERS
    for viewer in viewers:
        viewer.part()
    status, headers, body = request(server, "GET", "/camera.mjpg")
    assert status == 503 and body.count(b"\n") == 1 and b"at most 8 viewers" in body
    assert any("refused a stream viewer" in n for n in notices)
    viewers[0].close()  # the server finds it gone at its next write
    until(lambda: clients(server).status == 200, "a place for a new viewer", every_s=0.1)


def test_a_viewer_that_reads_nothing_stalls_no_one_and_is_dropped(serve, clients):
    rng = np.random.default_rng(5)
    noise = [rng.integers(0, 256, (480, 640, 3), dtype=np.uint8) for _ in range(4)]
    count = [0]

    def frame():  # noise compresses badly: each part is some 500 kB, filling any socket buffer fast
        count[0] += 1
        return noise[count[0] % 4]

    server, notices = serve(frame, fps=30.0, viewer_timeout_s=1.5)
    stalled = clients(server, receive_buffer=4096)
    assert stalled.status == 200
    watcher = clients(server)
    with open("/proc/sys/net/ipv4/tcp_wmem") as f:
        most_buffered = int(f.read().split()[2]) + 4096  # what the stalled viewer's connection can hold
    first = watcher.part()[1]
    assert len(first) > 200_000
    while watcher.received < 2 * most_buffered:
        watcher.part()
    # Long after the stalled viewer's buffers filled, the watcher still gets new frames.
    seen = {watcher.part()[1] for _ in range(4)}
    assert len(seen) >= 3
    until(lambda: any("dropped a stream viewer" in n for n in notices), "the stalled viewer dropped")
    watcher.part()


# -- the other endpoints ---------------------------------------------------------------------------


def test_snapshot_is_503_before_the_first_frame_then_the_newest_frame(serve):
    square = MovingSquare()
    square.paused.set()
    server, _ = serve(square, fps=20.0)
    status, headers, body = request(server, "GET", "/snapshot.jpg")
    assert status == 503 and headers["content-type"].startswith("text/plain") and body.count(b"\n") == 1
    square.paused.clear()
    status, headers, body = until(lambda: (r := request(server, "GET", "/snapshot.jpg"))[0] == 200 and r, "a snapshot")
    assert headers["content-type"] == "image/jpeg" and int(headers["content-length"]) == len(body)
    image = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (HEIGHT, WIDTH, 3)
    assert min(abs(square_x(image) - d) for d in square.drawn) <= 1.0
    status, headers, body = request(server, "HEAD", "/snapshot.jpg")
    assert status == 200 and int(headers["content-length"]) > 1000 and body == b""


def test_health_status_not_found_and_methods(serve):
    server, notices = serve(MovingSquare())
    assert request(server, "GET", "/healthz")[::2] == (200, b"ok\n")
    status, headers, body = request(server, "GET", "/status")
    assert status == 200 and headers["content-type"] == "application/json"
    assert json.loads(body) == {"round": 3, "phase": "pushing"}
    status, _, body = request(server, "GET", "/nowhere")
    assert status == 404 and b"/camera.mjpg" in body and body.count(b"\n") == 1
    assert request(server, "GET", "/healthz?probe=1")[0] == 200  # a query is ignored, as IP cameras do
    for method in ("POST", "PUT", "DELETE", "OPTIONS", "BREW"):
        status, headers, body = request(server, method, "/healthz")
        assert status == 405 and headers["allow"] == "GET, HEAD", method
    assert request(server, "HEAD", "/camera.mjpg")[0] == 200
    assert notices == []


def test_a_status_that_fails_or_is_not_json_is_a_500_in_one_line(serve):
    def broken():
        raise RuntimeError("the plant is restarting")

    server, notices = serve(MovingSquare(), status=broken)
    status, _, body = request(server, "GET", "/status")
    assert status == 500 and b"the plant is restarting" in body and body.count(b"\n") == 1
    server, _ = serve(MovingSquare(), status=lambda: {"speed": float("nan")})
    assert request(server, "GET", "/status")[0] == 500
    assert notices == ["camera server: status() failed: RuntimeError: the plant is restarting"]


def test_frames_that_fail_or_are_not_images_are_noticed_and_skipped(serve):
    calls = [0]

    def frame():
        calls[0] += 1
        if calls[0] == 1:
            raise RuntimeError("render failed")
        if calls[0] == 2:
            return np.zeros((10, 10), np.float64)
        return np.full((20, 30, 3), 90, np.uint8)

    server, notices = serve(frame, fps=50.0)
    status, _, body = until(lambda: (r := request(server, "GET", "/snapshot.jpg"))[0] == 200 and r, "a snapshot")
    assert cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_COLOR).shape == (20, 30, 3)
    assert notices[:2] == [
        "camera server: frame() failed: RuntimeError: render failed",
        "camera server: frame() gave an array of float64 with shape (10, 10), not a BGR or grey uint8 image",
    ]


# -- the Host guard ------------------------------------------------------------------------------


def raw_status_line(address: tuple, request: bytes) -> bytes:
    """The first line of the answer to ``request`` sent as it is."""
    with socket.create_connection(address[:2], timeout=DEADLINE_S) as sock:
        sock.sendall(request)
        return sock.makefile("rb").readline()


def test_a_request_with_two_host_headers_is_refused(serve):
    server, notices = serve(MovingSquare())
    own = f"127.0.0.1:{server.address[1]}"
    for first, second in ((own, "evil.example"), ("evil.example", own), (own, own)):
        for method in ("GET", "POST"):
            request = f"{method} /snapshot.jpg HTTP/1.1\r\nHost: {first}\r\nHost: {second}\r\nContent-Length: 0\r\n\r\n".encode()
            assert raw_status_line(server.address, request).startswith(b"HTTP/1.0 403"), (method, first, second)
    assert notices[0].endswith("more than one Host header")


def test_only_the_servers_own_names_are_served(serve):
    server, notices = serve(MovingSquare(), allow_hosts=("Lab-PC.local",))
    port = server.address[1]
    for host in (f"localhost:{port}", f"127.0.0.1:{port}", f"[::1]:{port}", "lab-pc.local", f"LAB-PC.LOCAL.:{port}"):
        assert request(server, "GET", "/healthz", host=host)[0] == 200, host
    for host in ("evil.example", f"evil.example:{port}", "127.0.0.1.evil.example", "[::1", ""):
        status, _, body = request(server, "GET", "/healthz", host=host)
        assert status == 403 and body.count(b"\n") == 1, host
    assert request(server, "GET", "/camera.mjpg", host="rebound.example")[0] == 403
    assert len(notices) == 6 and "Host 'evil.example' is not a name of this camera" in notices[0]
    assert notices[4].endswith("no Host header")


def test_bound_to_every_address_any_ip_address_will_do_but_no_other_name(serve):
    server, _ = serve(MovingSquare(), host="0.0.0.0")
    assert server.url("/healthz") == f"http://127.0.0.1:{server.address[1]}/healthz"
    assert request(server, "GET", "/healthz", host="10.1.2.3:8080")[0] == 200
    assert request(server, "GET", "/healthz", host="lab.example")[0] == 403


def test_ipv6_loopback(serve):
    try:
        socket.socket(socket.AF_INET6).close()
        server, _ = serve(MovingSquare(), host="::1")
    except (OSError, CameraServerError):
        pytest.skip("no IPv6 loopback here")
    assert server.url("/snapshot.jpg") == f"http://[::1]:{server.address[1]}/snapshot.jpg"
    assert request(server, "GET", "/healthz")[::2] == (200, b"ok\n")
    camera = VideoCaptureCamera(server.url(), open_timeout_s=DEADLINE_S)
    try:
        assert camera.read().image.shape == (HEIGHT, WIDTH, 3)
    finally:
        camera.close()


# -- options, close, and the camera that reads the stream --------------------------------------------


@pytest.mark.parametrize(
    "options, message",
    [
        ({"fps": 0}, "fps must be in (0, 120], got 0"),
        ({"fps": True}, "fps must be in (0, 120], got True"),
        ({"quality": 101}, "JPEG quality must be an integer in 1..100, got 101"),
        ({"quality": 8.5}, "JPEG quality must be an integer in 1..100, got 8.5"),
        ({"port": 70000}, "port must be in 0..65535, got 70000"),
        ({"host": None}, "host must be an address or name"),
        ({"viewer_timeout_s": 0}, "viewer_timeout_s must be a positive number of seconds, got 0"),
        ({"allow_hosts": ("http://lab-pc/",)}, "an allowed host must be a host name or address"),
        ({"host": "203.0.113.1"}, "cannot listen on 203.0.113.1:0: OSError"),
    ],
)
def test_bad_options_are_one_line_errors(options, message):
    with pytest.raises(CameraServerError) as error:
        CameraServer(MovingSquare(), status=dict, **options).start()
    assert message in str(error.value) and "\n" not in str(error.value)


def test_a_port_in_use_is_a_one_line_error(serve):
    server, _ = serve(MovingSquare())
    with pytest.raises(CameraServerError, match=r"cannot listen on 127\.0\.0\.1:\d+: OSError: .*in use"):
        CameraServer(MovingSquare(), status=dict, port=server.address[1]).start()


def test_close_ends_streams_joins_every_thread_and_frees_the_port(serve, clients):
    before = set(threading.enumerate())
    square = MovingSquare()
    server = CameraServer(square, status=dict, fps=20.0).start()
    port = server.address[1]
    camera = VideoCaptureCamera(server.url(), open_timeout_s=DEADLINE_S)
    try:
        viewer = clients(server)
        viewer.part()
        started = time.monotonic()
        server.close()
        assert time.monotonic() - started < 3.0
        assert set(threading.enumerate()) - before == {camera._thread}  # the server's threads are all gone
        with pytest.raises((EOFError, OSError)):
            for _ in range(100):  # the stream ends: what was sent is read, then the connection is closed
                viewer.part()
        # The port is free: a new server (a restarted plant) takes it, and the camera reads it.
        green = MovingSquare(colour=(0, 255, 0))
        serve(green, port=port, fps=20.0)
        until(lambda: np.abs(camera.read().image.astype(int) - (0, 255, 0)).sum(axis=2).min() < 120, "the camera reading the new server", every_s=0.05)
    finally:
        camera.close()
    assert not camera._thread.is_alive()
    server.close()  # a second close does nothing


def test_the_cameras_age_grows_while_the_stream_pauses(serve):
    square = MovingSquare()
    server, _ = serve(square, fps=20.0)
    camera = VideoCaptureCamera(server.url(), open_timeout_s=DEADLINE_S)
    try:
        assert camera.age_s < 1.0
        square.paused.set()
        until(lambda: camera.age_s > 0.5, "the newest frame half a second old")
        stamp = camera.read().stamp
        square.paused.clear()
        until(lambda: camera.age_s < 0.3 and camera.read().stamp > stamp, "new frames after the pause")
    finally:
        camera.close()


def test_a_stream_url_nobody_serves_is_a_one_line_camera_error():
    with socket.socket() as sock:  # a port that was free a moment ago, with no one listening now
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    with pytest.raises(CameraError, match="cannot be opened") as error:
        VideoCaptureCamera(f"http://127.0.0.1:{port}/camera.mjpg", open_timeout_s=2.0)
    assert "\n" not in str(error.value)


def test_notices_are_rate_limited_and_the_rest_counted():
    lines, now = [], [0.0]
    notices = Notices(lines.append, clock=lambda: now[0])
    for i in range(15):
        notices(f"n{i}")
    assert lines == [f"n{i}" for i in range(10)]
    now[0] = 61.0
    notices("later")
    assert lines[10:] == ["camera server: 5 more notices in the last 60 s not shown", "later"]
    Notices(None)("nowhere to go")  # without a log, nothing happens
