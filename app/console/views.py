"""The console's learning and agents views, shared by every browser.

Q tables of the current state, visited states, the GA's last population, arbitration counts,
steps per round (with their moving average and the untrained rounds' mean) and reward per
step, and the agents with their recent messages (the paper's section 3). Everything
is drawn from runner snapshots; nothing here touches the lab.
"""

from __future__ import annotations

import numpy as np
import viser

from .compare import COMPARED
from .heatmaps import ga_image, visited_image
from .ideas import SEE_IDEAS, ideas_markdown
from .legend import legend_markdown
from .message_words import agent_in_words
from .q_plots import q_figure_aspect, q_figure_json
from .rounds import RoundsSoFar
from .snapshot import Snapshot
from .verdict import paired_rounds, verdict
from ...core.arbitration import GA, RL
from ...core.decision import OUTSIDE

BLANK = np.full((10, 10, 3), 255, np.uint8)
MOVING_AVERAGE = 10  # rounds
# Steps between the round axis's ticks: whole rounds only.
ROUND_TICKS = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000)
ROUND_AXIS = {"label": "round", "incrs": ROUND_TICKS}
AVERAGE = f"mean of the last {MOVING_AVERAGE}"  # a moving average's label, drawn once two rounds are there to average
STEPS_SERIES = (
    {"label": "round"},
    {"label": "steps", "stroke": "#1f6fd1", "points": {"show": True, "size": 4}, "width": 1},
    {"label": AVERAGE, "stroke": "#111111", "width": 2},
    {"label": "untrained mean", "stroke": "#999999", "dash": [6, 4], "width": 2, "show": False},
)
REWARD_SERIES = ({"label": "round"}, {"label": "reward per step", "stroke": "#2a9d3a", "points": {"show": True, "size": 4}})
COMPARE_COLOURS = ("#1f6fd1", "#d1491f")  # the first lab's, the second's


def round_scales(x: np.ndarray) -> dict:
    """The rounds charts' x scale for the rounds numbered ``x``: round numbers, not time (uPlot's
    default), over a range the console sets. Left to itself, viser's chart keeps the x range
    relative to the data it first drew; a chart first drawn with no round yet (its tab opened
    at round 0, or drawn while hidden) keeps a NaN range for good and shows one point, or none.
    A range given here turns that off: the chart is redrawn over it whenever a round is added."""
    low, high = (float(x[0]), float(x[-1])) if len(x) else (1.0, 1.0)
    return {"x": {"time": False, "range": (low - 0.5, high + 0.5)}}


def compare_series(algorithms: tuple[str, str], quantity: str, average: bool) -> tuple[dict, ...]:
    """Compare mode's chart series: per lab its values (and their moving average), in its colour."""
    series: list[dict] = [{"label": "round"}]
    for name, colour in zip(algorithms, COMPARE_COLOURS):
        series.append({"label": f"{name}: {quantity}", "stroke": colour, "points": {"show": True, "size": 3}, "width": 1})
        if average:
            series.append({"label": f"{name}: {AVERAGE}", "stroke": colour, "width": 3})
    return tuple(series)


def averages_shown(series: tuple[dict, ...], rounds: int) -> tuple[dict, ...]:
    """``series`` with their moving averages drawn only from two rounds on: over one round there
    is nothing to average."""
    return tuple({**s, "show": rounds >= 2} if s["label"].endswith(AVERAGE) else s for s in series)


NO_CAMERA = (
    "No camera frame to show: vision is not in the loop, so the agents read the simulator's ground truth. "
    "To put the camera in the loop, start the console with the config's `vision.in_loop: true` "
    "(for instance `pushlab serve --set vision.in_loop=true`), or drive real robots, watched by their camera, "
    "with `pushlab serve --robots FILE` (see `docs/real-robots.md`)."
)
EMPTY_FIGURE = '{"data":[],"layout":{}}'
Q_HELP = (
    "A push is named by its side of the box, its point on that side and its force; then sweep and hold. "
    "Red frame: the actions chosen; bars: the probabilities the robot drew from. Dark grey: cannot be chosen "
    "(in robot 2's table: excluded, robot 1 took that spot). Hover a cell for its Q and P(a); the corner "
    "button enlarges a table. " + SEE_IDEAS
)
FITNESS = (
    "Fitness: how good a strategy looks for the state now, from 0 to 1 (a strong push towards the goal that turns "
    "the box little and keeps off obstacles); the sweep scores the config's C when a block is in the path."
)
NO_GA_YET = f"The GA has not won a step yet. {FITNESS} {SEE_IDEAS}"
NO_GA_IN_RECORDINGS = f"A recording keeps who won each step (the Q tables tab says), not the GA's populations. {SEE_IDEAS}"
AGENTS_INTRO = (
    "The agents talk only through messages: the vision agent says where everything is, the learner chooses the step's "
    "plan, each robot's assistant turns it into a command for its robot, and each robot reports back. Newest first."
)


class PlotlyJson:
    """A figure as viser's Plotly handle reads it: only its JSON (see ``q_plots``)."""

    def __init__(self, text: str):
        self.text = text

    def to_json(self) -> str:
        return self.text


class LearningViews:
    """``compare``: compare mode's two labs; the rounds charts overlay theirs, the other views
    show the first lab."""

    def __init__(self, server: viser.ViserServer, *, order: float = 100.0, compare: bool = False):
        gui = server.gui
        self.status = gui.add_markdown("", order=order + 2)  # below the views: the tables and charts come first
        tabs = gui.add_tab_group(order=order + 1)
        with tabs.add_tab("Legend"):
            self.legend = gui.add_markdown(legend_markdown())
        with tabs.add_tab("Ideas"):
            self.ideas = gui.add_markdown("")
        with tabs.add_tab("Q tables"):
            self.arbitration = gui.add_markdown("")
            self.q_caption = gui.add_markdown("")
            self.q_plots = [gui.add_plotly(PlotlyJson(EMPTY_FIGURE), visible=False) for _ in range(4)]
            self.q_help = gui.add_markdown(Q_HELP)
            self.visited_caption = gui.add_markdown("")
            self.visited = gui.add_image(BLANK, label="visited states", format="png")
        with tabs.add_tab("GA"):
            self.ga_caption = gui.add_markdown("")
            self.ga = gui.add_image(BLANK, label="fitness", format="png")
        with tabs.add_tab("Rounds"):
            self.verdict = gui.add_markdown("", visible=compare)
            self.rounds_caption = gui.add_markdown("")
            steps_series, reward_series = STEPS_SERIES, REWARD_SERIES
            if compare:
                steps_series, reward_series = compare_series(COMPARED, "steps", True), compare_series(COMPARED, "reward per step", False)
            self._steps_series = steps_series = averages_shown(steps_series, 0)
            empty = tuple(np.zeros(0) for _ in steps_series)
            self.steps_chart = gui.add_uplot(
                empty, steps_series, title="steps per round", scales=round_scales(np.zeros(0)), axes=(ROUND_AXIS, {"label": "steps"}), aspect=2.0,
            )  # fmt: skip
            self.reward_chart = gui.add_uplot(
                tuple(np.zeros(0) for _ in reward_series), reward_series, title="reward per step", scales=round_scales(np.zeros(0)),
                axes=(ROUND_AXIS, {"label": "reward per step"}), aspect=2.0,
            )  # fmt: skip
        with tabs.add_tab("Agents"):
            self.agents = gui.add_markdown("")
        with tabs.add_tab("Camera"):
            self.camera_caption = gui.add_markdown(NO_CAMERA)
            self.camera = gui.add_image(BLANK, label="camera, with the detections", format="jpeg", jpeg_quality=80, visible=False)
        self._rounds_shown: tuple[int, ...] = ()  # the finished rounds the charts show
        self._ga_step = None
        self._replay = False  # what the legend's how-to is for

    def show_status(self, snap: Snapshot, twin: Snapshot | None = None) -> None:
        """The status line of ``snap`` (and compare mode's ``twin``): sent with the scene, in the
        same batch as the floor's labels, so that it names the step they show."""
        pace = "as fast as possible" if snap.steps_per_s is None else f"at {snap.steps_per_s:g} steps a second"
        state = ("running " if snap.running else "paused; runs ") + pace
        if snap.replay is not None:
            head = f"**replay** of {snap.replay} · **{snap.scenario}** · {snap.algorithm} · {state.replace('running', 'playing').replace('runs', 'plays')}"
        else:
            head = f"**{snap.scenario}** · {snap.algorithm} · {snap.mode} · seed {snap.seed} · {state} (this machine manages {snap.measured_steps_per_s:.0f} a second)"
        self.status.content = (
            f"{head}  \n"
            f"round {snap.round}, step {snap.step}, reward {snap.last_reward:+.2f}, tau {snap.tau:.3f}"
            + (f"  \ncamera: {snap.vision}" if snap.vision is not None else "")
            + (f"  \n**{twin.algorithm}** beside it: round {twin.round}, step {twin.step}, tau {twin.tau:.3f}" if twin is not None else "")
        )

    def update(self, snap: Snapshot, twin: Snapshot | None = None) -> None:
        """Show ``snap`` in the views (the status line: ``show_status``); in compare mode ``twin`` is the second lab's."""
        self.q_caption.content = f"Q in state {snap.state}: {state_in_words(snap)}."
        first = snap.q[0].robot
        for handle, view in zip(self.q_plots, snap.q):
            handle.figure = PlotlyJson(q_figure_json(view, snap.actions, first))
            handle.aspect = q_figure_aspect(view)
            handle.visible = True
        for handle in self.q_plots[len(snap.q):]:
            handle.visible = False
        winner = {RL: "RL", GA: "GA", OUTSIDE: "the environment's agents", None: "nobody yet"}[snap.mechanism]
        self.arbitration.content = f"This step: **{winner}** wins · so far RL {snap.counts.get(RL, 0)}, GA {snap.counts.get(GA, 0)}"
        self.visited_caption.content = (
            f"{int(snap.visited.sum())} states visited; rows: the goal's direction bin (0 at the top), columns: how many "
            f"sectors hold an obstacle (0-{snap.visited.shape[1] - 1}, left to right); framed: the state now"
        )
        self.visited.image = visited_image(snap.visited, snap.current_cell)
        if snap.ga is not None and (snap.ga.round, snap.ga.step) != self._ga_step:
            ga = snap.ga
            self.ga.image = ga_image(ga.history, ga.winner)
            outcome = "the sweep" if ga.sweep else f"individual {ga.winner}"
            generations, population = ga.history.shape
            self.ga_caption.content = (
                f"Last GA search: round {ga.round} · step {ga.step}; {generations} generation{'s' if generations > 1 else ''} "
                f"(rows, first at the top) of {population} individuals (columns; S, red bar: the sweep); "
                f"winner {outcome}, framed (fitness {ga.history[-1, ga.winner]:.2f}; fitness from "
                f"{ga.history.min():.2f}, dark, to {ga.history.max():.2f}, yellow). {FITNESS} {SEE_IDEAS}"
            )
            self._ga_step = (ga.round, ga.step)
        elif snap.ga is None:
            self.ga_caption.content = NO_GA_IN_RECORDINGS if snap.replay is not None else NO_GA_YET
        if twin is not None:
            self.rounds_caption.content = _compare_caption(snap, twin)
            self._compare_charts(snap, twin)
        else:
            self.rounds_caption.content = _rounds_caption(snap)
            self._rounds_charts(snap)
        ideas = ideas_markdown(snap)
        if ideas != self.ideas.content:  # its numbers changed: most snapshots change none of them
            self.ideas.content = ideas
        agents = agents_markdown(snap)
        if agents != self.agents.content:
            self.agents.content = agents
        replay = snap.replay is not None
        if replay != self._replay:
            self.legend.content = legend_markdown(replay=replay)
            self._replay = replay
        if snap.camera is not None:
            self.camera.image = snap.camera
            self.camera.visible = True
            self.camera_caption.content = f"Vision in the loop: {snap.vision}"
        elif replay:
            self.camera_caption.content = "A recording holds no camera frames: the replay shows the floor as the run had it."
        elif snap.vision is not None:
            self.camera_caption.content = f"Vision in the loop: {snap.vision}; waiting for the camera's frame."
        else:
            self.camera_caption.content = NO_CAMERA

    def _rounds_charts(self, snap: Snapshot) -> None:
        rounds = snap.rounds
        if (rounds.finished,) == self._rounds_shown:
            return
        x, steps, moving, reference = rounds_series(rounds)
        shown = bool(reference.size) and not np.isnan(reference[0])
        self._show_series(averages_shown((*STEPS_SERIES[:3], {**STEPS_SERIES[3], "show": shown}), rounds.finished))
        self._draw_rounds((x, steps, moving, np.nan_to_num(reference, nan=0.0)), (x, reward_per_step(rounds)))
        self._rounds_shown = (rounds.finished,)

    def _compare_charts(self, snap: Snapshot, twin: Snapshot) -> None:
        """Both labs' rounds over one x axis, as ``verdict.paired_rounds`` sets them side by side
        (the faster lab's later rounds come as the other catches up)."""
        paired = paired_rounds(snap.rounds, twin.rounds)
        self.verdict.content = verdict(paired, (snap.algorithm, twin.algorithm))
        shown = (snap.rounds.finished, twin.rounds.finished)
        if shown == self._rounds_shown:
            return
        steps, rewards = [], []
        for lab in paired.labs:
            _, lab_steps, moving, _ = rounds_series(lab, x=paired.x)
            steps += [lab_steps, moving]
            rewards.append(reward_per_step(lab))
        self._show_series(averages_shown(self._steps_series, paired.count))
        self._draw_rounds((paired.x, *steps), (paired.x, *rewards))
        self._rounds_shown = shown

    def _show_series(self, series: tuple[dict, ...]) -> None:
        if series != tuple(self.steps_chart.series):
            self.steps_chart.series = series

    def _draw_rounds(self, steps: tuple[np.ndarray, ...], rewards: tuple[np.ndarray, ...]) -> None:
        """Both rounds charts, over the rounds in ``steps[0]``: their x range first, then the data."""
        for chart, data in ((self.steps_chart, steps), (self.reward_chart, rewards)):
            chart.scales = round_scales(steps[0])
            chart.data = data


def reward_per_step(rounds: RoundsSoFar) -> np.ndarray:
    """Each round's reward divided by its steps (eq. 2: a step's reward is the distance it gained)."""
    return np.array(rounds.rewards, dtype=float) / np.maximum(np.array(rounds.steps, dtype=float), 1.0)


def rounds_series(rounds: RoundsSoFar, x: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The steps chart's data: the rounds' numbers (``x``, or as they are numbered), steps, their
    mean over the last MOVING_AVERAGE rounds, and the mean of all the rounds that started from
    empty tables, once a round has learned from earlier ones (NaN before: nothing to compare with)."""
    steps = np.asarray(rounds.steps, dtype=float)
    numbers = np.arange(rounds.first, rounds.first + len(steps), dtype=float) if x is None else x
    sums = np.cumsum(np.concatenate(([0.0], steps)))
    first = np.maximum(np.arange(len(steps)) + 1 - MOVING_AVERAGE, 0)
    moving = (sums[1:] - sums[first]) / (np.arange(len(steps)) + 1 - first)
    learned_from = 0 < rounds.untrained_rounds < rounds.finished
    reference = np.full(len(steps), rounds.untrained_mean if learned_from else np.nan)
    return numbers, steps, moving, reference


def state_in_words(snap: Snapshot) -> str:
    """The state as a student reads it: where the goal is seen from the box, which sectors
    around it hold an obstacle."""
    n_theta = snap.visited.shape[0]
    if snap.current_cell is None:
        return "not observed yet"
    theta_bin = snap.current_cell[0]
    occupied = [k for k, bit in enumerate(snap.sectors) if bit]
    goal = f"goal at about {theta_bin * 360 / n_theta:.0f} deg from the box's long axis (bin {theta_bin} of {n_theta})"
    near = f"obstacles in sector{'s' if len(occupied) > 1 else ''} {', '.join(map(str, occupied))}" if occupied else "no obstacle near"
    return f"{goal}, {near} (of {len(snap.sectors)})"


def _rounds_caption(snap: Snapshot) -> str:
    now = f"this round: {snap.step} steps so far"
    rounds = snap.rounds
    if not rounds.finished:
        return f"No round finished yet ({now}). Each finished round adds a point. {SEE_IDEAS}"
    finished = rounds.finished
    last = rounds.steps[-MOVING_AVERAGE:]
    if finished == 1:
        steps = f"1 round finished, in {last[0]} steps"
    elif finished <= MOVING_AVERAGE:
        steps = f"{finished} rounds finished, {np.mean(last):.0f} steps on average"
    else:
        steps = f"{finished:,} rounds finished; the last {len(last)}: {np.mean(last):.0f} steps on average"
    untrained = rounds.untrained_mean
    reference = f"; untrained rounds: {untrained:.0f} steps on average ({rounds.untrained_rounds})" if untrained is not None and finished > 1 else ""
    kept = f" The chart shows the last {len(rounds.steps):,}." if rounds.first > 1 else ""
    return f"{steps}{reference}; {now}.{kept} Why they get shorter: the **Ideas** tab."


def _compare_caption(snap: Snapshot, twin: Snapshot) -> str:
    return (
        f"Compare mode: both labs on the same scenario, each round from the same seed; rounds finished: "
        f"{snap.algorithm} {snap.rounds.finished:,}, {twin.algorithm} {twin.rounds.finished:,}."
    )


def agents_markdown(snap: Snapshot) -> str:
    """The Agents tab: the agents, their latest messages in words, and the messages as sent
    (the assistants' selection matrices among them) behind a details toggle."""
    agents = f"{len(snap.agents)} agents: " + ", ".join(f"`{a}`" for a in snap.agents)
    words = ["| step | who to whom | what it says |", "| --- | --- | --- |"]
    raw = ["| step | from | to | message |", "| --- | --- | --- | --- |"]
    for m in reversed(snap.messages):
        to = agent_in_words(m.recipient)
        words.append(f"| {m.step} | {agent_in_words(m.sender)} -> {to} | {_cell(m.words)} |")
        raw.append(f"| {m.step} | {m.sender} | {m.recipient} | {m.kind}: {_cell(m.summary)} |")
    if not snap.messages:
        words.append("| | | no message yet |")
    return (
        f"{agents}\n\n{AGENTS_INTRO}\n\n" + "\n".join(words)
        + "\n\n<details><summary>The messages as sent (kinds, selection matrices Lambda)</summary>\n\n"
        + "\n".join(raw) + "\n\n</details>"
    )  # fmt: skip


def _cell(text: str) -> str:
    """``text`` as one cell of a markdown table."""
    return text.replace("|", "/")
