"""The quasi-static floor and the hybrid controller executed by pymunk (robots/physics_checks.py,
robots/control.py; docs/simulation.md): the checks that chose the push period, on every standard push."""

from __future__ import annotations

import dataclasses

import pytest
from simtools import make_sim, side_push

from pushlab.robots.physics_checks import measure_push, physics_checks, reference_config, standard_pushes
from pushlab.robots.scenario import load_scenario
from pushlab.robots.config import Approach

OPEN = load_scenario("open")
BOX = (OPEN.box.width, OPEN.box.height)


@pytest.fixture(scope="module")
def checks(paper_config):
    return physics_checks(paper_config, OPEN)


def test_the_standard_pushes_are_straight_and_angled_at_both_force_pairs(paper_config):
    pushes = standard_pushes(paper_config, BOX)
    assert [p.name for p in pushes] == [
        "straight, F_low + F_high", "straight, F_high + F_high", "angled, F_low + F_high", "angled, F_high + F_high",
    ]
    for push in pushes:
        forces = sorted(c.force for c in push.commands)
        assert forces in ([30.0, 60.0], [60.0, 60.0])
        for command in push.commands:
            assert command.contact[0] == pytest.approx(-60.0)  # the left side
            dot = command.normal[0] * command.direction[0] + command.normal[1] * command.direction[1]
            assert dot == pytest.approx(1.0 if push.name.startswith("straight") else 0.9397, abs=1e-4)


@pytest.mark.parametrize("index", range(4))
def test_a_push_from_rest_moves_the_box_nearly_as_far_as_one_that_goes_on(checks, paper_config, index):
    name = standard_pushes(paper_config, BOX)[index].name
    assert checks["pushes"][name]["rest_over_continuing"] >= 0.9, name


@pytest.mark.parametrize("index", range(4))
def test_displacement_is_within_5_percent_of_a_dt_1_240_reference(checks, paper_config, index):
    name = standard_pushes(paper_config, BOX)[index].name
    assert checks["pushes"][name]["dt_error"] <= 0.05, name


@pytest.mark.parametrize("index", range(4))
def test_the_robots_push_with_the_desired_force_within_5_percent(checks, paper_config, index):
    name = standard_pushes(paper_config, BOX)[index].name
    assert checks["pushes"][name]["force_error"] <= 0.05, name


@pytest.mark.parametrize("index", range(4))
def test_the_momentum_balance_agrees_with_the_contact_impulses_within_2_percent(paper_config, index):
    """The drivers measure their push once per period, from the robot's momentum; a probe on
    the contacts (a per-frame callback, the measurement the controller used to run on) agrees."""
    push = standard_pushes(paper_config, BOX)[index]
    for continuing in (False, True):
        m = measure_push(paper_config, OPEN, push, continuing=continuing)
        for reported, contact in zip(m.reported_forces, m.contact_forces):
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
    push = standard_pushes(paper_config, BOX)[1]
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
