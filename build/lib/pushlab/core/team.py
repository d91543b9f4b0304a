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


def sweep_roles(joint: tuple[int, ...], sweep: int, hold: int, robots: tuple[RobotSpec, ...]) -> tuple[int, ...]:
    """Who sweeps and who holds (docs/paper.md), decided here and nowhere else: when any robot's action
    is the sweep, the team sweeps. The first robot that chose it and can sweep does (in a
    sequence the first robot may choose the sweep for the team, whoever can do it), else the
    first robot that can; every other robot holds. A joint action without the sweep stands."""
    if sweep not in joint:
        return joint
    capable = [i for i, r in enumerate(robots) if r.can_sweep]
    chose = [i for i in capable if joint[i] == sweep]
    who = chose[0] if chose else capable[0]
    return tuple(sweep if i == who else hold for i in range(len(robots)))
