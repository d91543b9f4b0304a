"""One browser's panel in a replay: play, pause, step back and forth, the speed, and sliders
over the recording's steps and rounds. Nothing here changes the recording; a click on the
floor is told so."""

from __future__ import annotations

from collections.abc import Callable

import viser

from . import commands as cmd
from .access import Access
from .panel import ABOVE_VIEWS, BELOW_VIEWS, BrowserPanel, from_browser
from .snapshot import Snapshot

PLAY, PAUSE, BACK, FORWARD = "Play", "Pause", "Step back", "Step"
MAX_REPLAY_SPEED = 500  # steps/s on the slider


class ReplayPanel(BrowserPanel):
    def __init__(
        self, client: viser.ClientHandle, *, submit: Callable[[cmd.Command], None], access: Access, snapshot: Snapshot,
        rows: int, rounds: Callable[[int], int], round_count: int, address: str | None = None,
    ):  # fmt: skip
        """``rows``: the recording's steps; ``rounds``: the recorded round a row is in, of ``round_count``."""
        super().__init__(client, submit=submit, access=access, address=address)
        self.round_of = rounds
        gui = client.gui
        self.buttons = gui.add_button_group("", (PLAY, PAUSE, BACK, FORWARD), order=ABOVE_VIEWS)
        self.buttons.on_click(from_browser(lambda e: self._on_button(e.target.value)))
        with gui.add_folder("Replay", order=BELOW_VIEWS):
            gui.add_markdown("A recording, as it was: the floor and the tables cannot be changed here.")
            self.speed = gui.add_slider("steps/s", min=1, max=MAX_REPLAY_SPEED, step=1, initial_value=min(snapshot.steps_per_s, MAX_REPLAY_SPEED))
            self.speed.on_update(from_browser(lambda _: self._send(lambda: cmd.SetSpeed(self.id, self.speed.value))))
            self.step = gui.add_slider("step (of all rounds)", min=0, max=max(rows - 1, 1), step=1, initial_value=0, disabled=rows < 2)
            self.step.on_update(from_browser(lambda _: self._send(lambda: cmd.Seek(self.id, self.step.value))))
            self.round = gui.add_slider(
                "round (as recorded)", min=0, max=max(round_count - 1, 1), step=1, initial_value=0, disabled=round_count < 2,
                hint="jumps to the round's first step",
            )  # fmt: skip
            self.round.on_update(from_browser(lambda _: self._send(lambda: cmd.SeekRound(self.id, self.round.value))))
        self.add_export()
        self.inputs = [self.buttons, self.speed, self.step, self.round]
        self._lock_inputs(not access.may_operate(self.id))
        self.sync(snapshot)

    def _on_button(self, which: str) -> None:
        kinds = {PLAY: cmd.Run, PAUSE: cmd.Pause, BACK: cmd.StepBack, FORWARD: cmd.SingleStep}
        if which in kinds:
            self._send(lambda: kinds[which](self.id))

    def click(self, snapshot: Snapshot, x: float, y: float, shift: bool) -> None:
        self._refuse("Replay", "A replay shows the floor as it was recorded: obstacles cannot be dropped or removed here.")

    def sync(self, snap: Snapshot) -> None:
        """Follow the shared cursor and speed; a value this browser is moving is left alone until
        the replay's changes."""
        self._snapshot = snap
        row = int(snap.replay_row)
        shown = {"step": row, "round": self.round_of(row), "speed": min(snap.steps_per_s, MAX_REPLAY_SPEED)}
        for name, value in shown.items():
            if self._shown.get(name, object()) != value:
                self._shown[name] = value
                getattr(self, name).value = value
