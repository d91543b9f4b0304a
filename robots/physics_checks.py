"""The checks of the quasi-static floor and the hybrid controller (docs/simulation.md).

Each is measured on every standard push: straight, and angled at +-20 degrees off the normal,
with F_low + F_high in both assignments and F_high + F_high, the robots placed at their
contact points as rounds place them (nine pushes). The headline figure of each check is its
worst case over the pushes, reported with the push it came from; ``AIMS`` says what each must
meet.

- ``rest_over_continuing``: how far a push from rest moves the box, over how far the same push
  moves it when it continues the step before (at least 0.9: a step's reward must not hang on
  the previous action). From rest is as in a round after a change of contact points: the
  robots pushed elsewhere (the box's bottom side) the periods before, the box was brought to
  rest and they were placed at their new points;
- ``dt_error``: how far the box moves, against the same pushes simulated at dt = 1/240 with the
  same drags (at most 5 %);
- ``force_error``: the force each robot exerts on the box along its push, read from the contact
  impulses by a probe, against the desired force, from rest and continuing (at most 5 %);
- ``first_push_force_error``: the same in the very first push of a new simulation, before the
  force loop has corrected anything (at most 5 %);
- ``lateral_force``: the force each robot exerts on the box across its push, over the desired
  force (at most 5 %: the position hold across the push is not to carry the box's load);
- ``torque_error``: the torque the robots' contacts put on the box about its centre, against
  the nominal torque of the desired forces at the contact points (at most 5 % of the nominal
  torque, or of ``TORQUE_SCALE`` F_low (h/3) where the nominal torque is smaller: a straight
  F_high + F_high push has none);
- ``report_error``: the force the drivers report (the robots' momentum balance) against the
  probe's (at most 2 %).

The probe is a measuring instrument only: the simulation itself runs no Python callback.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pymunk

from ..core.actions import contact_point
from .config import Approach
from .drivers import PushCommand
from .scenario import Scenario
from .simulation import Simulation
from .world import BOX_TYPE, SimWorld

REFERENCE_DT = 1 / 240
CONTINUED_PERIODS = 4  # periods of the same push before the one measured as "continuing"
ANGLE_DEG = 20.0  # |beta| of the angled pushes


@dataclass(frozen=True)
class Aim:
    """What a check's worst case must meet: at least ``bound`` (``at_least``) or at most it."""

    bound: float
    at_least: bool = False

    def met(self, value: float) -> bool:
        """Does ``value`` meet the aim?"""
        return value >= self.bound if self.at_least else value <= self.bound

    def worst(self, values):
        """The value of ``values`` furthest from meeting the aim."""
        return min(values) if self.at_least else max(values)

    def __str__(self) -> str:
        return f"{'>=' if self.at_least else '<='} {self.bound:g}"


AIMS = {
    "rest_over_continuing": Aim(0.9, at_least=True),
    "dt_error": Aim(0.05),
    "force_error": Aim(0.05),
    "first_push_force_error": Aim(0.05),
    "lateral_force": Aim(0.05),
    "torque_error": Aim(0.05),
    "report_error": Aim(0.02),
}


@dataclass(frozen=True)
class StandardPush:
    """One of the pushes every check is measured on."""

    name: str
    commands: tuple[PushCommand, ...]  # one per robot of the scenario, in order


@dataclass(frozen=True)
class Forces:
    """What the robots did to the box over one period, each robot's mean force from the probe."""

    along: tuple[float, ...]  # along its push direction
    across: tuple[float, ...]  # across it (to the push direction's left)
    torque: float  # of all the robots' contacts about the box's centre


@dataclass(frozen=True)
class PushMeasurement:
    """One push measured: how the box moved and what the robots did to it."""

    displacement: float  # of the box centre over the measured period
    heading_deg: float  # the direction the box moved in, in its own frame (0: straight on, +x)
    forces: Forces  # over the measured period
    first: Forces  # over the first period of the simulation
    reported_forces: tuple[float, ...]  # each robot's push as its driver reports it (momentum balance)


def push_command(alpha: float, beta: float, force: float, box_size) -> PushCommand:
    """The command an assistant gives for (alpha, beta, F)."""
    px, py, nx, ny = contact_point(alpha, *box_size)
    cb, sb = math.cos(beta), math.sin(beta)
    return PushCommand((px, py), (nx, ny), (nx * cb - ny * sb, nx * sb + ny * cb), float(force))


def standard_pushes(config, box_size) -> tuple[StandardPush, ...]:
    """Both robots on the box's left side, the first at -2/3, the second at +2/3 of its
    half-height, pushing to the right (straight) or 20 degrees off the normal either way
    (angled), with F_low + F_high, F_high + F_low (first robot's force first) and F_high + F_high."""
    f_low, f_high = min(config.actions.forces), max(config.actions.forces)
    w, h = box_size
    corner = math.atan2(h / 3, w / 2)  # the ray from the centre through (-w/2, +-h/3)
    left = (math.pi + corner, math.pi - corner)
    out = []
    for shape, beta in (("straight", 0.0), (f"angled +{ANGLE_DEG:g}", ANGLE_DEG), (f"angled -{ANGLE_DEG:g}", -ANGLE_DEG)):
        for label, forces in (
            ("F_low + F_high", (f_low, f_high)), ("F_high + F_low", (f_high, f_low)), ("F_high + F_high", (f_high, f_high)),
        ):
            commands = tuple(push_command(a, math.radians(beta), f, box_size) for a, f in zip(left, forces))
            out.append(StandardPush(f"{shape}, {label}", commands))
    return tuple(out)


class ContactProbe:
    """Sums the contact impulses between each robot and the box, and their moments about the
    box's centre (a per-frame callback)."""

    def __init__(self, world: SimWorld):
        self.world = world
        self.impulses = [np.zeros(2) for _ in world.robots]
        self.moments = [0.0 for _ in world.robots]
        for i, robot in enumerate(world.robots):
            world.space.on_collision(robot.shape.collision_type, BOX_TYPE, post_solve=self._add, data=i)

    def _add(self, arbiter: pymunk.Arbiter, space, index: int) -> None:
        # The impulse acts on the first shape, the robot; the box gets the opposite, at the contact.
        jx, jy = -arbiter.total_impulse
        self.impulses[index] += (jx, jy)
        points = arbiter.contact_point_set.points
        if points:
            centre = self.world.box.position
            p = points[0]
            rx = 0.5 * (p.point_a.x + p.point_b.x) - centre.x
            ry = 0.5 * (p.point_a.y + p.point_b.y) - centre.y
            self.moments[index] += rx * jy - ry * jx

    def reset(self) -> None:
        for impulse in self.impulses:
            impulse[:] = 0.0
        self.moments = [0.0 for _ in self.moments]

    def forces(self, commands, box_angle: float, duration: float) -> Forces:
        """The mean forces over ``duration``, each split along and across its command's push direction."""
        c, s = math.cos(box_angle), math.sin(box_angle)
        along, across = [], []
        for impulse, command in zip(self.impulses, commands):
            dx, dy = command.direction
            ux, uy = c * dx - s * dy, s * dx + c * dy  # the push direction in the world frame
            along.append(float(impulse[0] * ux + impulse[1] * uy) / duration)
            across.append(float(impulse[1] * ux - impulse[0] * uy) / duration)
        return Forces(tuple(along), tuple(across), sum(self.moments) / duration)


def measure_push(config, scenario: Scenario, push: StandardPush, *, continuing: bool) -> PushMeasurement:
    """Run ``push`` for one period after CONTINUED_PERIODS of the same push (continuing) or of
    the same forces from the box's bottom side (from rest)."""
    sim = Simulation(scenario, config.physics, config.control, np.random.default_rng(0))
    probe = ContactProbe(sim.world)
    rounds = config.rounds
    dt = config.physics.dt

    def period() -> float:
        probe.reset()
        frames = sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=Approach.PLACED)
        return frames * dt

    box_size = (scenario.box.width, scenario.box.height)
    w, h = box_size
    bottom = (math.atan2(-h / 2, -w / 3), math.atan2(-h / 2, w / 3))  # at -+2/3 of the bottom side's half-length
    before = push.commands if continuing else tuple(push_command(a, 0.0, c.force, box_size) for a, c in zip(bottom, push.commands))
    for driver, command in zip(sim.drivers, before):
        driver.send(command)
    first = probe.forces(before, sim.world.box_pose()[2], period())
    for _ in range(CONTINUED_PERIODS - 1):
        period()
    for driver, command in zip(sim.drivers, push.commands):
        driver.send(command)
    start = sim.world.box_pose()
    duration = period()
    end = sim.world.box_pose()
    forces = probe.forces(push.commands, end[2], duration)
    reported = []
    c, s = math.cos(end[2]), math.sin(end[2])
    for driver, command in zip(sim.drivers, push.commands):
        dx, dy = command.direction
        fx, fy = driver.feedback().mean_force_on_box
        reported.append(fx * (c * dx - s * dy) + fy * (s * dx + c * dy))
    mx, my = end[0] - start[0], end[1] - start[1]
    heading = math.degrees(math.atan2(my, mx) - start[2])
    return PushMeasurement(math.hypot(mx, my), heading, forces, first, tuple(reported))


def reference_config(config):
    """The same floor and pushes at dt = 1/240: the same push period in four times the frames."""
    p = config.physics
    frames = round(p.frames_per_step * p.dt / REFERENCE_DT)
    return dataclasses.replace(config, physics=dataclasses.replace(p, dt=REFERENCE_DT, frames_per_step=frames))


def nominal_torque(push: StandardPush) -> float:
    """The torque the desired forces at the contact points put on the box about its centre."""
    return sum(c.force * (c.contact[0] * c.direction[1] - c.contact[1] * c.direction[0]) for c in push.commands)


def torque_scale(config, box_size) -> float:
    """The torque errors are relative to the nominal torque, but never to less than this: F_low at h/3."""
    return min(config.actions.forces) * box_size[1] / 3


def push_checks(config, reference, scenario: Scenario, push: StandardPush) -> dict:
    """Every check on one standard push (and the figures behind them)."""
    rest = measure_push(config, scenario, push, continuing=False)
    going = measure_push(config, scenario, push, continuing=True)
    ref_rest = measure_push(reference, scenario, push, continuing=False)
    ref_going = measure_push(reference, scenario, push, continuing=True)
    desired = [c.force for c in push.commands]
    nominal = nominal_torque(push)
    torque_base = max(abs(nominal), torque_scale(config, (scenario.box.width, scenario.box.height)))
    measured = (rest.forces, going.forces)
    return {
        "rest_over_continuing": rest.displacement / going.displacement,
        "dt_error": max(abs(rest.displacement / ref_rest.displacement - 1), abs(going.displacement / ref_going.displacement - 1)),
        "force_error": max(abs(f / d - 1) for forces in measured for f, d in zip(forces.along, desired)),
        "first_push_force_error": max(abs(f / d - 1) for f, d in zip(going.first.along, desired)),
        "lateral_force": max(abs(f) / d for forces in measured for f, d in zip(forces.across, desired)),
        "torque_error": max(abs(m.forces.torque - nominal) / torque_base for m in (rest, going)),
        "report_error": max(
            abs(r / f - 1) for m in (rest, going) for r, f in zip(m.reported_forces, m.forces.along)
        ),
        "torque": going.forces.torque,
        "nominal_torque": nominal,
        "box_heading_deg": going.heading_deg,
        "box_moved_per_step": going.displacement,
    }


def physics_checks(config, scenario: Scenario) -> dict:
    """Every check on every standard push. Per check (the keys of ``AIMS``) its worst case over
    the pushes; ``worst_push``: the push each came from; ``within_aims``: did every worst case
    meet its aim; ``pushes``: every figure of every push."""
    reference = reference_config(config)
    box_size = (scenario.box.width, scenario.box.height)
    pushes = {push.name: push_checks(config, reference, scenario, push) for push in standard_pushes(config, box_size)}
    out: dict = {}
    worst_push = {}
    for key, aim in AIMS.items():
        values = {name: figures[key] for name, figures in pushes.items()}
        out[key] = aim.worst(values.values())
        worst_push[key] = next(name for name, value in values.items() if value == out[key])
    out["worst_push"] = worst_push
    out["within_aims"] = all(aim.met(out[key]) for key, aim in AIMS.items())
    out["pushes"] = pushes
    return out
