"""What each message on the agents' bus means, in words a student reads (the Agents tab).

The bus's own summaries (``robots.agents.describe_*``) are an engineer's log: a selection
matrix, a phase's name. Here every kind of message the agents send (``MessageKind``) is said
as a sentence, written from the message's payload; the summaries stay, for the curious.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ...core.actions import contact_point
from ...core.arbitration import GA
from ...core.decision import OUTSIDE, Move, MoveKind
from ...robots.agents import LEARNING, MessageKind, Strategy
from ...robots.bus import BROADCAST, Message
from ...core.world import WorldView
from ...robots.drivers import HoldCommand, Phase, PushCommand, RobotFeedback, SweepCommand

# The side of the box a push is on, by the inward normal at its contact point (box frame).
SIDE_OF_NORMAL = {(-1, 0): "right", (0, -1): "top", (1, 0): "left", (0, 1): "bottom"}

DOING = {
    Phase.APPROACH: "on its way to its contact point",
    Phase.PUSH: "at its contact point, pushing",
    Phase.HOLD: "holding still",
    Phase.SWEEP: "sweeping a block out of the box's path",
    Phase.BLOCKED: "waiting: another robot has its contact point",
}


def agent_in_words(name: str) -> str:
    """An agent's name as the table reads it: the learner, a robot's assistant, a robot."""
    if name == BROADCAST:
        return "everyone"
    if name == LEARNING:
        return "learner"
    return name


@dataclass(frozen=True)
class Team:
    """What a message's words need besides its payload: the robots' names in their order (a
    strategy's moves are in it) and the box's size (where a push's contact point is)."""

    robots: tuple[str, ...]
    box_size: tuple[float, float]


def message_in_words(message: Message, team: Team) -> str:
    """What ``message`` says, in one sentence."""
    words = WORDS.get(message.kind)
    if words is None:  # the bus carries any kind; an unknown one is shown as it was sent
        return message.summary
    return words(message, team)


def _world_state(message: Message, team: Team) -> str:
    view: WorldView = message.payload
    box = view.box
    n = len(view.obstacles)
    obstacles = "no obstacle" if n == 0 else f"{n} obstacle{'s' if n > 1 else ''}"
    return (
        f"the box is at ({box.x:.0f}, {box.y:.0f}), turned {math.degrees(box.angle):.0f} deg, "
        f"{view.goal_distance:.0f} from the goal; {obstacles} on the floor"
    )


def _stale(message: Message, team: Team) -> str:
    return "no up-to-date view of the floor (the camera lost the box, or its frames are old): every robot holds"


def _strategy(message: Message, team: Team) -> str:
    strategy: Strategy = message.payload
    who = {GA: "the GA's search", OUTSIDE: "the environment's agents"}.get(strategy.mechanism, "the Q tables (RL)")
    moves = "; ".join(f"{robot} {_move(move, team.box_size)}" for robot, move in zip(team.robots, strategy.moves))
    return f"this step's plan, chosen by {who}: {moves}"


def _move(move: Move, box_size: tuple[float, float]) -> str:
    if move.kind is MoveKind.SWEEP:
        return "sweeps the blocks out of the path"
    if move.kind is MoveKind.HOLD:
        return "holds"
    _, _, nx, ny = contact_point(move.alpha, *box_size)
    return f"pushes the {_side((nx, ny))} side with force {move.force:.0f}"


def _progress(message: Message, team: Team) -> str:
    return f"the round is over: {message.summary}"


def _command(message: Message, team: Team) -> str:
    command = message.payload
    if isinstance(command, PushCommand):
        x, y = command.contact
        return (
            f"go to the box's {_side(command.normal)} side at ({x:.0f}, {y:.0f}) from its centre and push with force {command.force:.0f}; "
            "the force is controlled along the push, the position across it"
        )
    if isinstance(command, SweepCommand):
        blocks = ", ".join(map(str, command.block_ids))
        return f"leave the box, push block{'s' if len(command.block_ids) > 1 else ''} {blocks} out of its path, then come back"
    if isinstance(command, HoldCommand):
        return "stay where you are this step"
    return message.summary


def _side(normal: tuple[float, float]) -> str:
    return SIDE_OF_NORMAL[(round(normal[0]), round(normal[1]))]


def _feedback(message: Message, team: Team) -> str:
    feedback: RobotFeedback = message.payload
    x, y = feedback.position
    report = (
        f"{feedback.name} at ({x:.0f}, {y:.0f}), {DOING.get(feedback.phase, str(feedback.phase))}; "
        f"its push on the box averaged {math.hypot(*feedback.mean_force_on_box):.0f} over the step"
    )
    if message.recipient == LEARNING:
        return f"passes its robot's report on: {report}"
    return report


WORDS: dict[MessageKind, Callable[[Message, Team], str]] = {
    MessageKind.WORLD_STATE: _world_state,
    MessageKind.STALE: _stale,
    MessageKind.STRATEGY: _strategy,
    MessageKind.PROGRESS: _progress,
    MessageKind.COMMAND: _command,
    MessageKind.FEEDBACK: _feedback,
}

