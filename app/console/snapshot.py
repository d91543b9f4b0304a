"""What the console shows of one instant of the running lab: plain, immutable data.

The runner builds a ``Snapshot`` in its own thread; the scene and the views read it in
theirs, so drawing never touches the world or the learners.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rounds import RoundsSoFar
from ...core.config import Config
from ...core.world import Obstacle
from ...robots.drivers import Phase


@dataclass(frozen=True)
class RobotState:
    name: str
    kind: str
    x: float
    y: float
    heading: float
    base: tuple[float, float] | None  # an arm's fixed base
    force: tuple[float, float]  # its mean push on the box over the last step
    phase: Phase | None  # what it is doing (None in a replay)


@dataclass(frozen=True)
class QView:
    """Robot i's Q values in the current state, over its actions given its predecessors' choices.

    ``values`` is 1-D (robot 1, or any robot under ``single``) or 2-D (rows: the first robot's
    action, columns: this robot's); -inf marks actions it cannot take. ``probabilities`` has
    the shape of ``values``: the Boltzmann distribution over this robot's actions it draws
    from, given the row's action (the chosen row is the one it drew from).
    """

    robot: str
    values: np.ndarray
    chosen: tuple[int, ...]  # the cell marked: (a_i,) or (a_1, a_i)
    probabilities: np.ndarray


@dataclass(frozen=True)
class GAView:
    round: int
    step: int  # the step of that round the search ran for, as the scene counts them
    history: np.ndarray  # generations x population fitness; column 0 is the sweep individual
    winner: int
    sweep: bool


@dataclass(frozen=True)
class MessageLine:
    seq: int
    step: int
    sender: str
    recipient: str
    kind: str
    summary: str  # as the bus logs it
    words: str  # what it means, in a sentence (``message_words``)


@dataclass(frozen=True)
class RunStatus:
    """What runs and how: the status line and the run controls of the console."""

    scenario: str
    algorithm: str
    mode: str
    seed: int
    running: bool
    steps_per_s: float | None
    measured_steps_per_s: float
    random_blocks: bool


@dataclass(frozen=True)
class Snapshot(RunStatus):
    """The run's status (``RunStatus``), and the lab, its learning and the console's menus at one instant."""

    version: int
    rl_probability: float
    epsilon: float
    mu: float
    tau: float
    round: int
    step: int  # steps of this round learned from so far (the one running is recorded when it ends)
    last_reward: float
    round_reward: float
    # the world
    arena: tuple[float, float]
    box: tuple[float, float, float]
    box_size: tuple[float, float]
    goal: tuple[float, float]
    goal_tolerance: float
    detection_radius: float
    robots: tuple[RobotState, ...]
    obstacles: tuple[Obstacle, ...]
    trail: np.ndarray  # k x 2 box centres, oldest first
    sectors: tuple[int, ...]
    # learning
    state: int | None
    mechanism: str | None
    actions: tuple[str, ...]  # each action's short name, by index
    q: tuple[QView, ...]
    visited: np.ndarray  # n_theta x (n_sectors + 1): visited states by goal bin and occupied sectors
    current_cell: tuple[int, int] | None
    ga: GAView | None
    counts: dict
    rounds: RoundsSoFar  # the rounds finished so far, the last ones each and totals over all
    keep_obstacles: bool  # the next rounds keep the obstacles as the operator left them
    recording: int | None  # steps recorded so far, while Record is on
    recording_saved: str | None  # where the last recording went, and its steps
    scenarios: tuple[str, ...]  # the scenario menu: shipped ones and floors saved here
    knowledge_bases: tuple[str, ...]  # the knowledge-base menu: the ready-trained demos, then files saved here
    agents: tuple[str, ...]
    messages: tuple[MessageLine, ...]
    config: Config  # the config the lab runs (the Ideas tab gives its numbers); the live values of its Parameters are above
    sweep_ok: bool  # the sweep may be chosen in ``state``
    # vision in the loop: the camera frame with its detections drawn (RGB), and its status
    camera: np.ndarray | None = None
    vision: str | None = None
    # a replay, instead of a running lab: the recording and where it is (e.g. "run.npz, step 5 of 1,234"), the row shown
    replay: str | None = None
    replay_row: int | None = None
