"""Hybrid force/position control of one robot (SPEC 8, paper section 5, Fig. 6).

Each frame the controller turns the robot's current command and what it senses into the
planar force its drive should exert:

- Position loop (PD) on the position-controlled directions, selected by Lambda.
- Force loop (PI on the force error, the force measured from contact impulses) along the
  force-controlled direction, selected by Lambda' = I - Lambda.
- The PD gains come from the robot's mass and drag, identified on line by recursive least
  squares on commanded force, contact force and observed acceleration.
- Two-step strategy: first position control to the contact point, going around the box,
  then hybrid control: constant force along the push direction, position held across it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.schema import ConfigError, bounded


@dataclass(frozen=True)
class ControlConfig:
    """Gains and geometry of the low-level controllers."""

    position_bandwidth: float = bounded(gt=0, le=100, doc="natural frequency of the position loop, rad/s")
    damping_ratio: float = bounded(gt=0, le=5, doc="of the position loop")
    force_kp: float = bounded(ge=0, le=10, doc="proportional gain of the force loop (per unit force error)")
    force_ki: float = bounded(ge=0, le=100, doc="integral gain of the force loop, 1/s")
    lateral_ratio: float = bounded(ge=0, le=10, doc="pushing, the position loop across the push asks for at most this share of the push force")
    rls_forgetting: float = bounded(gt=0.5, le=1, doc="forgetting factor of the model identification")
    clearance: float = bounded(gt=0, le=100, doc="how far around the box robots travel to a new contact point")
    contact_tolerance: float = bounded(gt=0, le=20, doc="distance from the contact point at which pushing starts")
    lost_contact: float = bounded(gt=0, le=200, doc="distance from the contact point at which a push goes back to approaching")
    turn_gain: float = bounded(gt=0, le=100, doc="mobile robots: heading error to turning rate, 1/s")
    sweep_margin: float = bounded(ge=0, le=200, doc="how far beyond the box's corridor a swept block is left")

    def validate(self) -> None:
        if self.lost_contact <= self.contact_tolerance:
            raise ConfigError("lost_contact", f"must be > contact_tolerance, got {self.lost_contact:g}")


class ModelIdentifier:
    """Recursive least squares for m a + b v = u: the mass m and drag b of the robot.

    ``u`` is the net force the robot's drive and contacts put on it. Plain floats: this runs
    every frame for every robot.
    """

    def __init__(self, mass_guess: float, forgetting: float):
        self.m, self.b = mass_guess, 0.0
        self.p11, self.p12, self.p22 = 10.0 * mass_guess**2, 0.0, 10.0
        self.forgetting = forgetting
        self._low, self._high = 0.2 * mass_guess, 5.0 * mass_guess

    def update(self, acceleration: float, velocity: float, force: float) -> None:
        a, v = acceleration, velocity
        if a * a + v * v < 1e-6:  # nothing to learn from standing still
            return
        pa = self.p11 * a + self.p12 * v
        pv = self.p12 * a + self.p22 * v
        denominator = self.forgetting + a * pa + v * pv
        ka, kv = pa / denominator, pv / denominator
        error = force - (self.m * a + self.b * v)
        self.m += ka * error
        self.b += kv * error
        lam = self.forgetting
        self.p11 = (self.p11 - ka * pa) / lam
        self.p12 = (self.p12 - ka * pv) / lam
        self.p22 = (self.p22 - kv * pv) / lam

    @property
    def mass(self) -> float:
        return min(max(self.m, self._low), self._high)

    @property
    def drag(self) -> float:
        return max(self.b, 0.0)


@dataclass(frozen=True)
class Selection:
    """The constraint matrices of Fig. 6: Lambda (position-controlled directions) and
    Lambda' = I - Lambda (force-controlled), for a force along ``force_direction`` (a unit
    vector; None: every direction position-controlled)."""

    force_direction: tuple[float, float] | None

    @property
    def position_matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        if self.force_direction is None:
            return ((1.0, 0.0), (0.0, 1.0))
        dx, dy = self.force_direction
        return ((1.0 - dx * dx, -dx * dy), (-dx * dy, 1.0 - dy * dy))

    @property
    def force_matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        (a, b), (c, d) = self.position_matrix
        return ((1.0 - a, -b), (-c, 1.0 - d))

    def position_part(self, x: float, y: float) -> tuple[float, float]:
        """Lambda (x, y): the vector without its component along the force direction."""
        if self.force_direction is None:
            return x, y
        dx, dy = self.force_direction
        along = x * dx + y * dy
        return x - along * dx, y - along * dy


HOLD_ALL = Selection(None)


class HybridController:
    """The per-robot controller: PD position loop, PI force loop, identified gains."""

    def __init__(self, config: ControlConfig, mass_guess: float, max_force: float, max_speed: float, dt: float):
        self.config = config
        self.max_force = max_force
        self.max_speed = max_speed
        self.dt = dt
        self.model = ModelIdentifier(mass_guess, config.rls_forgetting)
        self.force_integral = 0.0
        self._last_velocity: tuple[float, float] | None = None
        self._last_applied = (0.0, 0.0)
        self._gains = self._tuned_gains()

    def reset_force_loop(self) -> None:
        self.force_integral = 0.0

    def restart(self) -> None:
        """The robot was put somewhere at rest: no frame to learn from, no force integrated."""
        self.force_integral = 0.0
        self._last_velocity = None
        self._last_applied = (0.0, 0.0)

    def _tuned_gains(self) -> tuple[float, float]:
        """PD gains from the identified model: both poles at the bandwidth for damping ratio 1."""
        w, z = self.config.position_bandwidth, self.config.damping_ratio
        m = self.model.mass
        return m * w * w, max(2.0 * z * w * m - self.model.drag, 0.0)

    def observe(self, velocity: tuple[float, float], contact_on_robot: tuple[float, float]) -> None:
        """Feed the identifier the last frame, along the force the drive applied: the net force
        that acted and the acceleration it gave. (Across it, a wheeled robot's constraint acts.)"""
        last = self._last_velocity
        self._last_velocity = velocity
        ux, uy = self._last_applied
        norm = math.hypot(ux, uy)
        if last is None or norm < 1e-9:
            return
        ux, uy = ux / norm, uy / norm
        acceleration = ((velocity[0] - last[0]) * ux + (velocity[1] - last[1]) * uy) / self.dt
        speed = velocity[0] * ux + velocity[1] * uy
        self.model.update(acceleration, speed, norm + contact_on_robot[0] * ux + contact_on_robot[1] * uy)
        self._gains = self._tuned_gains()

    def applied(self, force: tuple[float, float]) -> None:
        """What the drive really exerted this frame (after its limits)."""
        self._last_applied = force

    def position_force(self, position, velocity, target, selection: Selection = HOLD_ALL) -> tuple[float, float]:
        """PD on the position-controlled directions: F = Lambda (Kp e - Kd v), with the error
        capped so that the approach speed stays within the robot's top speed (Kp e_max = Kd v_max)."""
        kp, kd = self._gains
        ex, ey = selection.position_part(target[0] - position[0], target[1] - position[1])
        vx, vy = selection.position_part(velocity[0], velocity[1])
        e_max = self.max_speed * kd / kp
        norm = math.hypot(ex, ey)
        if norm > e_max:
            ex, ey = ex * e_max / norm, ey * e_max / norm
        return kp * ex - kd * vx, kp * ey - kd * vy

    def hybrid_force(self, position, velocity, target, selection: Selection, desired: float, measured: float) -> tuple[float, float]:
        """Constant force along the force-controlled direction (PI on the force error, the desired
        force fed forward), position held across it (PD)."""
        error = desired - measured
        ki = self.config.force_ki
        # Integrate only while in steady contact: the impact of arriving at the box (a spike far
        # above the desired force) or a lost contact must not wind the integral up.
        if abs(error) < 0.5 * desired:
            # Anti-windup: the integral alone may not ask for more than the drive can give.
            limit = self.max_force / ki if ki > 0 else 0.0
            self.force_integral = min(max(self.force_integral + error * self.dt, -limit), limit)
        along = desired + self.config.force_kp * error + ki * self.force_integral
        px, py = self.position_force(position, velocity, target, selection)
        # Across the push, more than friction at the contact can hold would only slide the robot
        # along the box and turn it.
        lateral, most = math.hypot(px, py), self.config.lateral_ratio * desired
        if lateral > most:
            px, py = px * most / lateral, py * most / lateral
        dx, dy = selection.force_direction
        return px + along * dx, py + along * dy


def path_waypoint(start, goal, box_pose, box_size, *, clearance: float, radius: float, bounds) -> tuple[float, float] | None:
    """The next point to head for on the way from ``start`` to ``goal`` without touching the box.

    A robot of ``radius`` must keep off the box; paths run around its corners at ``clearance``,
    pulled in where a corner would leave the floor ``bounds`` (width, height). Returns ``goal``
    when the straight line is clear, None when there is no way round.
    """
    bx, by, angle = box_pose
    c, s = math.cos(angle), math.sin(angle)

    def local(p):
        dx, dy = p[0] - bx, p[1] - by
        return (c * dx + s * dy, -s * dx + c * dy)

    hx, hy = 0.5 * box_size[0] + radius + 0.5, 0.5 * box_size[1] + radius + 0.5
    a, b = local(start), local(goal)
    if abs(a[0]) < hx and abs(a[1]) < hy:
        # Pressed against the box: first step straight out through the nearest side.
        qx, qy = (math.copysign(hx + 1.0, a[0]), a[1]) if hx - abs(a[0]) < hy - abs(a[1]) else (a[0], math.copysign(hy + 1.0, a[1]))
        return (bx + c * qx - s * qy, by + s * qx + c * qy)
    if not _segment_hits_rect(a, b, hx, hy):
        return goal
    width, height = bounds
    cx, cy = 0.5 * box_size[0] + clearance, 0.5 * box_size[1] + clearance
    corners = []
    for qx, qy in ((cx, cy), (-cx, cy), (-cx, -cy), (cx, -cy)):
        wx = min(max(bx + c * qx - s * qy, radius + 1.0), width - radius - 1.0)
        wy = min(max(by + s * qx + c * qy, radius + 1.0), height - radius - 1.0)
        corners.append((wx, wy))
    nodes = [a, b] + [local(w) for w in corners]
    n = len(nodes)
    dist = [math.inf] * n
    previous = [-1] * n
    dist[0] = 0.0
    done = [False] * n
    for _ in range(n):  # Dijkstra over six nodes
        i = min((k for k in range(n) if not done[k]), key=dist.__getitem__)
        done[i] = True
        if i == 1 or dist[i] == math.inf:
            break
        for j in range(n):
            if not done[j] and not _segment_hits_rect(nodes[i], nodes[j], hx, hy):
                d = dist[i] + math.dist(nodes[i], nodes[j])
                if d < dist[j]:
                    dist[j], previous[j] = d, i
    if previous[1] == -1:
        return None
    step = 1
    while previous[step] != 0:
        step = previous[step]
    return goal if step == 1 else corners[step - 2]


def _segment_hits_rect(a, b, hw: float, hh: float) -> bool:
    """Does the segment a-b pass through the open rectangle |x| < hw, |y| < hh? (slab test)"""
    t0, t1 = 0.0, 1.0
    for p, d, h in ((a[0], b[0] - a[0], hw), (a[1], b[1] - a[1], hh)):
        if abs(d) < 1e-12:
            if abs(p) >= h:
                return False
            continue
        u0, u1 = (-h - p) / d, (h - p) / d
        if u0 > u1:
            u0, u1 = u1, u0
        t0, t1 = max(t0, u0), min(t1, u1)
        if t0 >= t1:
            return False
    return True
