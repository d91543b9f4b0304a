"""A sweep: the removable blocks in the box's corridor pushed out of it one
by one, then back. ``SweepProgress`` is how far a simulated robot's sweep has got, and
``plan_block_push`` where one block has to go; the driver (robots/sim_driver.py) steers by them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..core.world import Obstacle, Shape


class BlockPush(NamedTuple):
    """How to push one block out of the corridor from the box to the goal."""

    direction: tuple[float, float]  # unit vector, away from the corridor's centre line
    remaining: float  # how much further the block has to go (<= 0: it is out of the way)
    half: float  # the block's half extent (its circumradius)


def plan_block_push(
    goal: tuple[float, float], block: Obstacle, box_state: tuple[float, float, float], box_radius: float, margin: float
) -> BlockPush:
    """The push that takes ``block`` out of the corridor from the box (at ``box_state``, of
    circumradius ``box_radius``) to ``goal``, leaving it ``margin`` beyond the corridor."""
    bx, by, _ = box_state
    ux, uy = goal[0] - bx, goal[1] - by
    length = math.hypot(ux, uy) or 1.0
    ux, uy = ux / length, uy / length
    offset = ux * (block.y - by) - uy * (block.x - bx)  # signed distance from the corridor's centre line
    side = 1.0 if offset >= 0 else -1.0
    push_dir = (-uy * side, ux * side)
    half = 0.5 * block.size * math.sqrt(2) if block.shape == Shape.SQUARE else block.size
    needed = box_radius + half + margin
    return BlockPush(push_dir, needed - abs(offset), half)


class SweepProgress:
    """How far a sweep of ``block_ids`` has got.

    Each block takes two stages in turn: getting behind it (an even stage), then pushing it
    (the odd stage after). Past the last block's stages the robot goes back, and the sweep is
    ``done`` when it is there.
    """

    def __init__(self, block_ids: tuple[int, ...]):
        self.block_ids = block_ids
        self.stage = 0
        self.done = False

    @property
    def on_blocks(self) -> bool:
        """Are there blocks still to get behind or to push?"""
        return self.stage < 2 * len(self.block_ids)

    def current(self) -> tuple[int, int]:
        """The block worked on (its index in ``block_ids``), and 1 while pushing it, 0 while getting behind it."""
        return divmod(self.stage, 2)

    def next_block(self) -> None:
        """The current block is gone or out of the way: on to the next."""
        self.stage = 2 * (self.stage // 2 + 1)

    def behind_block(self) -> None:
        """Behind the current block: push it."""
        self.stage += 1

    def slipped_off(self) -> None:
        """The block being pushed slipped off to a side: get behind it again."""
        self.stage -= 1
