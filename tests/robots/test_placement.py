"""Placed approach (robots/simulation.py ``run_period(approach=Approach.PLACED)``, robots/sim_driver.py ``place``,
``_claim_spots``; robots/world.py ``robot_fits``, ``put_robot``, ``bring_to_rest``).

With ``Approach.PLACED`` step one of a period is not simulated: the box is brought to rest, and each
approaching pusher is put at its contact point unless its spot is taken or out of reach, in
which case it drives there. Two robots never push from one spot. Everything runs in the real
pymunk world; the only instrumentation is a spy around ``SimDriver.place`` that records what
the world looked like when a robot was (or was not) placed.
"""

from __future__ import annotations

import math

import pytest
from simtools import distance_to_box, make_sim, rotate, scenario_data, side_push, to_world, write_scenario

from pushlab.robots.drivers import HoldCommand, Phase
from pushlab.robots.scenario import ROBOT_RADIUS, load_scenario
from pushlab.robots.sim_driver import PLACED_DEPTH
from pushlab.robots.config import Approach

F_LOW, F_HIGH = 30.0, 60.0
# Two distinct contact points on the box's left side (open: a 120 x 80 box), both pushing +x.
LEFT_LOW = side_push((-60, -80 / 3), (1, 0), F_HIGH)
LEFT_HIGH = side_push((-60, 80 / 3), (1, 0), F_HIGH)
LEFT_MID = side_push((-60, 0), (1, 0), F_HIGH)
# The middle of the bottom side (open: its standing spot (150, 75) is 20 below r1's start
# (150, 55) and far from r2's start (80, 120)).
BOTTOM_MID = side_push((0, -40), (0, 1), F_HIGH)
PLACED_TOLERANCE = 1.5  # a placed robot has pushed for one period: contact slop and the solver


def run(sim, config, approach: Approach = Approach.PLACED) -> int:
    return sim.run_period(config.rounds.approach_max_frames, config.rounds.sweep_max_frames, approach=approach)


def standing_spot(pose, command, depth: float = 0.0):
    """Where a robot's centre is when it touches the box at the command's contact point (``depth`` into it)."""
    cx, cy = to_world(pose, command.contact)
    nx, ny = rotate(pose, command.normal)
    return (cx - nx * (ROBOT_RADIUS - depth), cy - ny * (ROBOT_RADIUS - depth))


def box_speed(world) -> float:
    return world.box.velocity.length + abs(world.box.angular_velocity) * world.box_radius


def angle_between(a: float, b: float) -> float:
    """|a - b| modulo 2 pi, in [0, pi]."""
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def spy_place(sim) -> list[dict]:
    """Wrap each driver's ``place`` (on the instance) to record the world as it was called and
    what it did; the original still runs."""
    calls: list[dict] = []
    for driver in sim.drivers:
        original = driver.place

        def spy(driver=driver, original=original):
            record = {"name": driver.name, "box_speed": box_speed(driver.world), "box_x": driver.world.box_pose()[0], "before": driver.robot.position}
            record["ok"] = original()
            record["after"], record["angle"] = driver.robot.position, driver.robot.body.angle
            calls.append(record)
            return record["ok"]

        driver.place = spy
    return calls


def frame_positions(sim, index: int) -> list[tuple[float, float]]:
    """Record robot ``index``'s position after every physics frame (wraps the world's step, run
    one frame at a time)."""
    positions: list[tuple[float, float]] = []
    original = sim.world.step

    def step(frames=1):
        for _ in range(frames):
            original()
            positions.append(sim.world.robots[index].position)

    sim.world.step = step
    return positions


# -- 1. placed approach --------------------------------------------------------------------------


def test_placed_pushers_stand_at_their_contact_points_facing_the_push(paper_config):
    sim = make_sim(paper_config, load_scenario("open"))
    commands = (LEFT_LOW, LEFT_HIGH)
    for driver, command in zip(sim.drivers, commands):
        driver.send(command)
    calls = spy_place(sim)
    pose0 = sim.world.box_pose()
    run(sim, paper_config)
    pose = sim.world.box_pose()
    assert [c["ok"] for c in calls] == [True, True]
    for driver, command, call in zip(sim.drivers, commands, calls):
        assert driver.phase == Phase.PUSH
        # Put exactly at the spot (a hair into the box, to touch it from the first frame) and
        # facing along the push when placed...
        assert call["after"] == pytest.approx(standing_spot(pose0, command, PLACED_DEPTH), abs=1e-9)
        direction = math.atan2(*reversed(rotate(pose0, command.direction)))
        assert angle_between(call["angle"], direction) < 1e-9
        # ...and still there after pushing for a period: centre ROBOT_RADIUS off the outline at
        # the commanded contact point.
        position = driver.robot.position
        assert math.dist(position, standing_spot(pose, command)) < PLACED_TOLERANCE, (driver.name, position)
        assert distance_to_box(sim.world, position) == pytest.approx(ROBOT_RADIUS, abs=PLACED_TOLERANCE)
        # While pushing, a mobile robot keeps facing the push.
        assert math.degrees(angle_between(driver.robot.body.angle, direction)) < 1e-6, driver.name
        assert driver.feedback().mean_force_on_box[0] > 0.5 * F_HIGH  # it really pushes, along +x
    # Both at F_high on one side beat the box's friction (80): it moves in the push direction.
    assert pose[0] - pose0[0] > 0.1
    for _ in range(3):
        run(sim, paper_config)
    pose = sim.world.box_pose()
    assert pose[0] - pose0[0] > 3.0
    assert abs(pose[1] - pose0[1]) < 0.2 * (pose[0] - pose0[0])


def test_placed_approach_takes_far_fewer_frames_than_driving(paper_config):
    frames = {}
    for approach in Approach:
        sim = make_sim(paper_config, load_scenario("open"))
        for driver, command in zip(sim.drivers, (LEFT_LOW, LEFT_HIGH)):
            driver.send(command)
        frames[approach] = run(sim, paper_config, approach)
        assert [d.phase for d in sim.drivers] == [Phase.PUSH, Phase.PUSH], approach
    period = paper_config.physics.frames_per_step
    # Placed: no frame to settle or to arrive, only the push period.
    assert frames[Approach.PLACED] == period
    # Driven, the approach alone takes dozens of frames.
    assert frames[Approach.DRIVEN] - period > 50, frames


# -- 2. coming to rest ----------------------------------------------------------------------------


def test_box_is_at_rest_before_robots_are_placed(paper_config):
    """On the quasi-static floor the box stops within a frame when the push ends; placing brings
    it to rest at once instead of simulating that frame, and robots are placed against it there."""
    sim = make_sim(paper_config, load_scenario("open"))
    for driver, command in zip(sim.drivers, (LEFT_LOW, LEFT_HIGH)):
        driver.send(command)
    for _ in range(6):
        run(sim, paper_config)
    assert box_speed(sim.world) > 1.0  # the box is sliding when the period ends
    calls = spy_place(sim)
    new = (side_push((-20, -40), (0, 1), F_HIGH), side_push((20, -40), (0, 1), F_HIGH))
    for driver, command in zip(sim.drivers, new):
        driver.send(command)
    pose_before = sim.world.box_pose()
    frames = run(sim, paper_config)
    assert [c["ok"] for c in calls] == [True, True]
    for call in calls:
        assert call["box_speed"] == 0.0, call
        assert call["box_x"] == pose_before[0]  # not a frame went by
    for driver, command, call in zip(sim.drivers, new, calls):
        assert call["after"] == pytest.approx(standing_spot(pose_before, command, PLACED_DEPTH), abs=1e-9)
    assert frames == paper_config.physics.frames_per_step
    assert [d.phase for d in sim.drivers] == [Phase.PUSH, Phase.PUSH]


# -- 3. fallback: the spot is taken ------------------------------------------------------------------


def test_robot_drives_when_a_block_takes_its_spot(paper_config):
    sim = make_sim(paper_config, load_scenario("open"))
    command = LEFT_HIGH
    spot = standing_spot(sim.world.box_pose(), command)  # (85, 146.7): r2 starts at (80, 120)
    # An 8-wide block just off the box (it may not overlap the box) covering the spot.
    sim.world.add_obstacle("removable", "square", spot[0] - 0.5, spot[1], 8.0)
    r2 = sim.drivers[1]
    r2.send(command)
    start = r2.robot.position
    calls = spy_place(sim)
    positions = frame_positions(sim, 1)
    frames = run(sim, paper_config)
    call = next(c for c in calls if c["name"] == r2.name)
    assert call["ok"] is False
    assert call["after"] == call["before"] == start  # not teleported
    # It drove instead: no frame moves it much further than its top speed allows (a contact may
    # add a little; being put at the spot would be a 27-unit jump), and it has used the whole
    # approach time.
    step = paper_config.physics.robot_max_speed * paper_config.physics.dt
    jumps = [math.dist(a, b) for a, b in zip([start] + positions, positions)]
    assert max(jumps) <= 1.1 * step
    assert sum(jumps) > 10.0
    assert frames == paper_config.rounds.approach_max_frames + paper_config.physics.frames_per_step
    assert math.dist(r2.robot.position, spot) > PLACED_TOLERANCE
    assert r2.phase == Phase.APPROACH


def test_arm_is_not_placed_beyond_its_reach(paper_config, tmp_path):
    data = scenario_data("testbed")
    data["robots"][0]["reach"] = 150  # base (200, 8); the box's right side is in reach, its left is not
    scenario = load_scenario(str(write_scenario(tmp_path, data)))
    for command, reachable in ((side_push((60, 0), (-1, 0), F_LOW), True), (side_push((-60, 0), (1, 0), F_LOW), False)):
        sim = make_sim(paper_config, scenario)
        arm = sim.drivers[0]
        arm.send(command)
        spot = standing_spot(sim.world.box_pose(), command)
        assert (math.dist(arm.robot.base, spot) < arm.robot.reach) is reachable
        start = arm.robot.position
        calls = spy_place(sim)
        frames = run(sim, paper_config)
        call = next(c for c in calls if c["name"] == arm.name)
        assert call["ok"] is reachable
        if reachable:
            assert call["after"] == pytest.approx(standing_spot(sim.world.box_pose(), command, PLACED_DEPTH), abs=0.5)
            assert arm.phase == Phase.PUSH
            assert frames == paper_config.physics.frames_per_step
        else:
            assert call["after"] == start
            # It tries to drive there, stretched out at its reach, and never arrives.
            assert arm.phase == Phase.APPROACH
            assert math.dist(arm.robot.base, arm.robot.position) <= arm.robot.reach + 0.5
            assert math.dist(arm.robot.position, spot) > 20
            assert frames == paper_config.rounds.approach_max_frames + paper_config.physics.frames_per_step


# -- 4. two robots, one spot -------------------------------------------------------------------------


def test_second_robot_for_a_taken_spot_is_blocked(paper_config):
    sim = make_sim(paper_config, load_scenario("open"))
    r1, r2 = sim.drivers
    for driver in sim.drivers:
        driver.send(BOTTOM_MID)
    start2 = r2.robot.position
    run(sim, paper_config)
    pose = sim.world.box_pose()
    # Neither pushed before: the first in the sequence gets the spot.
    assert (r1.phase, r2.phase) == (Phase.PUSH, Phase.BLOCKED)
    assert math.dist(r1.robot.position, standing_spot(pose, BOTTOM_MID)) < PLACED_TOLERANCE
    # The blocked robot waits where it was, far from the spot, and exerts nothing on the box.
    assert math.dist(r2.robot.position, start2) < 1.0
    assert math.dist(r2.robot.position, standing_spot(pose, BOTTOM_MID)) > 50
    assert math.hypot(*r2.feedback().mean_force_on_box) < 1.0
    assert r1.feedback().mean_force_on_box[1] > 0.5 * F_HIGH


def test_robot_already_pushing_keeps_its_spot_then_both_push_when_points_differ(paper_config):
    sim = make_sim(paper_config, load_scenario("open"))
    r1, r2 = sim.drivers
    r2.send(LEFT_MID)
    run(sim, paper_config)
    assert (r1.phase, r2.phase) == (Phase.HOLD, Phase.PUSH)
    # Now r1, earlier in the sequence, is sent to the same point: r2 was pushing there, it keeps it.
    r1.send(LEFT_MID)
    start1 = r1.robot.position
    run(sim, paper_config)
    pose = sim.world.box_pose()
    assert (r1.phase, r2.phase) == (Phase.BLOCKED, Phase.PUSH)
    assert math.dist(r1.robot.position, start1) < 1.0
    assert math.dist(r1.robot.position, standing_spot(pose, LEFT_MID)) > 30
    assert math.hypot(*r1.feedback().mean_force_on_box) < 1.0
    assert math.dist(r2.robot.position, standing_spot(pose, LEFT_MID)) < PLACED_TOLERANCE
    assert r2.feedback().mean_force_on_box[0] > 0.5 * F_HIGH
    # Next period r2 moves to another point; r1 keeps its (unchanged) command, so only the
    # unblocking at the start of the period lets it go: both push.
    r2.send(LEFT_HIGH)
    run(sim, paper_config)
    pose = sim.world.box_pose()
    assert (r1.phase, r2.phase) == (Phase.PUSH, Phase.PUSH)
    for driver, command in ((r1, LEFT_MID), (r2, LEFT_HIGH)):
        assert math.dist(driver.robot.position, standing_spot(pose, command)) < PLACED_TOLERANCE, driver.name
        assert driver.feedback().mean_force_on_box[0] > 0.5 * F_HIGH, driver.name


def test_robot_pushing_at_a_spot_keeps_it_when_only_its_force_changes(paper_config):
    """r2 pushed from P last period and now pushes from P with another force (with
    ``exclusion: exact`` r1 may pick P with a force of its own): r2 already pushes from that
    spot, so it keeps it and r1, though earlier in the sequence, waits."""
    sim = make_sim(paper_config, load_scenario("open"))
    r1, r2 = sim.drivers
    r2.send(side_push((-60, 0), (1, 0), F_LOW))
    run(sim, paper_config)
    assert r2.phase == Phase.PUSH
    spot = standing_spot(sim.world.box_pose(), LEFT_MID)
    assert math.dist(r2.robot.position, spot) < PLACED_TOLERANCE
    r2.send(LEFT_MID)  # same point, F_high
    r1.send(side_push((-60, 0), (1, 0), F_LOW))
    run(sim, paper_config)
    assert (r1.phase, r2.phase) == (Phase.BLOCKED, Phase.PUSH)


# -- 5. determinism ----------------------------------------------------------------------------------


def test_placed_runs_are_deterministic(paper_config):
    schedule = [
        (LEFT_LOW, LEFT_HIGH),
        (LEFT_LOW, LEFT_HIGH),
        (BOTTOM_MID, side_push((-60, 0), (1, 0), F_LOW)),
        (side_push((-20, -40), (0, 1), F_HIGH), side_push((20, -40), (0, 1), F_HIGH)),
        (HoldCommand((400.0, 400.0)), LEFT_MID),
        (LEFT_MID, LEFT_MID),  # one of them blocked
    ]

    def trace():
        sim = make_sim(paper_config, load_scenario("open"), seed=7)
        out = []
        for commands in schedule:
            for driver, command in zip(sim.drivers, commands):
                driver.send(command)
            frames = run(sim, paper_config)
            out.append((frames, sim.world.box_pose(), tuple(r.position for r in sim.world.robots), tuple(d.phase for d in sim.drivers)))
        return out

    first, second = trace(), trace()
    assert first == second  # bit for bit
    assert Phase.BLOCKED in first[-1][3]  # the last period covers a blocked robot too
    x0 = load_scenario("open").box.x
    assert first[-1][1][0] - x0 > 1.0  # the box did move: the comparison is not of a still world
