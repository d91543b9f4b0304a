"""The plant's control, from the coordinator's side: HTTP and JSON to ``pushlab plant serve``.

A plant (app/plant.py) stands in for the lab floor. Besides its robots (on the robot protocol)
and its camera (MJPEG), it takes three requests a real floor takes by hand or not at all:

- ``POST /round {round, world_seed, claims_seed}``: put the floor at the scenario's start, drawn
  from the seeds this round draws from in one process (each ``{entropy, spawn_key}``);
- ``POST /floor {action, ...}``: a floor change (add, remove, move an obstacle), as the
  console's clicks and schedules make them; answered ``{id}`` or 409 ``{refused: reason}``;
- ``GET /world.json``: the floor's ground truth, for tests and benchmarks that take the camera
  out of the comparison.

With a token (a plant bound beyond loopback), requests carry ``Authorization: Bearer TOKEN``.
"""

from __future__ import annotations

import json
import math
import urllib.error
import urllib.request

import numpy as np

from ..core.errors import InputError
from ..core.world import Box, Obstacle, Shape, WorldView
from .world import Refused

MAX_REPLY = 1 << 20  # bytes of one reply


class PlantError(InputError):
    """The plant cannot be reached, or answered what no plant answers: one line."""


def seed_to_wire(seed: np.random.SeedSequence) -> dict:
    return {"entropy": seed.entropy if isinstance(seed.entropy, int) else list(seed.entropy), "spawn_key": list(seed.spawn_key)}


def seed_from_wire(data: object) -> np.random.SeedSequence:
    if not isinstance(data, dict):
        raise ValueError("a seed is {entropy, spawn_key}")
    entropy, key = data.get("entropy"), data.get("spawn_key")
    entropy = [entropy] if isinstance(entropy, int) else entropy
    for part in (entropy, key):
        if not isinstance(part, list) or len(part) > 8 or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**64 for v in part):
            raise ValueError("a seed's entropy and spawn_key are up to 8 integers in [0, 2^64)")
    if not entropy:
        raise ValueError("a seed's entropy holds at least one integer")
    return np.random.SeedSequence(entropy, spawn_key=tuple(key))


def view_to_wire(view: WorldView) -> dict:
    b = view.box
    return {
        "arena": [view.arena_width, view.arena_height], "box": [b.x, b.y, b.angle, b.width, b.height], "goal": [view.goal_x, view.goal_y],
        "obstacles": [[o.id, o.kind, str(o.shape), o.x, o.y, o.size, o.angle] for o in view.obstacles],
    }  # fmt: skip


def view_from_wire(data: object) -> WorldView:
    """A world state as ``view_to_wire`` writes it; ValueError for anything else."""
    if not isinstance(data, dict):
        raise ValueError("a world state is an object")
    arena, box, goal = (_floats(data.get(k), n, k) for k, n in (("arena", 2), ("box", 5), ("goal", 2)))
    obstacles = data.get("obstacles")
    if not isinstance(obstacles, list):
        raise ValueError("obstacles: a list")
    seen = []
    for o in obstacles:
        if not isinstance(o, list) or len(o) != 7 or not isinstance(o[0], int) or not isinstance(o[1], str):
            raise ValueError("an obstacle is [id, kind, shape, x, y, size, angle]")
        seen.append(Obstacle(o[0], o[1], Shape(o[2]), *_floats(o[3:], 4, "obstacle")))
    return WorldView(*arena, Box(*box), *goal, tuple(seen))


def _floats(value: object, n: int, what: str) -> list[float]:
    if not isinstance(value, list) or len(value) != n or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise ValueError(f"{what}: {n} finite numbers")
    return [float(v) for v in value]


class PlantControl:
    """Requests to one plant at ``url`` (``http://HOST:PORT``)."""

    def __init__(self, url: str, *, token: str | None = None, timeout_s: float = 5.0):
        self.url = url.rstrip("/")
        self.token = token
        self.timeout_s = timeout_s

    def new_round(self, round_index: int, world_seed: np.random.SeedSequence, claims_seed: np.random.SeedSequence) -> None:
        self._request("POST", "/round", {"round": round_index, "world_seed": seed_to_wire(world_seed), "claims_seed": seed_to_wire(claims_seed)})

    def change_floor(self, action: str, **fields) -> int | None:
        """The plant's floor changed, the obstacle's id; ``Refused`` (with the plant's reason) when it would not."""
        reply = self._request("POST", "/floor", {"action": action, **fields}, refusals=True)
        if "refused" in reply:
            raise Refused(str(reply["refused"]))
        return reply.get("id")

    def world(self) -> WorldView:
        reply = self._request("GET", "/world.json")
        try:
            return view_from_wire(reply)
        except ValueError as error:
            raise PlantError(f"plant {self.url}: /world.json is not a world state ({error})") from None

    def _request(self, method: str, path: str, body: dict | None = None, *, refusals: bool = False) -> dict:
        data = None if body is None else json.dumps(body, allow_nan=False).encode()
        request = urllib.request.Request(self.url + path, data=data, method=method, headers={"Content-Type": "application/json"})
        if self.token is not None:
            request.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(request, timeout=self.timeout_s) as reply:
                raw = reply.read(MAX_REPLY + 1)
        except urllib.error.HTTPError as error:
            if refusals and error.code == 409:
                raw = error.read(MAX_REPLY + 1)
            else:
                raise PlantError(f"plant {self.url}{path}: {error.code} {error.reason}") from None
        except (urllib.error.URLError, OSError) as error:
            raise PlantError(f"plant {self.url}{path}: cannot be reached ({getattr(error, 'reason', error)})") from None
        if len(raw) > MAX_REPLY:
            raise PlantError(f"plant {self.url}{path}: a reply over {MAX_REPLY:,} bytes")
        try:
            reply = json.loads(raw)
        except ValueError:
            raise PlantError(f"plant {self.url}{path}: the reply is not JSON") from None
        if not isinstance(reply, dict):
            raise PlantError(f"plant {self.url}{path}: the reply is not a JSON object")
        return reply
