"""The checks that choose the push period and frame rate of the quasi-static floor (docs/simulation.md).

Each is measured on the standard pushes, straight and angled, at F_low + F_high and
F_high + F_high, with the robots placed at their contact points as rounds place them:

- ``rest_over_continuing``: how far a push from rest moves the box, over how far the same push
  moves it when it continues the step before (at least 0.9: a step's reward must not hang on
  the previous action). From rest is as in a round after a change of contact points: the
  robots pushed elsewhere (the box's bottom side) the periods before, the box was brought to
  rest and they were placed at their new points;
- ``dt_error``: how far the box moves, against the same pushes simulated at dt = 1/240 with the
  same drags (at most 5 %);
- ``force_error``: the force each robot exerts on the box, read from the contact impulses by a
  probe, against the desired force (at most 5 %).

The probe is a measuring instrument only: the simulation itself runs no Python callback.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pymunk

from ..core.actions import contact_point
from .drivers import PushCommand
from .scenario import Scenario
from .config import Approach
from .simulation import Simulation
from .world import BOX_TYPE, SimWorld

REFERENCE_DT = 1 / 240
CONTINUED_PERIODS = 4  # periods of the same push before the one measured as "continuing"
ANGLE_DEG = 20.0  # beta of the angled pushes


@dataclass(frozen=True)
class StandardPush:
    name: str
    commands: tuple[PushCommand, ...]  # one per robot of the scenario, in order


@dataclass(frozen=True)
class PushMeasurement:
    displacement: float  # of the box centre over the measured period
    contact_forces: tuple[float, ...]  # each robot's mean push on the box along its direction, from the probe
    reported_forces: tuple[float, ...]  # the same as the drivers report it (momentum balance)


def push_command(alpha: float, beta: float, force: float, box_size) -> PushCommand:
    """The command an assistant gives for (alpha, beta, F)."""
    px, py, nx, ny = contact_point(alpha, *box_size)
    cb, sb = math.cos(beta), math.sin(beta)
    return PushCommand((px, py), (nx, ny), (nx * cb - ny * sb, nx * sb + ny * cb), float(force))


def standard_pushes(config, box_size) -> tuple[StandardPush, ...]:
    """Both robots on the box's left side, at +-2/3 of its half-height, pushing to the right
    (straight) or 20 degrees off the normal (angled)."""
    f_low, f_high = min(config.actions.forces), max(config.actions.forces)
    w, h = box_size
    corner = math.atan2(h / 3, w / 2)  # the ray from the centre through (-w/2, +-h/3)
    left = (math.pi + corner, math.pi - corner)
    beta = math.radians(ANGLE_DEG)
    out = []
    for shape, betas in (("straight", (0.0, 0.0)), ("angled", (beta, beta))):
        for label, forces in (("F_low + F_high", (f_low, f_high)), ("F_high + F_high", (f_high, f_high))):
            commands = tuple(push_command(a, b, f, box_size) for a, b, f in zip(left, betas, forces))
            out.append(StandardPush(f"{shape}, {label}", commands))
    return tuple(out)


class ContactProbe:
    """Sums the contact impulses between each robot and the box (a per-frame callback)."""

    def __init__(self, world: SimWorld):
        self.world = world
        self.impulses = [np.zeros(2) for _ in world.robots]
        for i, robot in enumerate(world.robots):
            world.space.on_collision(robot.shape.collision_type, BOX_TYPE, post_solve=self._add, data=i)

    def _add(self, arbiter: pymunk.Arbiter, space, index: int) -> None:
        # The impulse acts on the first shape, the robot; the box gets the opposite.
        self.impulses[index] -= arbiter.total_impulse

    def reset(self) -> None:
        for impulse in self.impulses:
            impulse[:] = 0.0


def measure_push(config, scenario: Scenario, push: StandardPush, *, continuing: bool) -> PushMeasurement:
    """Run ``push`` for one period after CONTINUED_PERIODS of the same push (continuing) or of
    the same forces from the box's bottom side (from rest)."""
    sim = Simulation(scenario, config.physics, config.control, np.random.default_rng(0))
    probe = ContactProbe(sim.world)
    rounds = config.rounds
    box_size = (scenario.box.width, scenario.box.height)
    w, h = box_size
    bottom = (math.atan2(-h / 2, -w / 3), math.atan2(-h / 2, w / 3))  # at -+2/3 of the bottom side's half-length
    before = push.commands if continuing else tuple(push_command(a, 0.0, c.force, box_size) for a, c in zip(bottom, push.commands))
    for driver, command in zip(sim.drivers, before):
        driver.send(command)
    for _ in range(CONTINUED_PERIODS):
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=Approach.PLACED)
    for driver, command in zip(sim.drivers, push.commands):
        driver.send(command)
    probe.reset()
    before = sim.world.box_pose()
    frames = sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=Approach.PLACED)
    after = sim.world.box_pose()
    duration = frames * config.physics.dt
    angle = after[2]
    contact, reported = [], []
    for impulse, driver, command in zip(probe.impulses, sim.drivers, push.commands):
        dx, dy = command.direction
        c, s = math.cos(angle), math.sin(angle)
        ux, uy = c * dx - s * dy, s * dx + c * dy  # the push direction in the world frame
        contact.append(float(impulse[0] * ux + impulse[1] * uy) / duration)
        fx, fy = driver.feedback().mean_force_on_box
        reported.append(fx * ux + fy * uy)
    return PushMeasurement(math.dist(before[:2], after[:2]), tuple(contact), tuple(reported))


def reference_config(config):
    """The same floor and pushes at dt = 1/240: the same push period in four times the frames."""
    p = config.physics
    frames = round(p.frames_per_step * p.dt / REFERENCE_DT)
    return dataclasses.replace(config, physics=dataclasses.replace(p, dt=REFERENCE_DT, frames_per_step=frames))


def physics_checks(config, scenario: Scenario) -> dict:
    """The three checks on every standard push; the headline figure of each is its worst case."""
    reference = reference_config(config)
    box_size = (scenario.box.width, scenario.box.height)
    pushes = {}
    for push in standard_pushes(config, box_size):
        rest = measure_push(config, scenario, push, continuing=False)
        going = measure_push(config, scenario, push, continuing=True)
        ref_rest = measure_push(reference, scenario, push, continuing=False)
        ref_going = measure_push(reference, scenario, push, continuing=True)
        desired = [c.force for c in push.commands]
        forces = rest.contact_forces + going.contact_forces
        pushes[push.name] = {
            "rest_over_continuing": rest.displacement / going.displacement,
            "dt_error": max(abs(rest.displacement / ref_rest.displacement - 1), abs(going.displacement / ref_going.displacement - 1)),
            "force_error": max(abs(f / d - 1) for f, d in zip(forces, desired + desired)),
            "report_error": max(
                abs(r / f - 1) for r, f in zip(rest.reported_forces + going.reported_forces, forces)
            ),
            "box_moved_per_step": going.displacement,
        }
    return {
        "rest_over_continuing": min(p["rest_over_continuing"] for p in pushes.values()),
        "dt_error": max(p["dt_error"] for p in pushes.values()),
        "force_error": max(p["force_error"] for p in pushes.values()),
        "report_error": max(p["report_error"] for p in pushes.values()),
        "pushes": pushes,
    }
