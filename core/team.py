"""The team as the learning core sees it: robots in their sequence, and who can sweep."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RobotSpec:
    """One robot of the team. The order of robots is the sequence of sequential Q-learning."""

    name: str
    kind: str
    can_sweep: bool


def team_can_sweep(robots: tuple[RobotSpec, ...]) -> bool:
    return any(r.can_sweep for r in robots)


def sweeper(robots: tuple[RobotSpec, ...]) -> int:
    """Which robot a team sweep goes to: the first one that can sweep."""
    return next(i for i, r in enumerate(robots) if r.can_sweep)
