"""Stable obstacle ids between frames: the learning core names removable blocks by id to sweep them.

Each frame's obstacles are matched to the tracks of earlier frames: pairs of the same kind
closer than ``match_distance`` are taken nearest first, each track and blob at most once.
A blob left over starts a track with a new id; a track unseen for more than ``memory_frames``
frames is forgotten (a block swept out of view, or one lifted away). ``name`` may give a new
track its id (the simulator's own, so that its sweeper finds the block); by default ids count up.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .detector import ObstacleDetection
from .profile import TrackingConfig


@dataclass
class _Track:
    id: int
    kind: str
    x: float
    y: float
    missed: int = 0


class ObstacleTracker:
    def __init__(self, config: TrackingConfig, *, name: Callable[[ObstacleDetection], int | None] | None = None):
        self.config = config
        self.name = name
        self.tracks: list[_Track] = []
        self._next_id = 0

    def update(self, obstacles: Sequence[ObstacleDetection]) -> list[tuple[int, ObstacleDetection]]:
        """(id, obstacle) for each obstacle of this frame, in the order given."""
        limit = self.config.match_distance
        pairs = sorted(
            (math.hypot(o.x - t.x, o.y - t.y), ti, oi)
            for ti, t in enumerate(self.tracks)
            for oi, o in enumerate(obstacles)
            if o.kind == t.kind and math.hypot(o.x - t.x, o.y - t.y) <= limit
        )
        owner: dict[int, _Track] = {}
        taken: set[int] = set()
        for _, ti, oi in pairs:
            if ti not in taken and oi not in owner:
                taken.add(ti)
                owner[oi] = self.tracks[ti]
        for ti, track in enumerate(self.tracks):
            track.missed = 0 if ti in taken else track.missed + 1
        self.tracks = [t for t in self.tracks if t.missed <= self.config.memory_frames]
        out = []
        for oi, o in enumerate(obstacles):
            track = owner.get(oi)
            if track is None:
                track = _Track(self._new_id(o), o.kind, o.x, o.y)
                self.tracks.append(track)
            track.x, track.y = o.x, o.y
            out.append((track.id, o))
        return out

    def _new_id(self, obstacle: ObstacleDetection) -> int:
        used = {t.id for t in self.tracks}
        suggested = self.name(obstacle) if self.name is not None else None
        if suggested is not None and suggested not in used:
            self._next_id = max(self._next_id, suggested + 1)
            return suggested
        while self._next_id in used:
            self._next_id += 1
        self._next_id += 1
        return self._next_id - 1
