"""The lab console: a viser server on a running lab (`pushlab serve`).

Threads: the runner owns the lab and steps it; viser's own threads run the browsers'
callbacks, which only queue commands; the publisher here draws the latest snapshot into the
scene (batched in ``server.atomic()``, at most ``SCENE_HZ`` times a second, less with many browsers)
and the views (at most ``VIEWS_HZ``), and hands replies to the browsers. A slow or stalled browser therefore
costs the simulation nothing but the drawing, which does not depend on the simulation's speed.
"""

from __future__ import annotations

import contextlib
import errno
import io
import math
import socket
import threading
import time

import viser
from viser import _messages

from app.access import Access
from app.panel import ControlPanel
from app.runner import LabRunner
from app.scene import SCALE, LabScene, floor_point
from app.views import LearningViews

SCENE_HZ = 30.0
# viser encodes every message once per browser: the scene's rate falls as browsers join, so that
# scene updates times browsers stay within this budget per second (ten browsers: 8 Hz).
SCENE_BUDGET = 80.0
MIN_SCENE_HZ = 5.0
VIEWS_HZ = 4.0
CAMERA_FOV = 0.9  # rad, vertical


class PortTaken(OSError):
    pass


def _check_free(host: str, port: int) -> None:
    """``PortTaken`` unless (host, port) can be bound now (viser would silently take the next port)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server will: TIME_WAIT is no obstacle
        try:
            probe.bind((host, port))
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise PortTaken(f"port {port} on {host} is taken (is another console running? choose one with --port)") from None
            raise OSError(f"cannot listen on {host}:{port}: {error.strerror}") from None


class Console:
    def __init__(self, runner: LabRunner, *, host: str = "127.0.0.1", port: int = 8080, token: str | None = None):
        self.runner = runner
        self.host = host
        self.access = Access(token)
        if port != 0:
            _check_free(host, port)
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own banner; we print ours
            self.server = viser.ViserServer(host=host, port=port, label="PushLab", verbose=False)
        if port != 0 and self.server.get_port() != port:  # taken in between: viser moved to the next port
            self.stop_server()
            raise PortTaken(f"port {port} on {host} is taken (is another console running? choose one with --port)")
        self.port = self.server.get_port()
        self._block_share_url()
        self.server.gui.configure_theme(show_share_button=False, control_width="large", brand_color=(40, 90, 220))
        self.server.scene.set_up_direction("+y")
        self._place_camera(runner.snapshot())
        self.scene = LabScene(self.server)
        self.views = LearningViews(self.server)
        self.panels: dict[int, ControlPanel] = {}
        self._panels_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self.server.scene.on_click()(lambda event: self._click(event, shift=False))
        self.server.scene.on_click(modifier="shift")(lambda event: self._click(event, shift=True))

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def _block_share_url(self) -> None:
        """Viewers cannot open the console to the internet: the share-URL request is dropped."""
        handlers = self.server._websock_server._incoming_handlers
        handlers.pop(_messages.ShareUrlRequest, None)
        handlers.pop(_messages.ShareUrlDisconnect, None)

    def _place_camera(self, snap) -> None:
        """Top-down, the arena filling the view (the panel floats over the right-hand side)."""
        w, h = snap.arena
        camera = self.server.initial_camera
        camera.fov = CAMERA_FOV
        distance = 1.2 * h * SCALE / 2 / math.tan(CAMERA_FOV / 2)
        centre = (w * SCALE * 0.70, h * SCALE * 0.52)
        camera.look_at = (*centre, 0.0)
        camera.position = (*centre, distance)
        camera.up = (0.0, 1.0, 0.0)

    # -- browsers ------------------------------------------------------------------------------

    def _connect(self, client: viser.ClientHandle) -> None:
        snap = self.runner.snapshot()
        panel = ControlPanel(
            client, submit=self.runner.submit, access=self.access, scenarios=self.runner.scenarios, snapshot=snap,
            max_obstacle_size=self.runner.config.physics.max_obstacle_size,
        )  # fmt: skip
        with self._panels_lock:
            self.panels[client.client_id] = panel

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._panels_lock:
            self.panels.pop(client.client_id, None)
        self.access.forget(client.client_id)

    def _click(self, event, *, shift: bool) -> None:
        with self._panels_lock:
            panel = self.panels.get(event.client_id)
        point = floor_point(event.ray_origin, event.ray_direction)
        if panel is None or point is None:
            return
        panel.click(self.runner.snapshot(), *point, shift)

    # -- publishing -------------------------------------------------------------------------------

    def start(self) -> None:
        self.runner.start()
        self._thread = threading.Thread(target=self._publish_loop, name="pushlab-publisher", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.runner.stop()
        self.stop_server()

    def stop_server(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()

    def _publish_loop(self) -> None:
        scene_version = views_version = -1
        views_at = 0.0
        while not self._stop.is_set():
            started = time.perf_counter()
            snap = self.runner.snapshot()
            if snap.version != scene_version:
                with self.server.atomic():
                    self.scene.update(snap)
                scene_version = snap.version
            if snap.version != views_version and started - views_at >= 1.0 / VIEWS_HZ:
                with self.server.atomic():
                    self.scene.update_slow(snap)
                self.views.update(snap)
                with self._panels_lock:
                    panels = list(self.panels.values())
                for panel in panels:
                    panel.sync(snap)
                views_version, views_at = snap.version, started
            self._send_replies()
            self._stop.wait(max(0.0, 1.0 / self.scene_hz() - (time.perf_counter() - started)))

    def scene_hz(self) -> float:
        with self._panels_lock:
            browsers = len(self.panels)
        return max(MIN_SCENE_HZ, min(SCENE_HZ, SCENE_BUDGET / max(1, browsers)))

    def _send_replies(self) -> None:
        while self.runner.replies:
            reply = self.runner.replies.popleft()
            with self._panels_lock:
                panel = self.panels.get(reply.client)
            if panel is not None:
                panel.notify("Done" if reply.ok else "Refused", reply.text, ok=reply.ok)
