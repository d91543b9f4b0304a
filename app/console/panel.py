"""One browser's control panel: run controls, live parameters, knowledge base, obstacle tool.

Each browser gets its own panel, so a watcher's panel can be locked while an operator's is
not. Callbacks only turn what the browser sent into a checked command and queue it; a
value the console refuses, or a browser without operator rights, gets a notification and
changes nothing. ``sync`` shows the lab's settings when another operator changed them.

What a browser sends costs the console next to nothing, however much it sends: the callbacks
run at once on viser's event loop (never queued in viser's thread pool, where one browser's
flood would hold up everyone's commands), a refusal is a check and, now and then, a
notification (at most NOTICE_BURST at once, NOTICES_PER_S after that; the refusals between
are counted into the next one: ``notices``), and each browser's commands reach the lab at
most COMMANDS_PER_S a second (in bursts of COMMAND_BURST).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import viser

from . import commands as cmd
from .access import Access, TokenRefused
from .obstacle_tool import TOOL_MODES, ObstacleTool
from .export import rounds_csv, send_scene_png
from .notices import RefusalNotices
from .overwrite import SecondPress
from .rate import Rate
from .snapshot import Snapshot
from ...core.qlearning import ALGORITHMS

FASTEST = "as fast as possible"
KEEP_OBSTACLES = "keep dropped obstacles in the next rounds"
SAVE_FLOOR = "Save this floor as a scenario"
ESTOP, CLEAR_ESTOP = "E-STOP", "Clear E-STOP"
KB_LOAD, KB_SAVE = "Load and evaluate", "Save the tables as they are"
NO_KNOWLEDGE_BASE = "(none yet)"
KB_MENU_HINT = "ready-trained demos (trained under the shipped paper.yaml), then the files saved in the knowledge folder"
RECORD, STOP_RECORDING = "Record", "Stop recording"
RECORD_HINT = "record every step from now on (scene, actions, Q tables) into this session's folder, for pushlab replay"
EXPORT_ROUNDS = "Rounds (CSV)"
EXPORT_SCENE = "Scene (PNG)"
COMMANDS_PER_S = 30.0  # per browser: more than a hand on a slider sends
COMMAND_BURST = 60
NOTICES_PER_S = 0.5  # refusals shown to a browser that keeps provoking them
NOTICE_BURST = 3
# Where a panel's parts sit around the learning views (views.LearningViews, at VIEWS_ORDER):
# the run buttons (and the E-STOP) above them, the folders below, so that the views a tab shows
# are in sight without scrolling the panel at 1024 x 768; the folders are a scroll away.
VIEWS_ORDER = 100.0
ABOVE_VIEWS = 10.0
BELOW_VIEWS = 200.0


def from_browser(react: Callable[[object], None]):
    """``react`` as a viser callback: a coroutine function, which viser runs at once on its event
    loop (a plain function waits in its thread pool, behind every other browser's callbacks), and
    only for what a browser sent (``sync`` setting a value calls the callbacks too, and is no
    command). ``react`` checks and queues: it never waits."""

    async def callback(event) -> None:
        if event.client is not None:
            react(event)

    return callback


class BrowserPanel:
    """What every browser's panel has: the operator token (when the console asks for one),
    the commands it sends, checked, within their rate, and the notifications it shows."""

    def __init__(self, client: viser.ClientHandle, *, submit: Callable[[cmd.Command], None], access: Access, address: str | None = None):
        """``address``: the browser's IP address (wrong tokens are counted per address too)."""
        self.client = client
        self.id = client.client_id
        self.address = address
        self.submit = submit
        self.access = access
        self._notice = None  # the notification shown last
        self._commands = Rate(COMMANDS_PER_S, COMMAND_BURST)
        self._notices = RefusalNotices(NOTICES_PER_S, NOTICE_BURST)
        self._locked = False
        self._shown: dict[str, object] = {}  # the lab's values as this browser shows them
        self.inputs: list = []  # what a watcher cannot use
        gui = client.gui
        if access.token is not None:
            with gui.add_folder("Operator", order=BELOW_VIEWS - 1):  # a watcher's panel starts with the views
                self.token = gui.add_text("token", "", hint="the operator token printed when the console started")
                self.unlock = gui.add_button("Unlock controls")
                self.unlock.on_click(self._unlock)
                self.who = gui.add_markdown("Watching: enter the operator token to control the run.")

    # -- operator rights ---------------------------------------------------------------------------

    async def _unlock(self, _event) -> None:
        """Check the token after the wait ``Access`` asks for (asleep on viser's event loop:
        other browsers go on meanwhile); the token is the field's when the wait ends, so one
        corrected during the wait is the one checked."""
        try:
            wait = self.access.begin_check(self.id, self.address)
        except TokenRefused as refusal:
            self._refuse("Controls stay locked", str(refusal))
            return
        if wait:
            self.notify("Checking the token", f"The answer comes in {wait:g} s.", ok=True)
        await asyncio.sleep(wait)
        if self.access.grant(self.id, self.token.value, self.address):
            self._lock_inputs(False)
            self.who.content = "Operating: you control the run and the obstacles."
            self.token.value = ""
            self.notify("Controls unlocked", "You can now control the run.", ok=True)
        else:
            self.notify("Wrong token", "The controls stay locked; each wrong token makes the next check wait longer.", ok=False)

    def _lock_inputs(self, locked: bool) -> None:
        self._locked = locked
        for handle in self.inputs:
            if isinstance(handle, viser.GuiButtonGroupHandle):
                handle.visible = not locked  # button groups cannot be disabled: a watcher does not see them
            else:
                handle.disabled = locked

    def allowed(self) -> bool:
        """May this browser send a command now: it operates, and it is within its rate."""
        if not self.access.may_operate(self.id):
            self._refuse("Watching only", "Enter the operator token to control the run.")
            return False
        if not self._commands.allow():
            self._shown.clear()  # the next sync shows the lab's values over those dropped
            self._refuse("Too fast", f"At most {COMMANDS_PER_S:g} commands a second: some were dropped.")
            return False
        return True

    def _refuse(self, title: str, body: str) -> None:
        """Tell the browser what was refused; when it has been told often enough lately, with
        the next notice (``show_held_refusals``), counted with the others held."""
        notice = self._notices.refused(title, body)
        if notice is not None:
            self.notify(notice.title, notice.body, ok=False)

    def show_held_refusals(self) -> None:
        """Tell the browser of the refusals held back by the rate, once it allows a notice
        (called by the console's publisher a few times a second)."""
        notice = self._notices.held()
        if notice is not None:
            self.notify(notice.title, notice.body, ok=False)

    # -- sending commands ---------------------------------------------------------------------------

    def _send(self, make: Callable[[], cmd.Command]) -> None:
        if not self.allowed():
            return
        try:
            command = make()
        except cmd.BadCommand as error:
            self._refuse("Refused", str(error))
            return
        self.submit(command)

    def add_export(self) -> None:
        """The Export folder: the rounds as CSV and the scene as a picture, for everyone (read-only)."""
        with self.client.gui.add_folder("Export", order=BELOW_VIEWS + 5, expand_by_default=False):
            self.export = self.client.gui.add_button_group("", (EXPORT_ROUNDS, EXPORT_SCENE))
            self.export.on_click(from_browser(lambda e: self._on_export(e.target.value)))

    def _on_export(self, which: str) -> None:
        if not self._commands.allow():  # read-only, so watchers too; but not as often as one likes
            self._refuse("Too fast", f"At most {COMMANDS_PER_S:g} requests a second.")
        elif which == EXPORT_ROUNDS:
            self.client.send_file_download("rounds.csv", rounds_csv(self._snapshot), save_immediately=True)
        elif which == EXPORT_SCENE:
            send_scene_png(self.client, lambda reason: self._refuse("No picture", reason))

    def notify(self, title: str, body: str, *, ok: bool) -> None:
        """Tell this browser, in place of what it was last told: one notification at a time
        fits the band above the arena (viser stacks them at the top left)."""
        if self._notice is not None and not self._notice._impl.removed:
            self._notice.remove()  # a message even when it has closed by itself: harmless
        self._notice = self.client.add_notification(title, body, auto_close_seconds=4.0 if ok else 8.0, color="green" if ok else "red")


class ControlPanel(BrowserPanel):
    """The live lab's panel."""

    def __init__(
        self,
        client: viser.ClientHandle,
        *,
        submit: Callable[[cmd.Command], None],
        access: Access,
        scenarios: tuple[str, ...],
        snapshot: Snapshot,
        max_obstacle_size: float,
        knowledge_name: str = "knowledge.npz",
        address: str | None = None,
    ):
        super().__init__(client, submit=submit, access=access, address=address)
        self.scenarios = scenarios
        self.tool = ObstacleTool()
        gui = client.gui
        self.run_buttons = gui.add_button_group("", ("Run", "Pause", "Step", "Reset round"), order=ABOVE_VIEWS)
        self.run_buttons.on_click(from_browser(lambda e: self._on_run_button(e.target.value)))
        with gui.add_folder("Run", order=BELOW_VIEWS):
            self.fastest = gui.add_checkbox(FASTEST, snapshot.steps_per_s is None)
            self.speed = gui.add_slider("steps/s", min=1, max=200, step=1, initial_value=snapshot.steps_per_s or 10)
            self.fastest.on_update(from_browser(lambda _: self._send_speed()))
            self.speed.on_update(from_browser(lambda _: self._send_speed()))
            self.mode = gui.add_dropdown("mode", cmd.MODES, initial_value=snapshot.mode)
            self.mode.on_update(from_browser(lambda _: self._send(lambda: cmd.SetMode(self.id, self.mode.value))))
            self.record = gui.add_button(RECORD, hint=RECORD_HINT, icon=viser.Icon.PLAYER_RECORD, color="gray")
            self.record.on_click(from_browser(lambda _: self._send(lambda: cmd.SetRecording(self.id, self._snapshot.recording is None))))
            self.recording_saved = gui.add_markdown("")
        # Folded at first, as are the folders below: the panel stays short.
        with gui.add_folder("Setup", order=BELOW_VIEWS + 1, expand_by_default=False):
            self.algorithm = gui.add_dropdown("algorithm", ALGORITHMS, initial_value=snapshot.algorithm)
            self.algorithm.on_update(from_browser(lambda _: self._send(lambda: cmd.SetAlgorithm(self.id, self.algorithm.value))))
            self.scenario = gui.add_dropdown("scenario", scenarios, initial_value=snapshot.scenario)
            self.scenario.on_update(
                from_browser(lambda _: self._send(lambda: cmd.SetScenario(self.id, self.scenario.value, self.scenarios)))
            )
            self.seed = gui.add_number("seed", snapshot.seed, min=0, max=cmd.MAX_SEED, step=1)
            self.apply_seed = gui.add_button("Restart with this seed")
            self.apply_seed.on_click(from_browser(lambda _: self._send(lambda: cmd.SetSeed(self.id, self.seed.value))))
        with gui.add_folder("Parameters", order=BELOW_VIEWS + 2, expand_by_default=False):
            self.rl_probability = gui.add_slider("P(RL wins)", min=0, max=1, step=0.05, initial_value=snapshot.rl_probability)
            self.epsilon = gui.add_slider("epsilon (learning rate)", min=0.05, max=1, step=0.05, initial_value=snapshot.epsilon)
            self.mu = gui.add_slider("mu (discount)", min=0, max=0.99, step=0.01, initial_value=snapshot.mu)
            self.tau = gui.add_number("tau (temperature)", round(snapshot.tau, 3), min=0.001, max=100, step=0.001)
            for name in ("rl_probability", "epsilon", "mu", "tau"):
                handle = getattr(self, name)
                handle.on_update(from_browser(lambda _, name=name, handle=handle: self._send_parameter(name, handle.value)))
        with gui.add_folder("Knowledge base", order=BELOW_VIEWS + 3, expand_by_default=False):
            self.knowledge_bases = snapshot.knowledge_bases
            self.kb_choice = gui.add_dropdown("knowledge base", self.knowledge_bases or (NO_KNOWLEDGE_BASE,), hint=KB_MENU_HINT)
            self.kb_load = gui.add_button(KB_LOAD)
            self.kb_load.on_click(from_browser(lambda _: self._load_knowledge()))
            self.kb_name = gui.add_text("save as", knowledge_name, hint="a file name in the console's knowledge folder")
            self.kb_save = gui.add_button(KB_SAVE)
            self._kb_press = SecondPress()
            self.kb_save.on_click(from_browser(lambda _: self._send(lambda: self._save(cmd.SaveKnowledge, self.kb_name.value, self._kb_press))))
        with gui.add_folder("Obstacles", order=BELOW_VIEWS + 4, expand_by_default=False):
            gui.add_markdown("Click the floor to drop an obstacle (shift-click: a fixed post); click one to remove it.")
            self.tool_mode = gui.add_dropdown("click does", TOOL_MODES, initial_value=self.tool.mode)
            self.tool_mode.on_update(from_browser(lambda _: setattr(self.tool, "mode", self.tool_mode.value)))
            self.fixed_kind = gui.add_checkbox("fixed post (else removable block)", False)
            self.fixed_kind.on_update(from_browser(lambda _: setattr(self.tool, "fixed", bool(self.fixed_kind.value))))
            self.size = gui.add_number("size (post radius / block side)", self.tool.size, min=4, max=max_obstacle_size, step=1)
            self.size.on_update(from_browser(lambda _: self._set_size()))
            self.random_blocks = gui.add_checkbox("random removable blocks", snapshot.random_blocks)
            self.random_blocks.on_update(
                from_browser(lambda _: self._send(lambda: cmd.SetRandomBlocks(self.id, self.random_blocks.value)))
            )
            self.keep_obstacles = gui.add_checkbox(KEEP_OBSTACLES, snapshot.keep_obstacles)
            self.keep_obstacles.on_update(
                from_browser(lambda _: self._send(lambda: cmd.SetKeepObstacles(self.id, self.keep_obstacles.value)))
            )
            self.floor_name = gui.add_text("scenario file", "floor.yaml", hint="a file name in the console's knowledge folder")
            self.save_floor = gui.add_button(SAVE_FLOOR)
            self._floor_press = SecondPress()
            self.save_floor.on_click(from_browser(lambda _: self._send(lambda: self._save(cmd.SaveFloor, self.floor_name.value, self._floor_press))))
        self.add_export()
        self.inputs = [
            self.run_buttons, self.fastest, self.speed, self.mode, self.record, self.algorithm, self.scenario, self.seed, self.apply_seed,
            self.rl_probability, self.epsilon, self.mu, self.tau, self.kb_choice, self.kb_load, self.kb_name, self.kb_save,
            self.tool_mode, self.fixed_kind, self.size, self.random_blocks, self.keep_obstacles, self.floor_name, self.save_floor,
        ]  # fmt: skip
        self._lock_inputs(not access.may_operate(self.id))
        self.sync(snapshot)

    # -- sending commands ---------------------------------------------------------------------------

    def add_robots(self, robots) -> None:
        """The Robots folder, for robots over the network: each one's link, and the E-STOP.

        The E-STOP goes to the robots from here, at once, not behind the lab's step (which may
        be waiting on a robot); it latches every robot's e-stop and pauses the lab. Clear
        unlatches them; the robots stay stopped until the lab runs again."""
        self.robots = robots
        gui = self.client.gui
        with gui.add_folder("Robots", order=ABOVE_VIEWS - 1):  # the E-STOP in sight, first
            self.estop = gui.add_button(ESTOP, color="red", icon=viser.Icon.HAND_STOP, hint="stop every robot now (latched until cleared)")
            self.estop.on_click(from_browser(lambda _: self._estop()))
            self.clear_estop = gui.add_button(CLEAR_ESTOP, hint="unlatch the robots' e-stop; they stay stopped until the lab runs")
            self.clear_estop.on_click(from_browser(lambda _: self._clear_estop()))
            self.links = gui.add_markdown("")
        self.inputs += [self.estop, self.clear_estop]
        self._lock_inputs(self._locked)

    def _estop(self) -> None:
        if self.allowed():
            self.robots.estop()
            self.submit(cmd.Pause(self.id))

    def _clear_estop(self) -> None:
        if self.allowed():
            self.robots.clear()

    def show_links(self) -> None:
        """Each robot's link and the camera as they are now (called by the console a few times a second)."""
        lines = [f"- **{d.name}**: {d.describe()}" for d in self.robots.drivers]
        text = "\n".join([*lines, f"- **camera**: {self.robots.describe_camera()}"])
        if self.links.content != text:
            self.links.content = text

    def _lock_inputs(self, locked: bool) -> None:
        super()._lock_inputs(locked)
        self.speed.disabled = locked or bool(self.fastest.value)  # no pace to set while it runs as fast as it can

    def _on_run_button(self, which: str) -> None:
        kinds = {"Run": cmd.Run, "Pause": cmd.Pause, "Step": cmd.SingleStep, "Reset round": cmd.ResetRound}
        if which in kinds:
            self._send(lambda: kinds[which](self.id))

    def _send_parameter(self, name: str, value) -> None:
        self._send(lambda: cmd.SetParameters(self.id, **{name: value}))

    def _send_speed(self) -> None:
        self._send(lambda: cmd.SetSpeed(self.id, None if self.fastest.value else self.speed.value))

    def _save(self, kind: type[cmd.SaveFloor | cmd.SaveKnowledge], name, presses: SecondPress) -> cmd.Command:
        """A save of ``name``, replacing an existing file when this press confirms it (``overwrite``)."""
        kind(self.id, name)  # a bad name is refused before it counts as a press
        return kind(self.id, name, replace=presses.replaces(name))

    def _load_knowledge(self) -> None:
        if self.kb_choice.value != NO_KNOWLEDGE_BASE:
            self._send(lambda: cmd.LoadKnowledge(self.id, self.kb_choice.value))
        elif self.allowed():
            self._refuse("Refused", "No knowledge base to load yet: save the tables first.")

    def _set_size(self) -> None:
        try:
            self.tool.size = cmd.number("size", self.size.value, 4, self.size.max)
        except cmd.BadCommand as error:
            self._refuse("Refused", str(error))

    def click(self, snapshot: Snapshot, x: float, y: float, shift: bool) -> None:
        if not self.allowed():
            return
        try:
            command, note = self.tool.click(self.id, snapshot.obstacles, x, y, shift=shift)
        except cmd.BadCommand as error:
            command, note = None, None
            self._refuse("Refused", str(error))
        if note:
            self.notify("Obstacles", note, ok=True)
        if command is not None:
            self.submit(command)

    # -- showing the lab's settings --------------------------------------------------------------------

    def sync(self, snap: Snapshot) -> None:
        """Show settings another operator (or a loaded knowledge base) changed; a value this
        browser is editing is left alone until the lab's value changes."""
        self._snapshot = snap
        shown = {
            "fastest": snap.steps_per_s is None,
            "speed": snap.steps_per_s,
            "mode": snap.mode,
            "algorithm": snap.algorithm,
            "scenario": snap.scenario,
            "seed": snap.seed,
            "rl_probability": snap.rl_probability,
            "epsilon": snap.epsilon,
            "mu": snap.mu,
            "tau": round(snap.tau, 3),  # it falls as the robots learn: the field shows the value in force
            "random_blocks": snap.random_blocks,
            "keep_obstacles": snap.keep_obstacles,
        }
        if snap.scenarios != self.scenarios:  # a floor saved here, by this browser or another
            self.scenarios = snap.scenarios
            self.scenario.options = snap.scenarios
        if snap.knowledge_bases != self.knowledge_bases:  # tables saved here
            self.knowledge_bases = snap.knowledge_bases
            self.kb_choice.options = snap.knowledge_bases or (NO_KNOWLEDGE_BASE,)
        for name, value in shown.items():
            if self._shown.get(name, object()) != value:
                self._shown[name] = value
                if value is not None:
                    getattr(self, name).value = value
        self.speed.disabled = self._locked or snap.steps_per_s is None
        label = RECORD if snap.recording is None else f"{STOP_RECORDING} ({snap.recording:,} steps)"
        if self.record.label != label:
            self.record.label = label
            self.record.color = "gray" if snap.recording is None else "red"
        saved = f"Last recording: `{snap.recording_saved}`" if snap.recording_saved else ""
        if self.recording_saved.content != saved:
            self.recording_saved.content = saved
