"""The lab console: a viser server on a running lab (`pushlab serve`).

Threads: the runner owns the lab and steps it; viser's own threads run the browsers'
callbacks, which only queue commands; the publisher here draws the latest snapshot into the
scene and the status line (one batch per snapshot, in ``server.atomic()``, at most ``SCENE_HZ``
times a second, less with many browsers) and the views (at most ``VIEWS_HZ``, one batch too), and
hands replies to the browsers. What goes to every browser is encoded once for all of them
(``broadcast``). A slow or stalled browser therefore
costs the simulation nothing but the drawing, which does not depend on the simulation's speed.

The server answers only this console's own pages (``origin_guard``: other sites' pages and
rebound host names get 403), and what a browser sends is handled on viser's event loop
(``panel``, ``_on_click``): one browser's flood does not queue up ahead of another's commands.
"""

from __future__ import annotations

import contextlib
import logging
import errno
import io
import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser
from viser import _messages

from .access import Access
from .broadcast import share_encoding
from .origin_guard import Guard, guarded
from .panel import VIEWS_ORDER, BrowserPanel, ControlPanel
from .owner import OwnerThread
from .scene import SCALE, LabScene, floor_point
from .views import LearningViews

log = logging.getLogger("pushlab.console")

SCENE_HZ = 30.0
# Each browser's window of messages is encoded once for all (``broadcast``), but viser still sends
# it browser by browser from its event loop: the scene's rate falls as browsers join, so that scene
# updates times browsers stay within this budget per second (ten browsers: 8 Hz).
SCENE_BUDGET = 80.0
MIN_SCENE_HZ = 5.0
VIEWS_HZ = 4.0
CAMERA_FOV = 0.9  # rad, vertical
TYPICAL_WINDOW = (1400, 850)  # px
PANEL_WIDTH = 420  # px: the control panel floats over the right of the view
MARGIN = 1.06  # the arena and a margin fill the free part of the view
NOTICE_BAND = 110  # px kept clear at the top of the view: viser shows its notifications there
COMPARE_GAP = 80.0  # world units between the two arenas of compare mode


def top_down_view(arena: tuple[float, float], width_px: int, height_px: int) -> tuple[tuple, tuple]:
    """(look_at, position) of a camera looking straight down at the floor, with the arena and
    the label under it filling the part of a width x height window left of the panel and
    below the notifications' band."""
    w, h = arena
    free = width_px - PANEL_WIDTH if width_px > 2 * PANEL_WIDTH else width_px
    px_per_unit = min(free / (MARGIN * w), (height_px - NOTICE_BAND) / (MARGIN * h + 40))
    view_w, view_h = width_px / px_per_unit, height_px / px_per_unit  # world units the window shows
    centre_x = w / 2 - free / (2 * px_per_unit) + view_w / 2
    centre_y = h / 2 - 15 + NOTICE_BAND / (2 * px_per_unit)  # room for the label under the arena, the band above
    distance = view_h * SCALE / 2 / math.tan(CAMERA_FOV / 2)
    return (centre_x * SCALE, centre_y * SCALE, 0.0), (centre_x * SCALE, centre_y * SCALE, distance)


def _same_pose(a, b) -> bool:
    return all(np.allclose(x, y, atol=1e-3) for x, y in zip(a, b))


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


# Builds a browser's panel: (console, client, its address) -> the panel.
PanelMaker = Callable[["Console", viser.ClientHandle, "str | None"], BrowserPanel]


def control_panel(console: Console, client: viser.ClientHandle, address: str | None) -> ControlPanel:
    """The live lab's panel."""
    runner = console.runner
    snapshot = runner.snapshot()
    panel = ControlPanel(
        client, submit=runner.submit, access=console.access, scenarios=snapshot.scenarios, snapshot=snapshot,
        max_obstacle_size=runner.config.physics.max_obstacle_size, address=address,
    )  # fmt: skip
    if runner.robots is not None:
        panel.add_robots(runner.robots)
    return panel



@dataclass
class _Published:
    """What the publisher last sent: the snapshots' versions in the scene and in the views, and when."""

    scene: tuple[int, ...] = ()
    views: tuple[int, ...] = ()
    views_at: float = 0.0
    links_at: float = 0.0

class Console:
    def __init__(
        self, runner: OwnerThread, *, host: str = "127.0.0.1", port: int = 8080, token: str | None = None,
        allow_hosts: tuple[str, ...] = (), allow_origins: tuple[str, ...] = (), make_panel: PanelMaker = control_panel,
    ):  # fmt: skip
        """``allow_hosts``, ``allow_origins``: more names browsers may reach the console by, and
        more origins whose pages may use it (``origin_guard``); ``runner``: a ``LabRunner`` or a
        ``ReplayRunner``, with the panel ``make_panel`` builds for it."""
        self.runner = runner
        self.make_panel = make_panel
        self.host = host
        self.access = Access(token)
        self.guard = Guard(host, allow_hosts, allow_origins)
        if port != 0:
            _check_free(host, port)
        with guarded(self.guard), contextlib.redirect_stdout(io.StringIO()):  # viser prints its own banner; we print ours
            self.server = viser.ViserServer(host=host, port=port, label="PushLab", verbose=False)
        if port != 0 and self.server.get_port() != port:  # taken in between: viser moved to the next port
            self.stop_server()
            raise PortTaken(f"port {port} on {host} is taken (is another console running? choose one with --port)")
        self.port = self.server.get_port()
        self.shared_windows = share_encoding(self.server)
        self._block_share_url()
        self.server.gui.configure_theme(show_share_button=False, show_logo=False, control_width="large", brand_color=(40, 90, 220))
        self.server.scene.set_up_direction("+y")
        self._fitted: dict[int, tuple] = {}
        self._fits: dict[int, object] = {}
        self.compare = len(runner.snapshots()) > 1  # two labs side by side (app/console/compare.py)
        self._place_camera(runner.snapshot().arena)
        self.scenes = [LabScene(self.server, name_algorithm=self.compare)]
        if self.compare:
            self.scenes.append(LabScene(self.server, "/compare", self._compare_offset(), name_algorithm=True))
        self.views = LearningViews(self.server, order=VIEWS_ORDER, compare=self.compare)
        self.panels: dict[int, ControlPanel] = {}
        self._panels_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self.server.scene.on_click()(self._on_click)
        self.server.scene.on_click(modifier="shift")(self._on_shift_click)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host  # an IPv6 address
        return f"http://{host}:{self.port}"

    def _block_share_url(self) -> None:
        """Viewers cannot open the console to the internet: the share-URL request is dropped."""
        handlers = self.server._websock_server._incoming_handlers
        handlers.pop(_messages.ShareUrlRequest, None)
        handlers.pop(_messages.ShareUrlDisconnect, None)

    def _place_camera(self, arena: tuple[float, float]) -> None:
        """The initial camera, for a typical window; each browser's is fitted to its own window
        (``_fit_camera``)."""
        camera = self.server.initial_camera
        camera.fov = CAMERA_FOV
        self._arena = arena
        look_at, position = top_down_view(self._extent(), *TYPICAL_WINDOW)
        camera.position, camera.look_at = position, look_at
        camera.up = (0.0, 1.0, 0.0)
        self._initial_pose = (position, look_at)

    def _compare_offset(self) -> float:
        """How far right of the first arena compare mode draws the second, in world units."""
        return self._arena[0] + COMPARE_GAP

    def _extent(self) -> tuple[float, float]:
        """The floor the camera shows: the arena, or compare mode's two side by side."""
        w, h = self._arena
        return (w + self._compare_offset(), h) if self.compare else (w, h)

    def _fit_camera(self, client: viser.ClientHandle) -> None:
        """Keep the browser's camera fitted to its window while the user has not moved it: at
        its first report, whenever it is back at the initial pose (the browser's start-up and
        its "reset view" put it there) and when the arena changes. A camera the user moved
        is left alone."""

        def fit(camera) -> None:
            with self._unreadable(client.client_id, "a camera report"):
                refit(camera)

        def refit(camera) -> None:
            if camera.image_width <= 0 or camera.image_height <= 0:
                return
            look_at, position = top_down_view(self._extent(), camera.image_width, camera.image_height)
            now = (camera.position, camera.look_at)
            if _same_pose(now, (position, look_at)):
                return
            ours = self._fitted.get(client.client_id)
            if ours is not None and not _same_pose(now, ours) and not _same_pose(now, self._initial_pose):
                return
            self._fitted[client.client_id] = (position, look_at)
            with client.atomic():
                camera.fov = CAMERA_FOV
                camera.up_direction = (0.0, 1.0, 0.0)
                camera.position = position  # first: moving the camera moves its look-at point too
                camera.look_at = look_at

        self._fits[client.client_id] = fit
        client.camera.on_update(fit)
        fit(client.camera)  # the browser may have reported its size before it counted as connected

    def _arena_changed(self, arena: tuple[float, float]) -> None:
        self._place_camera(arena)
        for scene in self.scenes[1:]:
            scene.offset = self._compare_offset()  # drawn there when the new layout is built
        for client_id, fit in list(self._fits.items()):
            client = self.server.get_clients().get(client_id)
            if client is not None:
                fit(client.camera)

    # -- browsers ------------------------------------------------------------------------------

    def _connect(self, client: viser.ClientHandle) -> None:
        panel = self.make_panel(self, client, self._address(client))
        with self._panels_lock:
            self.panels[client.client_id] = panel
        self._fit_camera(client)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._panels_lock:
            self.panels.pop(client.client_id, None)
        self._fits.pop(client.client_id, None)
        self._fitted.pop(client.client_id, None)
        self.access.forget(client.client_id)

    def _address(self, client: viser.ClientHandle) -> str | None:
        """The browser's IP address, from viser's record of its connection (None if it is gone already)."""
        connection = self.server._websock_server._live_connections.get(client.client_id)
        address = getattr(connection, "remote_address", None)
        return address[0] if address else None

    # Coroutine functions: viser runs them at once on its event loop, not behind other browsers'
    # callbacks in its thread pool.
    async def _on_click(self, event) -> None:
        self._click(event, shift=False)

    async def _on_shift_click(self, event) -> None:
        self._click(event, shift=True)

    def _click(self, event, *, shift: bool) -> None:
        with self._panels_lock:
            panel = self.panels.get(event.client_id)
        point = None
        with self._unreadable(event.client_id, "a click"):
            point = floor_point(event.ray_origin, event.ray_direction)
        if panel is None or point is None:
            return
        snaps, (x, y) = self.runner.snapshots(), point
        if self.compare and x > self._arena[0] + COMPARE_GAP / 2:  # on the second arena: in its own coordinates
            panel.click(snaps[1], x - self._compare_offset(), y, shift)
        else:
            panel.click(snaps[0], x, y, shift)

    @contextlib.contextmanager
    def _unreadable(self, client_id: int, what: str):
        """Something a browser sent that the console cannot read (a client sending garbage) costs
        one log line, not a traceback."""
        try:
            yield
        except (TypeError, ValueError, IndexError) as error:
            self.guard.log(f"browser {client_id}: {what} the console cannot read ({type(error).__name__})")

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
        """Publish until stopped. A publish that fails is logged and the next one publishes the
        snapshots again: a console left on for a day must not freeze on one error (viser 1.1's
        message buffer wakes its event loop from this thread with an asyncio.Event, which is
        not thread-safe, and can raise "deque mutated during iteration" after the message was
        buffered). The scene and the views still skip what they did send."""
        shown = _Published()
        while not self._stop.is_set():
            started = time.perf_counter()
            try:
                self._publish(shown, started)
            except Exception:
                log.exception("console: a publish failed; publishing goes on")
                shown = _Published()
            self._stop.wait(max(0.0, 1.0 / self.scene_hz() - (time.perf_counter() - started)))

    def _publish(self, shown: _Published, started: float) -> None:
        """Send what changed since ``shown`` (updated in place)."""
        snaps = self.runner.snapshots()
        snap = snaps[0]
        if snap.arena != self._arena:
            self._arena_changed(snap.arena)
        versions = tuple(s.version for s in snaps)
        views_due = versions != shown.views and started - shown.views_at >= 1.0 / VIEWS_HZ
        if versions != shown.scene:
            # One batch per snapshot: every node of the step and the status line naming it.
            with self.server.atomic():
                for scene, drawn in zip(self.scenes, snaps):
                    scene.update(drawn, whole_trail=views_due)
                self.views.show_status(*snaps)
            shown.scene = versions
        if views_due:
            with self.server.atomic():  # one window to every browser, encoded once for all (``broadcast``)
                self.views.update(*snaps)
            with self._panels_lock:
                panels = list(self.panels.values())
            for panel in panels:
                panel.sync(snap)
            shown.views, shown.views_at = versions, started
        if self.runner.robots is not None and started - shown.links_at >= 1.0 / VIEWS_HZ:  # links change while the lab waits on them
            with self._panels_lock:
                panels = list(self.panels.values())
            for panel in panels:
                panel.show_links()
            shown.links_at = started
        self._send_replies()

    def scene_hz(self) -> float:
        with self._panels_lock:
            browsers = len(self.panels)
        return max(MIN_SCENE_HZ, min(SCENE_HZ, SCENE_BUDGET / max(1, browsers)))

    def _send_replies(self) -> None:
        """The lab's replies to the browsers, and the refusals each browser's notice rate held back."""
        while self.runner.replies:
            reply = self.runner.replies.popleft()
            with self._panels_lock:  # a reply to nobody in particular (the lab's own news) goes to everyone
                panels = list(self.panels.values()) if reply.client is None else [self.panels.get(reply.client)]
            for panel in panels:
                if panel is not None:
                    panel.notify("Done" if reply.ok else "Refused", reply.text, ok=reply.ok)
        with self._panels_lock:
            panels = list(self.panels.values())
        for panel in panels:
            panel.show_held_refusals()
