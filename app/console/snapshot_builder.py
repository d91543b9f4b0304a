"""The console's snapshots, built in one place for the live lab (``live.LiveLab``) and the
replay (``replay.Recording``): from a ``LabReading`` (the lab's own, or one made of a
recording's row) and what the console keeps besides it (the run's status, the rounds so far,
the box's trail, the menus)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .message_words import Team, message_in_words
from .rounds import RoundsSoFar
from .snapshot import GAView, MessageLine, QView, RobotState, RunStatus, Snapshot
from ...core.config import Config
from ...core.qlearning import QBlock
from ...core.sampling import boltzmann_probabilities
from ...core.state import StateConfig, StateEncoder
from ...robots.lab import LabReading


@dataclass(frozen=True)
class History:
    """The rounds finished so far and the states seen in them."""

    rounds: RoundsSoFar
    visited: np.ndarray  # n_theta x (n_sectors + 1): visited states by goal bin and occupied sectors


def build_snapshot(
    version: int,
    reading: LabReading,
    config: Config,
    run: RunStatus,
    history: History,
    *,
    trail: np.ndarray,
    ga: GAView | None = None,
    keep_obstacles: bool = False,
    recording: int | None = None,
    recording_saved: str | None = None,
    scenarios: tuple[str, ...] = (),
    knowledge_bases: tuple[str, ...] = (),
    camera: np.ndarray | None = None,
    vision: str | None = None,
    replay: str | None = None,
    replay_row: int | None = None,
) -> Snapshot:
    """The snapshot of ``reading``; the keyword options are the live console's (``trail``: the
    box's last centres, oldest first) or the replay's; ``config``: the config the lab runs."""
    state_config = config.state
    cell = StateEncoder(state_config).cell(reading.state)
    team = Team(tuple(r.name for r in reading.robots), reading.box_size)
    tuning = reading.tuning
    return Snapshot(
        **vars(run),
        version=version,
        rl_probability=tuning.rl_probability,
        epsilon=tuning.epsilon,
        mu=tuning.mu,
        tau=tuning.tau,
        round=reading.round,
        step=reading.step,
        last_reward=reading.last_reward,
        round_reward=reading.round_reward,
        arena=reading.arena,
        box=reading.box,
        box_size=reading.box_size,
        goal=reading.goal,
        goal_tolerance=reading.goal_tolerance,
        detection_radius=detection_radius(reading.box_size, state_config),
        robots=tuple(RobotState(r.name, r.kind, *r.pose, r.base, r.force, r.phase) for r in reading.robots),
        obstacles=reading.obstacles,
        trail=trail,
        sectors=cell.sectors,
        state=reading.state,
        mechanism=reading.mechanism,
        actions=reading.actions,
        q=q_views(reading.q, tuning.tau, reading.joint, sweep_ok=reading.sweep_ok, sweep=reading.sweep_action),
        visited=history.visited,
        current_cell=(cell.theta_bin, cell.occupied),
        ga=ga,
        counts=dict(reading.counts),
        rounds=history.rounds,
        keep_obstacles=keep_obstacles,
        recording=recording,
        recording_saved=recording_saved,
        scenarios=scenarios,
        knowledge_bases=knowledge_bases,
        agents=reading.agents,
        messages=tuple(MessageLine(m.seq, m.step, m.sender, m.recipient, m.kind, m.summary, message_in_words(m, team)) for m in reading.messages),
        config=config,
        sweep_ok=reading.sweep_ok,
        camera=camera,
        vision=vision,
        replay=replay,
        replay_row=replay_row,
    )


def detection_radius(box_size: tuple[float, float], state_cfg: StateConfig) -> float:
    """The detection circle drawn around the box: the range is counted from the outline (our
    reading) or from the centre (the literal one); drawn from the half-diagonal out."""
    half_diagonal = 0.5 * math.hypot(*box_size)
    if state_cfg.measured_from == "outline":
        return half_diagonal + state_cfg.detection_range
    return max(state_cfg.detection_range, half_diagonal)


def q_views(blocks: tuple[QBlock, ...], tau: float, joint: tuple[int, ...] | None, *, sweep_ok: bool, sweep: int) -> tuple[QView, ...]:
    """Each table's Q values in a state (``QLearner.q_blocks``): robot 1 over a1; under
    `sequential` robot i over (a(i-1), ai) given the actions before; a team table over its last
    two robots' actions. With the cell of the actions chosen and, row by row, the Boltzmann
    distribution at ``tau`` the last choice is drawn from given the row's action (``sweep``:
    the sweep's column, left out unless ``sweep_ok``)."""
    views = []
    for i, block in enumerate(blocks):
        values = block.values
        if values.ndim == 1:
            chosen = (joint[i],) if joint is not None else ()
        else:
            d = values.ndim
            before = joint[: d - 2] if joint is not None else (0,) * (d - 2)
            values = values[before]
            chosen = (joint[d - 2], joint[d - 1]) if joint is not None else ()
        rows = values.copy() if values.ndim == 2 else values[None, :].copy()
        if not sweep_ok:
            rows[:, sweep] = -np.inf
        probabilities = np.zeros_like(rows)
        for k, row in enumerate(rows):
            if np.isfinite(row).any():
                probabilities[k] = boltzmann_probabilities(row.tolist(), tau)
        probabilities = probabilities.reshape(values.shape)
        views.append(QView(block.table, values, chosen, probabilities))
    return tuple(views)
