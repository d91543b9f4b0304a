"""The console's defences, against a real viser server over real websockets and HTTP.

Other sites' pages and rebound host names get 403; token guessing slows down and locks out
without holding anyone up; a watcher's flood does not delay an operator, and every browser's
commands are rate-bounded; a command that fails unexpectedly is a notification and the run
goes on; client garbage costs one log line, rate-limited.

A ``Client`` is what the console sees of a browser: it connects as the page does (viser's
subprotocol, the page's Origin), reports a camera (viser counts it connected from then on)
and presses controls by their ids. It drains what the server sends without reading it; what
the browser would be told is read off its panel's notifications.
"""

from __future__ import annotations

import http.client
import logging
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgspec
import pytest
import viser
from viser import _messages
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from pushlab.app.console import access, origin_guard, panel
from pushlab.app.console.server import Console
from pushlab.app.console.runner import LabRunner
from pushlab.robots.config import load_lab_config
from pushlab.robots.scenario import known_scenarios, load_scenario

TINY = Path(__file__).resolve().parents[3] / "assets" / "configs" / "tiny.yaml"
TOKEN = "a-long-operator-token"
DEADLINE = 60.0  # s: generous; every wait is on state
SUBPROTOCOL = f"viser-v{viser.__version__}"
CAMERA = _messages.ViewerCameraMessage((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 5.0), 0.9, 0.01, 100.0, 680, 1100, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
OWN = object()  # the console's own origin, for the name the client uses


def wait_for(predicate, what: str, timeout: float = DEADLINE):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")


def make_console(tmp_path: Path, **options) -> Console:
    runner = LabRunner(
        load_lab_config(TINY), load_scenario("open"), scenario_name="open", scenarios=tuple(known_scenarios()),
        seed=0, knowledge_dir=tmp_path / "knowledge",
    )  # fmt: skip
    console = Console(runner, port=0, **options)
    console.start()
    return console


@pytest.fixture
def console(tmp_path):
    """On loopback: every browser operates."""
    console = make_console(tmp_path)
    yield console
    console.stop()


@pytest.fixture
def lab_console(tmp_path):
    """With an operator token: browsers watch until they give it."""
    console = make_console(tmp_path, token=TOKEN)
    yield console
    console.stop()


def encode(message) -> bytes:
    return msgspec.msgpack.encode(message.as_serializable_dict())


def encode_raw(message, **garbage) -> bytes:
    """``message`` with some fields replaced by what viser would never send."""
    return msgspec.msgpack.encode({**message.as_serializable_dict(), **garbage})


def open_socket(console: Console, *, name: str = "127.0.0.1", origin=OWN, **options):
    """A websocket to the console as a page at ``origin`` opens it, through a host called
    ``name`` (a rebound name reaches 127.0.0.1 all the same)."""
    port = console.port
    return connect(
        f"ws://{name}:{port}", sock=socket.create_connection(("127.0.0.1", port), timeout=DEADLINE),
        origin=f"http://{name}:{port}" if origin is OWN else origin, subprotocols=[SUBPROTOCOL],
        open_timeout=DEADLINE, max_size=None, **options,
    )  # fmt: skip


def upgrade_status(console: Console, **where) -> int:
    """101 when the console lets the websocket open, else the status of its refusal."""
    try:
        with open_socket(console, **where):
            return 101
    except InvalidStatus as refused:
        return refused.response.status_code


def page_status(console: Console, host: str, origin: str | None = None) -> int:
    """The status of ``GET /`` with these headers."""
    connection = http.client.HTTPConnection("127.0.0.1", console.port, timeout=DEADLINE)
    try:
        connection.request("GET", "/", headers={"Host": host, **({"Origin": origin} if origin else {})})
        return connection.getresponse().status
    finally:
        connection.close()


class Client:
    """A browser as the console sees it (see the module's docstring)."""

    def __init__(self, console: Console, **where):
        before = set(console.panels)
        self.ws = open_socket(console, **where)
        threading.Thread(target=self._drain, daemon=True).start()
        self.send(CAMERA)
        new = wait_for(lambda: set(console.panels) - before, "the client's panel")
        self.panel = console.panels[new.pop()]
        self.told: list[tuple[float, str, str]] = []  # (when, title, body) of its notifications
        self.panel.notify = lambda title, body, *, ok: self.told.append((time.monotonic(), title, body))

    def _drain(self) -> None:
        try:
            for _ in self.ws:
                pass
        except Exception:  # noqa: BLE001 - the connection closed, however it did
            pass

    def send(self, message) -> None:
        self.ws.send(encode(message))

    def set(self, handle, value) -> None:
        """What the browser sends when the user sets a control (or presses a button of a group)."""
        self.send(_messages.GuiUpdateMessage(handle._impl.uuid, {"value": value}))

    def try_token(self, token: str) -> float:
        """Type a token and press Unlock; when it was sent."""
        self.set(self.panel.token, token)
        sent = time.monotonic()
        self.set(self.panel.unlock, True)
        return sent

    def answers(self, *titles: str) -> list[tuple[float, str, str]]:
        return [told for told in self.told if told[1] in titles]

    def close(self) -> None:
        self.ws.close()


def console_lines(caplog) -> list[str]:
    return [record.getMessage() for record in caplog.records if record.name == "pushlab.console"]


# -- other sites' pages, rebound names -------------------------------------------------------------


def test_a_page_of_another_site_gets_403_and_cannot_operate(console, caplog):
    caplog.set_level(logging.WARNING, "pushlab.console")
    for origin in ("http://evil.example", "https://evil.example", "null", f"http://127.0.0.1:{console.port + 1}"):
        assert upgrade_status(console, origin=origin) == 403, origin
    with pytest.raises(InvalidStatus) as refused:
        open_socket(console, origin="http://evil.example")
    assert refused.value.response.status_code == 403 and b"Origin" in refused.value.response.body
    assert console.panels == {} and console.server.get_clients() == {}
    assert page_status(console, f"127.0.0.1:{console.port}", origin="http://evil.example") == 403  # a cross-site fetch
    lines = console_lines(caplog)
    assert len(lines) == 6 and all("\n" not in line for line in lines)
    assert lines[0].startswith("console: refused a websocket upgrade from 127.0.0.1:")
    assert lines[0].endswith("Origin 'http://evil.example' is not this console's address (--allow-origin adds one)")
    assert lines[-1].startswith("console: refused a page request from 127.0.0.1:")


def test_a_rebound_host_name_gets_403(console):
    name = "rebound.example"  # the attacker's name, resolved to 127.0.0.1: the page's origin and the Host agree
    assert upgrade_status(console, name=name) == 403
    assert page_status(console, f"{name}:{console.port}") == 403
    assert upgrade_status(console, name="127.0.0.1.rebound.example") == 403
    assert console.panels == {}


def test_a_request_with_two_host_headers_is_refused(console, caplog):
    caplog.set_level(logging.WARNING, "pushlab.console")
    own = f"127.0.0.1:{console.port}"
    upgrade = f"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}\r\n"
    for first, second in ((own, "evil.example"), ("evil.example", own), (own, own)):
        for extra in ("", upgrade):
            with socket.create_connection(("127.0.0.1", console.port), timeout=DEADLINE) as sock:
                sock.sendall(f"GET / HTTP/1.1\r\nHost: {first}\r\nHost: {second}\r\n{extra}\r\n".encode())
                assert sock.makefile("rb").readline().startswith(b"HTTP/1.1 403"), (first, second, bool(extra))
    assert sum(line.endswith(": more than one Host header") for line in console_lines(caplog)) == 6
    assert console.panels == {}


def test_the_consoles_own_address_works(console):
    port = console.port
    for name in ("127.0.0.1", "localhost", "LocalHost", "[::1]"):
        assert upgrade_status(console, name=name) == 101, name
        assert page_status(console, f"{name}:{port}") == 200, name
    assert page_status(console, f"127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}") == 200
    # No Origin at all (a program, not a browser): judged by Host alone.
    assert upgrade_status(console, origin=None) == 101
    assert upgrade_status(console, name="rebound.example", origin=None) == 403
    client = Client(console)  # and it operates, on loopback
    client.set(client.panel.run_buttons, "Run")
    wait_for(lambda: console.runner.live.running, "the run started")
    client.close()


def test_allow_origin_and_allow_host_add_to_the_lists(tmp_path):
    console = make_console(tmp_path, allow_hosts=("lab-pc.local",), allow_origins=("http://Dashboard.lab:3000",))
    try:
        assert upgrade_status(console, name="lab-pc.local") == 101
        assert page_status(console, f"lab-pc.local:{console.port}") == 200
        assert upgrade_status(console, origin="http://dashboard.lab:3000") == 101
        assert upgrade_status(console, name="other.local") == 403
        assert upgrade_status(console, origin="http://dashboard.lab:3001") == 403
    finally:
        console.stop()


def test_on_every_address_any_ip_address_will_do_but_no_other_name(tmp_path):
    console = make_console(tmp_path, host="0.0.0.0", token=TOKEN)
    try:
        assert upgrade_status(console, name="192.168.1.20") == 101
        assert upgrade_status(console, name="rebound.example") == 403
        assert upgrade_status(console, name="192.168.1.20", origin="http://evil.example") == 403
    finally:
        console.stop()


def test_the_bound_port_of_port_0_serves_and_guards(console):
    assert console.port != 0 and console.url == f"http://127.0.0.1:{console.port}"
    assert upgrade_status(console) == 101 and upgrade_status(console, origin="http://evil.example") == 403


def test_an_ipv6_console_has_a_bracketed_url(tmp_path):
    try:
        console = make_console(tmp_path, host="::1")
    except OSError:
        pytest.skip("no IPv6 loopback here")
    try:
        assert console.url == f"http://[::1]:{console.port}"
    finally:
        console.stop()


# -- the operator token ----------------------------------------------------------------------------


def test_wrong_tokens_slow_the_next_checks_down(lab_console, monkeypatch):
    monkeypatch.setattr(access, "FIRST_DELAY", 0.2)
    client = Client(lab_console)
    sent = []
    for attempt in range(4):
        sent.append(client.try_token(f"guess-{attempt}"))
        wait_for(lambda: len(client.answers("Wrong token")) == attempt + 1, "the answer")
    answered = [when for when, _, _ in client.answers("Wrong token")]
    waits = [a - s for s, a in zip(sent, answered)]
    assert waits[1] >= 0.2 and waits[2] >= 0.4 and waits[3] >= 0.8, waits  # lower bounds: each check waits that long at least
    # One check at a time: a second press while one waits is refused at once.
    sent = client.try_token(TOKEN)
    client.set(client.panel.unlock, True)
    wait_for(lambda: client.answers("Controls stay locked"), "the second press refused")
    assert "under way" in client.answers("Controls stay locked")[0][2]
    unlocked = wait_for(lambda: client.answers("Controls unlocked"), "the right token accepted")
    assert unlocked[0][0] - sent >= 1.6  # after four wrong ones, the right one waited too
    assert lab_console.access.may_operate(client.panel.id)


def test_ten_wrong_tokens_lock_the_address_out_but_not_the_right_token(lab_console, monkeypatch, caplog):
    caplog.set_level(logging.WARNING, "pushlab.console")
    monkeypatch.setattr(access, "FIRST_DELAY", 0.01)
    monkeypatch.setattr(access, "MAX_DELAY", 0.5)
    for attempt in range(access.LOCKOUT):  # a new connection for each guess, from the operator's address
        guesser = Client(lab_console)
        guesser.try_token(f"guess-{attempt}")
        wait_for(lambda: guesser.answers("Wrong token"), "the answer")
        guesser.close()
    assert any(line.startswith("console: 10 wrong operator tokens from 127.0.0.1 within 10 minutes: ") for line in console_lines(caplog))
    operator = Client(lab_console)  # the operator, at the same address, with the right token
    sent = operator.try_token(TOKEN)
    (unlocked,) = wait_for(lambda: operator.answers("Controls unlocked"), "the right token accepted")
    assert unlocked[0] - sent >= 0.5  # it waited as every check from a locked-out address does
    assert operator.answers("Checking the token")[0][2] == "The answer comes in 0.5 s."
    assert lab_console.access.may_operate(operator.panel.id)


def test_a_watchers_waiting_check_does_not_refuse_the_operator_at_its_address(lab_console, monkeypatch):
    monkeypatch.setattr(access, "FIRST_DELAY", 600.0)
    watcher = Client(lab_console)
    watcher.try_token("guess")
    wait_for(lambda: watcher.answers("Wrong token"), "the first answer")
    watcher.try_token("guess again")  # its check now waits 600 s
    wait_for(lambda: watcher.answers("Checking the token"), "the watcher's check under way")
    operator = Client(lab_console)  # same address (127.0.0.1)
    operator.try_token(TOKEN)
    wait_for(lambda: operator.answers("Controls unlocked"), "the operator unlocked")
    assert not operator.answers("Controls stay locked")
    assert not lab_console.access.may_operate(watcher.panel.id)


def test_a_token_check_waiting_holds_up_no_one(lab_console, monkeypatch):
    operator = Client(lab_console)
    operator.try_token(TOKEN)
    wait_for(lambda: operator.answers("Controls unlocked"), "the operator unlocked")
    monkeypatch.setattr(access, "FIRST_DELAY", 600.0)
    guesser = Client(lab_console)
    guesser.try_token("guess")
    wait_for(lambda: guesser.answers("Wrong token"), "the first answer")
    guesser.try_token("guess again")  # now waits 600 s, on viser's event loop
    operator.set(operator.panel.run_buttons, "Run")
    wait_for(lambda: lab_console.runner.live.running, "the operator's command applied")
    assert len(guesser.answers("Wrong token")) == 1  # the guesser is still waiting


# -- floods --------------------------------------------------------------------------------------


FLOODER = """
import sys
import msgspec
from websockets.sync.client import connect

port, subprotocol, camera, presses = int(sys.argv[1]), sys.argv[2], bytes.fromhex(sys.argv[3]), int(sys.argv[4])
with connect(f"ws://127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}", subprotocols=[subprotocol], max_size=None) as ws:
    ws.send(camera)
    uuid = sys.stdin.readline().strip()
    press = msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": "Reset round"}})
    for sent in range(1, presses + 1):
        ws.send(press)
        if sent % 1000 == 0:
            print(sent, flush=True)
"""


@pytest.mark.slow
@pytest.mark.alone  # its deadline is wall time
def test_a_watchers_flood_does_not_delay_the_operator(lab_console, monkeypatch, caplog):
    """The watcher floods from another process, as another machine would: the measure is the
    console's, not this process's threads competing with it."""
    caplog.set_level(logging.WARNING, "pushlab.console")
    operator = Client(lab_console)
    operator.try_token(TOKEN)
    wait_for(lambda: operator.answers("Controls unlocked"), "the operator unlocked")
    presses = 20_000
    before = set(lab_console.panels)
    flooder = subprocess.Popen(
        [sys.executable, "-c", FLOODER, str(lab_console.port), SUBPROTOCOL, encode(CAMERA).hex(), str(presses)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        new = wait_for(lambda: set(lab_console.panels) - before, "the watcher's panel")
        watcher = lab_console.panels[new.pop()]
        queued, told, read = [], [], []
        monkeypatch.setattr(watcher, "submit", queued.append)
        monkeypatch.setattr(watcher, "notify", lambda title, body, *, ok: told.append(title))
        allowed = watcher.allowed
        monkeypatch.setattr(watcher, "allowed", lambda: read.append(1) or allowed())
        started = time.monotonic()
        flooder.stdin.write(watcher.run_buttons._impl.uuid + "\n")
        flooder.stdin.flush()
        while int(flooder.stdout.readline()) < presses // 4:  # the flood under way
            pass
        began = time.monotonic()
        operator.set(operator.panel.run_buttons, "Run")
        wait_for(lambda: lab_console.runner.live.running, "the operator's command applied")
        took = time.monotonic() - began
        assert flooder.wait(DEADLINE) == 0
    finally:
        flooder.kill()
    # Queued behind the flood it took 3.9 s; unqueued it takes about 0.1 s (the soak checks 0.5 s
    # on a quiet machine; here a generous bound, so that a busy machine cannot fail the test).
    assert took < 2.0, took
    # Every press was refused, and cheaply: no command, a few notifications, not 20,000; and
    # the server read only its pace of them, leaving the rest to wait in TCP's buffers.
    wait_for(lambda: watcher.id not in lab_console.panels, "the watcher gone")
    elapsed = time.monotonic() - started
    assert queued == [] and 1 <= len(told) <= panel.NOTICE_BURST + panel.NOTICES_PER_S * elapsed + 1
    assert {title.split(" (x")[0] for title in told} == {"Watching only"}  # the refusals between counted in: "Watching only (x812)"
    assert 0 < len(read) <= origin_guard.MESSAGE_BURST + origin_guard.MESSAGES_PER_S * elapsed + 1, (len(read), elapsed)
    (paced,) = [line for line in console_lines(caplog) if "messages a second" in line]
    assert paced.startswith("console: 127.0.0.1:") and paced.endswith("sends over 200 messages a second: read at that pace")


def test_each_browser_gets_a_bounded_rate_of_commands(console, monkeypatch):
    client = Client(console)
    submitted = []
    monkeypatch.setattr(client.panel, "submit", submitted.append)
    began = time.monotonic()
    for _ in range(500):
        client.set(client.panel.run_buttons, "Step")
    client.set(client.panel.kb_name, "rate-done.npz")
    wait_for(lambda: client.panel.kb_name.value == "rate-done.npz", "the presses handled")
    elapsed = time.monotonic() - began
    assert panel.COMMAND_BURST <= len(submitted) <= panel.COMMAND_BURST + panel.COMMANDS_PER_S * elapsed + 1
    assert client.answers("Too fast")


# -- failures and garbage -------------------------------------------------------------------------


def test_a_command_that_fails_unexpectedly_is_a_notification_and_the_run_goes_on(console, monkeypatch, caplog):
    caplog.set_level(logging.WARNING, "pushlab.console")

    def out_of_memory(path):
        raise MemoryError

    monkeypatch.setattr(console.runner.live, "_load_learner", out_of_memory)
    (console.runner.live.knowledge_dir).mkdir(parents=True)
    (console.runner.live.knowledge_dir / "huge.npz").write_bytes(b"\0" * 64)
    client = Client(console)
    wait_for(lambda: "huge.npz" in client.panel.kb_choice.options, "the file offered in the menu")
    client.set(client.panel.kb_choice, "huge.npz")
    client.set(client.panel.kb_load, True)
    (refused,) = wait_for(lambda: client.answers("Refused"), "the failure told to the browser")
    assert refused[2] == "LoadKnowledge failed (MemoryError); the run goes on"
    assert f"console: browser {client.panel.id}: LoadKnowledge failed (MemoryError); the run goes on" in console_lines(caplog)
    assert console.runner._thread.is_alive()
    client.set(client.panel.run_buttons, "Run")
    wait_for(lambda: console.runner.snapshot().step >= 3, "the run stepping on")


GARBAGE = [
    ("a text frame", "not bytes"),
    ("bytes that are not msgpack", b"\xc1\xc1\xc1"),
    ("an unknown message type", msgspec.msgpack.encode({"type": "NoSuchMessage"})),
    ("a message missing its fields", msgspec.msgpack.encode({"type": "GuiUpdateMessage"})),
]


@pytest.mark.parametrize("what, frame", GARBAGE, ids=[g[0] for g in GARBAGE])
def test_garbage_is_one_line_and_no_traceback(console, caplog, capfd, what, frame):
    caplog.set_level(logging.WARNING, "pushlab.console")
    client = Client(console)
    client.ws.send(frame)
    line = wait_for(lambda: console_lines(caplog), "the log line")[0]
    assert line.startswith("console: 127.0.0.1:") and "\n" not in line, line
    assert "Traceback" not in capfd.readouterr().err


def test_garbage_inside_good_messages_is_one_line_and_no_traceback(console, caplog, capfd):
    caplog.set_level(logging.WARNING, "pushlab.console")
    client = Client(console)
    client.send(_messages.GuiUpdateMessage(client.panel.speed._impl.uuid, {"no_such_property": 1}))
    client.send(_messages.GuiUpdateMessage(client.panel.speed._impl.uuid, {"value": "fast"}))
    click = _messages.ScenePointerMessage("click", (0.0, 0.0, 5.0), (0.0, 0.0, -1.0), ((0.5, 0.5),), None)
    client.ws.send(encode_raw(click, ray_origin=[0.0, 5.0]))
    client.ws.send(encode_raw(CAMERA, position=[0.0, 5.0]))
    lines = wait_for(lambda: len(console_lines(caplog)) >= 4 and console_lines(caplog), "four log lines")
    assert all("\n" not in line for line in lines), lines
    assert "Traceback" not in capfd.readouterr().err
    client.set(client.panel.run_buttons, "Run")  # and the connection still works
    wait_for(lambda: console.runner.live.running, "the run started")


def test_garbage_lines_are_rate_limited(console, caplog, monkeypatch):
    caplog.set_level(logging.WARNING, "pushlab.console")
    for _ in range(origin_guard.LOG_LINES + 15):
        upgrade_status(console, origin="http://evil.example")
    wait_for(lambda: len(console_lines(caplog)) == origin_guard.LOG_LINES, "the lines within the limit")
    assert len(console_lines(caplog)) == origin_guard.LOG_LINES
    clock = [time.monotonic() + origin_guard.LOG_WINDOW]
    monkeypatch.setattr(console.guard.log, "_clock", lambda: clock[0])
    upgrade_status(console, origin="http://evil.example")
    line = wait_for(lambda: console_lines(caplog)[origin_guard.LOG_LINES :], "a line in the next window")[0]
    assert line.endswith("(15 more lines left out before this one)"), line
