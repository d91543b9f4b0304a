"""What a click on the floor means: drop an obstacle, remove the one clicked, or move one.

Each browser has its own tool state (mode, kind, size, the obstacle picked to move). Clicks are
hit-tested against the latest snapshot; the world checks the resulting command again when the
runner applies it (the obstacle may have moved or gone in between).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import commands as cmd
from ...core.world import FIXED, REMOVABLE, Obstacle, Shape

DROP, MOVE = "drop / remove", "move"
TOOL_MODES = (DROP, MOVE)
HIT_MARGIN = 3.0  # units: a click this close to an obstacle's edge counts as on it


def obstacle_at(obstacles: tuple[Obstacle, ...], x: float, y: float) -> Obstacle | None:
    for o in obstacles:
        dx, dy = x - o.x, y - o.y
        if o.shape == Shape.CIRCLE:
            if math.hypot(dx, dy) <= o.size + HIT_MARGIN:
                return o
        else:
            c, s = math.cos(-o.angle), math.sin(-o.angle)
            lx, ly = c * dx - s * dy, s * dx + c * dy
            if max(abs(lx), abs(ly)) <= o.size / 2 + HIT_MARGIN:
                return o
    return None


@dataclass
class ObstacleTool:
    mode: str = DROP
    fixed: bool = False
    size: float = 25.0
    picked: int | None = None

    def click(self, client: int, obstacles: tuple[Obstacle, ...], x: float, y: float, *, shift: bool = False) -> tuple[cmd.Command | None, str | None]:
        """The command a click at (x, y) asks for, and a note for the operator (either may be None).
        Shift drops a fixed post whatever the toggle says."""
        hit = obstacle_at(obstacles, x, y)
        if self.mode == MOVE:
            if self.picked is None:
                if hit is None:
                    return None, "move mode: click an obstacle to pick it up"
                self.picked = hit.id
                return None, f"obstacle {hit.id} picked: click where it should go"
            picked, self.picked = self.picked, None
            return cmd.MoveObstacle(client, picked, x, y), None
        if hit is not None:
            return cmd.RemoveObstacle(client, hit.id), None
        kind = FIXED if (self.fixed or shift) else REMOVABLE
        return cmd.AddObstacle(client, kind, x, y, self.size), None
