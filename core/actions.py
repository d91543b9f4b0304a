"""Push actions, the sweep and hold actions, and their conflicts (paper section 4.1, Fig. 4).

A push action of one robot is (alpha, beta, F) in the box frame: alpha picks the point
where the ray from the box centre meets the outline, beta turns the force away from the
inward normal there, F is its amplitude. Action indices of one robot are the pushes
``0 .. n_push - 1`` followed by ``sweep`` and ``hold``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .schema import ConfigError, bounded

SIDES = 4  # right (+x), top (+y), left, bottom: counter-clockwise from the box's x axis
SIDE_NAMES = ("right", "top", "left", "bottom")


@dataclass(frozen=True)
class ActionConfig:
    """The discrete action set L_i of every robot."""

    contact_fractions: tuple[float, ...] = bounded(
        ge=-0.99, le=0.99, min_len=1, doc="contact points on each side, as fractions of its half-length"
    )
    betas_deg: tuple[float, ...] = bounded(gt=-90, lt=90, min_len=1, doc="force directions off the inward normal")
    forces: tuple[float, ...] = bounded(gt=0, min_len=1, doc="force amplitudes (F_low, F_high)")
    exclusion: str = bounded(
        choices=("location", "exact"), doc="pushes conflict at the same contact point, or only when identical"
    )

    def validate(self) -> None:
        for name in ("contact_fractions", "betas_deg", "forces"):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                raise ConfigError(name, f"entries must differ, got {list(values)}")


@dataclass(frozen=True)
class PushAction:
    """One robot's push, in the box frame (angles in radians)."""

    alpha: float
    beta: float
    force: float
    location: int


def contact_point(alpha: float, width: float, height: float) -> tuple[float, float, float, float]:
    """Where the ray from the box centre at angle ``alpha`` meets the outline, and the inward normal.

    Returns (px, py, nx, ny) in the box frame.
    """
    c, s = math.cos(alpha), math.sin(alpha)
    # The ray leaves through a vertical side when |cos| / half-width >= |sin| / half-height.
    kx, ky = abs(c) / (0.5 * width), abs(s) / (0.5 * height)
    if kx >= ky:
        return c / kx, s / kx, (-1.0 if c > 0 else 1.0), 0.0
    return c / ky, s / ky, 0.0, (-1.0 if s > 0 else 1.0)


class ActionSet:
    """The action set of one robot for a box of the given size, with conflict masks."""

    def __init__(self, config: ActionConfig, box_width: float, box_height: float):
        self.config = config
        self.box_width, self.box_height = box_width, box_height
        hw, hh = 0.5 * box_width, 0.5 * box_height
        locations = []
        for side in range(SIDES):
            for f in config.contact_fractions:
                locations.append([(hw, f * hh), (-f * hw, hh), (-hw, -f * hh), (f * hw, -hh)][side])
        self.contact_xy = np.array(locations)
        pushes = []
        for loc, (x, y) in enumerate(locations):
            for beta in config.betas_deg:
                for force in config.forces:
                    pushes.append(PushAction(math.atan2(y, x), math.radians(beta), force, loc))
        self.pushes: tuple[PushAction, ...] = tuple(pushes)
        self.n_push = len(pushes)
        self.sweep = self.n_push
        self.hold = self.n_push + 1
        self.size = self.n_push + 2
        self._push_location = np.array([p.location for p in pushes])
        self._push_beta = np.array([p.beta for p in pushes])
        self._push_force = np.array([p.force for p in pushes])
        self._conflicts = self._conflict_matrix()
        self._masks: dict[tuple[tuple[int, ...], bool], np.ndarray] = {}
        self._names: tuple[str, ...] | None = None

    def _conflict_matrix(self) -> np.ndarray:
        """conflicts[a, b]: b may not follow a predecessor's a (docs/paper.md)."""
        m = np.zeros((self.size, self.size), dtype=bool)
        n = self.n_push
        if self.config.exclusion == "location":
            m[:n, :n] = self._push_location[:, None] == self._push_location[None, :]
        else:
            m[:n, :n] = np.eye(n, dtype=bool)
        m[:n, self.sweep] = True  # sweep is excluded once a predecessor pushes
        m[self.sweep, :] = True
        m[self.sweep, self.hold] = False  # after a sweep, hold is the only choice
        return m

    def available(self, prefix: tuple[int, ...], sweep_ok: bool) -> np.ndarray:
        """D_i as a boolean mask: L_i minus everything that conflicts with the predecessors' ``prefix``.

        ``sweep_ok``: a removable obstacle is in the path and the team has a robot that can sweep.
        The returned array is shared; do not modify it.
        """
        key = (prefix, sweep_ok)
        mask = self._masks.get(key)
        if mask is None:
            mask = np.ones(self.size, dtype=bool)
            mask[self.sweep] = sweep_ok
            mask[self.hold] = False
            for a in prefix:
                mask &= ~self._conflicts[a]
                if a == self.sweep:
                    mask[self.hold] = True
            mask.setflags(write=False)
            self._masks[key] = mask
        return mask

    def same_spot(self, joint: tuple[int, ...]) -> bool:
        """Do two robots of ``joint`` push at the same contact point?"""
        spots = [self.pushes[a].location for a in joint if a < self.n_push]
        return len(set(spots)) < len(spots)

    def unconstrained(self, sweep_ok: bool) -> np.ndarray:
        """Actions one robot may take with no knowledge of the others (the `single` baseline)."""
        return self.available((), sweep_ok)

    def names(self) -> tuple[str, ...]:
        """Each action's short name (``_names``, made once)."""
        if self._names is None:
            self._names = self._make_names()
        return self._names

    def _make_names(self) -> tuple[str, ...]:
        """Each action's short name, by index, as the console's axes read: a push's side of
        the box, its point on that side (a fraction of the half-length, counter-clockwise;
        "mid" at the centre), its force ("low"/"high" when there are two) and its beta when
        there are several; then "sweep" and "hold"."""
        fractions, forces = self.config.contact_fractions, self.config.forces
        force_names = {forces[0]: "low", forces[1]: "high"} if len(forces) == 2 else {f: f"F{f:g}" for f in forces}
        names = []
        for p in self.pushes:
            side, fraction = divmod(p.location, len(fractions))
            point = "mid" if fractions[fraction] == 0 else f"{fractions[fraction]:+.2f}"
            beta = f" {math.degrees(p.beta):+.0f}°" if len(self.config.betas_deg) > 1 else ""
            names.append(f"{SIDE_NAMES[side]} {point} {force_names[p.force]}{beta}")
        return (*names, "sweep", "hold")

    def nearest(self, alpha: float, beta: float, force: float, mask: np.ndarray) -> int:
        """The available push nearest to a continuous one: contact point first, then beta, then F.

        Used to credit a GA strategy to the Q tables (paper section 4.3).
        """
        px, py, _, _ = contact_point(alpha, self.box_width, self.box_height)
        loc_dist = np.hypot(self.contact_xy[:, 0] - px, self.contact_xy[:, 1] - py)
        d_loc = loc_dist[self._push_location]
        d_beta = np.abs(self._push_beta - beta)
        d_force = np.abs(self._push_force - force)
        push_mask = mask[: self.n_push]
        candidates = np.flatnonzero(push_mask)
        if len(candidates) == 0:
            raise ValueError("no push action is available to snap to")
        order = np.lexsort((d_force[candidates], d_beta[candidates], d_loc[candidates]))
        return int(candidates[order[0]])

    def meaning(self) -> dict:
        """What fixes the meaning of an action index, for knowledge-base fingerprints."""
        return {
            "contact_fractions": list(self.config.contact_fractions),
            "betas_deg": list(self.config.betas_deg),
            "forces": list(self.config.forces),
            "exclusion": self.config.exclusion,
            "box": [self.box_width, self.box_height],
        }
