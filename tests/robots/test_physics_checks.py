"""The quasi-static floor and the hybrid controller executed by pymunk (robots/physics_checks.py,
robots/control.py; docs/simulation.md): the checks that chose the push period, on every standard push."""

from __future__ import annotations

import dataclasses
import math

import pytest
from simtools import make_sim, side_push

from pushlab.robots.physics_checks import (
    AIMS, measure_push, nominal_torque, physics_checks, push_checks, reference_config, standard_pushes,
)
from pushlab.robots.scenario import load_scenario
from pushlab.robots.config import Approach

OPEN = load_scenario("open")
BOX = (OPEN.box.width, OPEN.box.height)


NAMES = [
    f"{shape}, {forces}"
    for shape in ("straight", "angled +20", "angled -20")
    for forces in ("F_low + F_high", "F_high + F_low", "F_high + F_high")
]


@pytest.fixture(scope="module")
def checks(paper_config):
    return physics_checks(paper_config, OPEN)


def test_the_standard_pushes_are_straight_and_angled_both_ways_in_both_force_assignments(paper_config):
    pushes = standard_pushes(paper_config, BOX)
    assert [p.name for p in pushes] == NAMES
    for push in pushes:
        first, second = push.commands
        assert first.contact == pytest.approx((-60.0, -80 / 3)) and second.contact == pytest.approx((-60.0, 80 / 3))
        assert [c.force for c in push.commands] == {"F_low + F_high": [30.0, 60.0], "F_high + F_low": [60.0, 30.0], "F_high + F_high": [60.0, 60.0]}[push.name.split(", ")[1]]
        beta = {"straight": 0.0, "angled +20": 20.0, "angled -20": -20.0}[push.name.split(", ")[0]]
        for command in push.commands:
            nx, ny = command.normal
            dx, dy = command.direction
            assert math.degrees(math.atan2(nx * dy - ny * dx, nx * dx + ny * dy)) == pytest.approx(beta)


def test_the_nominal_torque_is_the_desired_forces_at_the_contact_points(paper_config):
    pushes = {p.name: p for p in standard_pushes(paper_config, BOX)}
    assert nominal_torque(pushes["straight, F_low + F_high"]) == pytest.approx(-800.0)  # (60 - 30) 80/3, turning clockwise
    assert nominal_torque(pushes["straight, F_high + F_high"]) == pytest.approx(0.0, abs=1e-9)
    b = math.radians(20)
    assert nominal_torque(pushes["angled +20, F_high + F_low"]) == pytest.approx(-(60 + 30) * 60 * math.sin(b) + (60 - 30) * 80 / 3 * math.cos(b))
    assert nominal_torque(pushes["angled -20, F_low + F_high"]) == pytest.approx(-nominal_torque(pushes["angled +20, F_high + F_low"]))


@pytest.mark.parametrize("key", list(AIMS))
def test_every_check_is_within_its_aim_in_its_worst_case(checks, key):
    aim = AIMS[key]
    values = [push[key] for push in checks["pushes"].values()]
    assert len(values) == 9
    assert checks[key] == aim.worst(values) and checks["pushes"][checks["worst_push"][key]][key] == checks[key]
    assert aim.met(checks[key]), (key, checks[key], checks["worst_push"][key])


def test_the_worst_cases_as_measured(checks):
    """The figures docs/simulation.md gives: a push from rest moves the box as far as one that
    goes on (no lost first frame), as far as at dt = 1/240, and with the desired forces, along
    the push, across it and in their torque."""
    assert checks["within_aims"] is True
    assert 0.999 <= checks["rest_over_continuing"] <= 1.01
    assert checks["dt_error"] < 0.003
    assert checks["force_error"] < 0.001
    assert checks["first_push_force_error"] == pytest.approx(0.016, abs=0.002)  # the robot's own drag, before the force loop took it up
    assert checks["lateral_force"] < 0.025
    assert checks["torque_error"] < 0.045
    assert checks["report_error"] < 0.002
    for name, push in checks["pushes"].items():
        beta = {"straight": 0.0, "angled +20": 20.0, "angled -20": -20.0}[name.split(", ")[0]]
        assert push["box_heading_deg"] == pytest.approx(beta, abs=0.05), name  # the box goes where it is pushed


def test_a_hold_across_the_push_against_the_floor_fails_the_lateral_and_torque_checks(paper_config):
    """The checks measure what they say: a floor-fixed hold across the push (lateral_ratio 0.5,
    the earlier setting) shares the box's load with the bumper's friction, so the robots push
    the box sideways and their torque is off."""
    held = dataclasses.replace(paper_config, control=dataclasses.replace(paper_config.control, lateral_ratio=0.5))
    reference = reference_config(held)
    push = standard_pushes(held, BOX)[NAMES.index("angled +20, F_low + F_high")]
    figures = push_checks(held, reference, OPEN, push)
    assert figures["lateral_force"] > 0.06 and figures["torque_error"] > 0.05


def test_a_push_from_rest_loses_no_frame(paper_config):
    """From rest the box moves in the first frame as far as in any other: 18 frames' worth,
    not 17 (pymunk moves bodies before it solves)."""
    p = paper_config.physics
    push = standard_pushes(paper_config, BOX)[NAMES.index("straight, F_high + F_high")]
    rest = measure_push(paper_config, OPEN, push, continuing=False).displacement
    speed = (120 - p.box_friction_force) / p.box_drag
    assert rest == pytest.approx(speed * p.frames_per_step * p.dt, rel=0.003)
    assert rest > speed * (p.frames_per_step - 0.5) * p.dt


@pytest.mark.parametrize("index", range(9))
def test_the_momentum_balance_agrees_with_the_contact_impulses_within_2_percent(paper_config, index):
    """The drivers measure their push once per period, from the robot's momentum; a probe on
    the contacts (a per-frame callback, the measurement the controller used to run on) agrees."""
    push = standard_pushes(paper_config, BOX)[index]
    for continuing in (False, True):
        m = measure_push(paper_config, OPEN, push, continuing=continuing)
        for reported, contact in zip(m.reported_forces, m.forces.along):
            assert contact > 20.0
            assert reported == pytest.approx(contact, rel=0.02), (push.name, continuing)


def test_the_box_moves_as_far_per_step_as_the_friction_limited_speed_gives(checks, paper_config):
    p = paper_config.physics
    moved = checks["pushes"]["straight, F_high + F_high"]["box_moved_per_step"]
    assert moved == pytest.approx((120 - p.box_friction_force) / p.box_drag * p.frames_per_step * p.dt, rel=0.02)


def test_an_inertial_floor_fails_the_first_check(paper_config):
    """The check measures what it says: a floor whose bodies keep most of their velocity from
    frame to frame (the earlier, damped floor) makes a push from rest fall far short."""
    p = paper_config.physics
    inertial = dataclasses.replace(paper_config, physics=dataclasses.replace(p, floor_retention=0.95, box_drag=p.box_drag * 20))
    push = standard_pushes(paper_config, BOX)[NAMES.index("straight, F_high + F_high")]
    rest = measure_push(inertial, OPEN, push, continuing=False).displacement
    going = measure_push(inertial, OPEN, push, continuing=True).displacement
    assert rest / going < 0.8


def test_the_reference_has_the_same_period_in_four_times_the_frames(paper_config):
    reference = reference_config(paper_config).physics
    p = paper_config.physics
    assert reference.dt == pytest.approx(1 / 240)
    assert reference.frames_per_step * reference.dt == pytest.approx(p.frames_per_step * p.dt, rel=1e-5)
    # The same drags: the masses follow the frame (m = b dt / (1 - retention)).
    assert reference.box_drag == p.box_drag
    assert reference.box_mass == pytest.approx(p.box_mass / 4, rel=1e-5)


def test_no_python_runs_between_the_frames_of_a_push(paper_config):
    """While every robot pushes or holds, a period is one call into pymunk for all its frames;
    no driver is steered frame by frame."""
    sim = make_sim(paper_config, OPEN)
    for driver, y in zip(sim.drivers, (-80 / 3, 80 / 3)):
        driver.send(side_push((-60, y), (1, 0), 60.0))
    calls = {"step": [], "steer": 0}
    step = sim.world.step

    def counted_step(frames=1):
        calls["step"].append(frames)
        step(frames)

    sim.world.step = counted_step
    for driver in sim.drivers:
        steer = driver.steer

        def counted_steer(steer=steer):
            calls["steer"] += 1
            steer()

        driver.steer = counted_steer
    rounds = paper_config.rounds
    for _ in range(3):
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=Approach.PLACED)
    assert calls == {"step": [paper_config.physics.frames_per_step] * 3, "steer": 0}
