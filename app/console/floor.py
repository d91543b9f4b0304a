"""The floor the console's rounds are built from: the scenario with what the operator did to
it (obstacles dropped, removed, moved), so that an obstacle-injection experiment keeps its
obstacles from round to round, and can be saved as a scenario file of its own.

Only the operator's changes count: where the robots have pushed a removable block, and the
blocks that appear at random, belong to one round.
"""

from __future__ import annotations

import dataclasses

import yaml

from ...core.schema import to_plain
from ...core.world import Shape
from ...robots.scenario import ObstacleEntry, Scenario


class Floor:
    def __init__(self, scenario: Scenario):
        self.scenario = scenario  # what the next round is built from
        self._placed: dict[int, ObstacleEntry] = {}  # this round's obstacles as placed, by world id

    def round_started(self, ids: list[int]) -> None:
        """A round was built from ``scenario``; ``ids`` are its obstacles' world ids. The next
        rounds keep them (``now()`` names them), so that a command naming an obstacle still
        finds it after a restart."""
        self._placed = {oid: dataclasses.replace(o, id=oid) for oid, o in zip(ids, self.scenario.obstacles)}

    def added(self, obstacle_id: int, kind: str, shape: str, x: float, y: float, size: float) -> None:
        extent = {"radius": size} if shape == Shape.CIRCLE else {"size": size}
        self._placed[obstacle_id] = ObstacleEntry(kind=kind, shape=shape, x=x, y=y, **extent, id=obstacle_id)

    def removed(self, obstacle_id: int) -> None:
        self._placed.pop(obstacle_id, None)

    def moved(self, obstacle_id: int, x: float, y: float) -> None:
        if obstacle_id in self._placed:
            self._placed[obstacle_id] = dataclasses.replace(self._placed[obstacle_id], x=x, y=y)

    def now(self) -> Scenario:
        """The scenario with this round's obstacles as the operator left them."""
        return dataclasses.replace(self.scenario, obstacles=tuple(self._placed.values()))

    def yaml_text(self, name: str, origin: str) -> str:
        """``now()`` as a scenario file named ``name``, saying it was made from ``origin``."""
        floor = self.now()  # saved without the ids: a scenario of its own numbers from 0
        floor = dataclasses.replace(floor, name=name, obstacles=tuple(dataclasses.replace(o, id=None) for o in floor.obstacles))
        plain = to_plain(floor)
        plain["description"] = f"Saved from the console: {origin} with {len(floor.obstacles)} obstacles."
        return f"# {name}: the console's floor, saved from {origin}\n" + yaml.safe_dump(plain, default_flow_style=None, sort_keys=False)
