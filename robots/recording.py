"""Recordings: every decision step of a run, compactly, for replay and analysis.

``--record FILE`` on ``run`` and ``train`` writes one, a deflated NumPy ``.npz`` read without
pickle: a JSON ``header`` (format, version, what ran: the config, the scenario, the robots,
the provenance) and one array per quantity, one row per decision step of every round in
order:

- ``round``, ``step``: the round and the step within it, from 0;
- ``state``: the state index the learner saw; ``actions``: each robot's action (what was
  executed); ``mechanism``: 0 RL, 1 GA; ``reward``; ``tau``: the temperature it drew at;
- ``box``: x, y, angle after the step; ``robots``: each robot's x, y, heading after it;
  ``forces``: each robot's mean push on the box over the step;
- ``obstacles``: every obstacle as each step ends (id, kind: 0 fixed 1 removable, shape: 0
  circle 1 square, x, y, angle, size), the rows of step k being
  ``obstacle_start[k]:obstacle_start[k + 1]`` (the robots push removable blocks about);
- ``changes``: the obstacle injections of the run, as ``injections.csv`` has them (JSON).

A 10,000-step recording of two robots takes well under 1 MB.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from pushlab.core.arbitration import GA
from pushlab.core.errors import InputError
from pushlab.core.world import CIRCLE, FIXED, REMOVABLE, SQUARE, Obstacle
from pushlab.core.files import Content, FileError, open_regular
from pushlab.robots.injection import COLUMNS, InjectionLog

FORMAT, VERSION = "pushlab-recording", 1
PER_STEP = ("round", "step", "state", "actions", "mechanism", "reward", "tau", "box", "robots", "forces")


class RecordingError(InputError):
    """A recording that cannot be read, with the reason in one line."""


class Recorder:
    """Collects the steps of a run's rounds: the robots' poses as each step ends, the rest from
    each finished round's step records."""

    def __init__(self):
        self._poses: list[tuple[list, list]] = []  # this round's, per step: robots, obstacles
        self._rows: dict[str, list] = {name: [] for name in PER_STEP}
        self._obstacles: list[tuple] = []
        self._obstacle_start = [0]

    def after_step(self, world) -> None:
        robots = [(*robot.position, robot.body.angle) for robot in world.robots]
        obstacles = [(o.id, int(o.kind != FIXED), int(o.shape == SQUARE), o.x, o.y, o.angle, o.size) for o in world.obstacles()]
        self._poses.append((robots, obstacles))

    def round_finished(self, result) -> None:
        rows, poses = self._rows, self._poses
        for record, (robots, obstacles) in zip(result.records, poses):
            rows["round"].append(result.round)
            rows["step"].append(record.step)
            rows["state"].append(record.state)
            rows["actions"].append(record.actions)
            rows["mechanism"].append(int(record.mechanism == GA))
            rows["reward"].append(record.reward)
            rows["tau"].append(record.tau)
            rows["box"].append(record.box)
            rows["robots"].append(robots)
            rows["forces"].append(record.forces)
            self._obstacles += obstacles
            self._obstacle_start.append(len(self._obstacles))
        self._poses = []

    def content(self, header: dict, changes: InjectionLog) -> Content:
        """What writes the recording, for ``write_atomically``."""
        dtypes = {"round": np.int32, "step": np.int32, "state": np.int64, "actions": np.int16, "mechanism": np.uint8}
        arrays = {name: np.array(values, dtype=dtypes.get(name, np.float32)) for name, values in self._rows.items()}
        arrays["obstacles"] = np.array(self._obstacles, dtype=np.float32).reshape(-1, 7)
        arrays["obstacle_start"] = np.array(self._obstacle_start, dtype=np.int64)
        full = {"format": FORMAT, "version": VERSION, **header}
        arrays["header"] = np.frombuffer(json.dumps(full).encode(), dtype=np.uint8)
        arrays["changes"] = np.frombuffer(json.dumps({"columns": list(COLUMNS), "rows": changes.rows}).encode(), dtype=np.uint8)
        return lambda f: np.savez_compressed(f, **arrays)


def load_recording(path: str | Path) -> tuple[dict, dict[str, np.ndarray], dict]:
    """The header, the arrays (the per-step ones, ``obstacles`` and ``obstacle_start``) and
    the obstacle changes of the recording at ``path``;
    a file that is not one, or is damaged, is a one-line ``RecordingError``."""
    try:
        with open_regular(path) as f, np.load(f, allow_pickle=False) as archive:
            names = set(archive.files)
            if not {"header", "changes", "obstacles", "obstacle_start", *PER_STEP} <= names:
                raise RecordingError(f"{path}: not a PushLab recording")
            header = json.loads(archive["header"].tobytes().decode())
            if not isinstance(header, dict) or header.get("format") != FORMAT:
                raise RecordingError(f"{path}: not a PushLab recording")
            if header.get("version") != VERSION:
                raise RecordingError(f"{path}: recording version {header.get('version')!r}, this PushLab reads version {VERSION}")
            arrays = {name: archive[name] for name in PER_STEP}
            obstacles, start = archive["obstacles"], archive["obstacle_start"]
            changes = json.loads(archive["changes"].tobytes().decode())
    except RecordingError:
        raise
    except FileError as err:
        raise RecordingError(str(err)) from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, UnicodeDecodeError):
        raise RecordingError(f"{path}: corrupt or truncated recording") from None
    n = len(arrays["step"])
    if len({len(a) for a in arrays.values()}) != 1 or len(start) != n + 1 or start[-1] != len(obstacles) or (np.diff(start) < 0).any():
        raise RecordingError(f"{path}: corrupt recording (its arrays do not fit together)")
    return header, {**arrays, "obstacles": obstacles, "obstacle_start": start}, changes


def obstacles_at(arrays: dict[str, np.ndarray], row: int) -> tuple[Obstacle, ...]:
    """Every obstacle as step ``row`` of a loaded recording (``load_recording``'s arrays) ended."""
    start, end = arrays["obstacle_start"][row : row + 2]
    return tuple(
        Obstacle(int(oid), REMOVABLE if kind else FIXED, SQUARE if shape else CIRCLE, float(x), float(y), float(size), float(angle))
        for oid, kind, shape, x, y, angle, size in arrays["obstacles"][start:end]
    )
