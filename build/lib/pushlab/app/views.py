"""The console's learning and agents views, shared by every browser.

Q tables of the current state, visited states, the GA's last population, arbitration counts,
steps and reward per round, and the agents with their recent messages (the paper's section 3). Everything
is drawn from runner snapshots; nothing here touches the lab.
"""

from __future__ import annotations

import numpy as np
import viser

from pushlab.app.heatmaps import ga_image, q_image, visited_image
from pushlab.app.snapshot import Snapshot
from pushlab.core.arbitration import GA, RL

BLANK = np.full((10, 10, 3), 255, np.uint8)


class LearningViews:
    def __init__(self, server: viser.ViserServer, *, order: float = 100.0):
        gui = server.gui
        self.status = gui.add_markdown("", order=order)
        tabs = gui.add_tab_group(order=order + 1)
        with tabs.add_tab("Q tables"):
            self.arbitration = gui.add_markdown("")
            self.q_caption = gui.add_markdown("")
            self.q_images = [gui.add_image(BLANK, label="robot", format="png") for _ in range(4)]
            self.visited_caption = gui.add_markdown("")
            self.visited = gui.add_image(BLANK, label="visited states", format="png")
        with tabs.add_tab("GA"):
            self.ga_caption = gui.add_markdown("")
            self.ga = gui.add_image(BLANK, label="fitness", format="png")
        with tabs.add_tab("Rounds"):
            empty = (np.zeros(0), np.zeros(0))
            self.steps_chart = gui.add_uplot(empty, ({"label": "round"}, {"label": "steps", "stroke": "blue"}), title="steps per round", aspect=2.0)
            self.reward_chart = gui.add_uplot(empty, ({"label": "round"}, {"label": "reward", "stroke": "green"}), title="reward per round", aspect=2.0)
        with tabs.add_tab("Agents"):
            self.agents = gui.add_markdown("")
        with tabs.add_tab("Camera"):
            self.camera_caption = gui.add_markdown("Vision is not in the loop: the agents read the simulator's ground truth.")
            self.camera = gui.add_image(BLANK, label="camera, with the detections", format="jpeg", jpeg_quality=80, visible=False)
        self._rounds_shown = -1
        self._ga_step = None

    def update(self, snap: Snapshot) -> None:
        speed = "as fast as possible" if snap.steps_per_s is None else f"{snap.steps_per_s:g} steps/s"
        state = "running" if snap.running else "paused"
        self.status.content = (
            f"**{snap.scenario}** · {snap.algorithm} · {snap.mode} · seed {snap.seed} · {state} "
            f"({speed}; {snap.measured_steps_per_s:.0f} steps/s when stepping)  \n"
            f"round {snap.round}, step {snap.step}, reward {snap.last_reward:+.2f}, tau {snap.tau:.3f}"
            + (f"  \ncamera: {snap.vision}" if snap.vision is not None else "")
        )
        self.q_caption.content = (
            f"Q in state {snap.state} (red frame: the actions chosen; {len(snap.actions)} actions: pushes at angle/force, then sweep, hold)"
        )
        for handle, view in zip(self.q_images, snap.q):
            handle.image = q_image(view.values, view.chosen, view.probabilities)
            handle.label = f"{view.robot}: Q over " + ("its actions" if view.values.ndim == 1 else "(a1, a2)")
            handle.visible = True
        for handle in self.q_images[len(snap.q):]:
            handle.visible = False
        winner = {RL: "RL", GA: "GA", None: "nobody yet"}[snap.mechanism]
        self.arbitration.content = f"This step: **{winner}** wins · so far RL {snap.counts.get(RL, 0)}, GA {snap.counts.get(GA, 0)}"
        self.visited_caption.content = (
            f"{int(snap.visited.sum())} states visited; rows: goal direction bin, columns: occupied sectors (0-{snap.visited.shape[1] - 1})"
        )
        self.visited.image = visited_image(snap.visited, snap.current_cell)
        if snap.ga is not None and snap.ga.step != self._ga_step:
            ga = snap.ga
            self.ga.image = ga_image(ga.history, ga.winner)
            outcome = "the sweep" if ga.sweep else f"individual {ga.winner}"
            self.ga_caption.content = (
                f"Last GA search: step {ga.step}, {ga.history.shape[0]} generations, winner {outcome} "
                f"(fitness {ga.history[-1, ga.winner]:.2f}); column 0 (red bar) is the sweep individual"
            )
            self._ga_step = ga.step
        elif snap.ga is None:
            self.ga_caption.content = "The GA has not won a step yet."
        if len(snap.round_steps) != self._rounds_shown:
            x = np.arange(len(snap.round_steps), dtype=float)
            self.steps_chart.data = (x, np.array(snap.round_steps, dtype=float))
            self.reward_chart.data = (x, np.array(snap.round_rewards, dtype=float))
            self._rounds_shown = len(snap.round_steps)
        self.agents.content = _agents_markdown(snap)
        if snap.camera is not None:
            self.camera.image = snap.camera
            self.camera.visible = True
            self.camera_caption.content = f"Vision in the loop: {snap.vision}"


def _agents_markdown(snap: Snapshot) -> str:
    lines = [f"{len(snap.agents)} agents: " + ", ".join(f"`{a}`" for a in snap.agents), "", "| step | from | to | message |", "| --- | --- | --- | --- |"]
    for m in reversed(snap.messages):
        to = "all" if m.recipient == "*" else m.recipient
        summary = m.summary.replace("|", "/")
        lines.append(f"| {m.step} | {m.sender} | {to} | {m.kind}: {summary} |")
    return "\n".join(lines)
