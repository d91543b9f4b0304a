"""Low-level control (robots/control.py, robots/sim_driver.py, robots/kinds.py; docs/simulation.md).

Force and position errors are measured in the real pymunk world through the drivers' own
feedback (the force a robot exerts on the box, from contact impulses) and the bodies' poses.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from simtools import (
    distance_to_rectangle,
    force_along,
    make_sim,
    push_at,
    robot_depths,
    scenario_data,
    segment_rectangle_distance,
    side_push,
    to_box_frame,
    to_world,
    write_scenario,
)

from pushlab.robots.control import HOLD_ALL, ModelIdentifier, Selection, path_waypoint
from pushlab.robots.drivers import HoldCommand, Phase
from pushlab.robots.lab import Lab, round_seed
from pushlab.robots.scenario import ROBOT_RADIUS, load_scenario
from pushlab.robots.sim_driver import STEER_EVERY
from pushlab.robots.config import Approach

PERIOD_FRAMES = 15
# How far a robot's disc may sink into the box: pymunk moves bodies before it resolves their
# contacts, so a robot that loses the box for a frame (at most the top speed, 2 units a frame)
# lands that far in it before the contact pushes it out; plus the contact slop.
INSIDE_TOLERANCE = 2.2


def run_periods(sim, config, n):
    """Run ``n`` push periods; each period's mean force on the box, per robot (world frame)."""
    rounds = config.rounds
    out = []
    for _ in range(n):
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames)
        out.append([d.feedback().mean_force_on_box for d in sim.drivers])
    return out


# -- force control --------------------------------------------------------------------------------


@pytest.mark.parametrize("force", [60.0, 30.0])
def test_force_error_on_a_box_that_does_not_move(paper_config, force):
    """One robot cannot slide the box (friction 80): its push settles on the desired force."""
    sim = make_sim(paper_config, load_scenario("open"))
    command = side_push((-60, 0), (1, 0), force)
    sim.drivers[1].send(command)
    forces = run_periods(sim, paper_config, 32)  # 8 s
    assert sim.drivers[1].phase == Phase.PUSH
    pose = sim.world.box_pose()
    last = [force_along(f[1], pose, command.direction) for f in forces[-8:]]  # the last 2 s
    assert np.mean(last) == pytest.approx(force, rel=0.05)
    assert all(abs(v - force) <= 0.05 * force for v in last), last
    assert forces[-1][0] == (0.0, 0.0)  # the other robot does not touch the box


def test_force_error_while_two_robots_push_a_moving_box(paper_config):
    sim = make_sim(paper_config, load_scenario("open"))
    commands = (side_push((-60, -80 / 3), (1, 0), 60.0), side_push((-60, 80 / 3), (1, 0), 60.0))
    for driver, command in zip(sim.drivers, commands):
        driver.send(command)
    x0 = sim.world.box_pose()[0]
    forces = run_periods(sim, paper_config, 24)  # 6 s
    pose = sim.world.box_pose()
    assert pose[0] - x0 > 20  # the box really moves
    for i, command in enumerate(commands):
        last = [force_along(f[i], pose, command.direction) for f in forces[-8:]]
        assert np.mean(last) == pytest.approx(60.0, rel=0.05), (i, last)


def test_driver_keeps_executing_its_last_command(paper_config):
    """No new command for many periods: the robots go on pushing (a slow decision never stalls them)."""
    sim = make_sim(paper_config, load_scenario("open"))
    commands = (side_push((-60, -80 / 3), (1, 0), 60.0), side_push((-60, 80 / 3), (1, 0), 60.0))
    for driver, command in zip(sim.drivers, commands):
        driver.send(command)
    xs = []
    for _ in range(12):
        run_periods(sim, paper_config, 1)
        xs.append(sim.world.box_pose()[0])
        for driver, command in zip(sim.drivers, commands):
            driver.send(command)  # the same command again changes nothing
    steps = np.diff(xs[3:])
    assert (steps > 0.5).all(), xs
    assert all(d.phase == Phase.PUSH for d in sim.drivers)


# -- position control ------------------------------------------------------------------------------

HOLDS = [
    ("open", 0, (30, 0)),
    ("open", 0, (-30, -20)),
    ("open", 0, (0, -40)),
    ("open", 1, (-40, 0)),  # straight back: the drive must turn round
    ("open", 1, (-20, 35)),
    ("testbed", 0, (40, 10)),  # the arm's end effector
    ("testbed", 0, (-30, -20)),
    ("testbed", 0, (30, -25)),
    ("testbed", 1, (-20, 40)),
]


@pytest.mark.parametrize("name, index, offset", HOLDS)
def test_position_error_after_settling(paper_config, name, index, offset):
    sim = make_sim(paper_config, load_scenario(name))
    robot = sim.world.robots[index]
    target = (robot.position[0] + offset[0], robot.position[1] + offset[1])
    assert 25 <= math.dist(robot.position, target) <= 50
    sim.drivers[index].send(HoldCommand(target))
    errors = []
    for _ in range(16):  # 4 s
        run_periods(sim, paper_config, 1)
        errors.append(math.dist(robot.position, target))
    assert max(errors[-4:]) < 1.0, errors  # the whole last second


def _arm_reach_run(config, scenario, frames_per_command=150):
    """Command the arm far outside its reach, then to push at every contact point; the worst
    excess of its end effector's distance from the base over its reach, every frame."""
    sim = make_sim(config, scenario)
    driver, robot = sim.drivers[0], sim.world.robots[0]
    assert robot.kind == "arm"
    (bx, by), reach = robot.base, robot.reach
    commands = [
        HoldCommand((bx, by + 2 * reach)),
        HoldCommand((bx - 2 * reach, by + reach)),
        HoldCommand((bx + 3 * reach, by)),
        HoldCommand((sim.world.width, sim.world.height)),
        HoldCommand((0.0, sim.world.height)),
    ]
    commands += [push_at(a, 60.0) for a in np.linspace(-math.pi, math.pi, 12, endpoint=False)]
    commands += [HoldCommand((bx, by + 2 * reach)), push_at(math.pi / 2, 60.0), HoldCommand((-1e4, 1e4))]
    worst = -math.inf
    for command in commands:
        driver.send(command)
        for _ in range(frames_per_command):
            sim._steered_frames(1)
            worst = max(worst, math.dist(robot.position, (bx, by)) - reach)
    return worst


REACH_TOLERANCE = 0.5  # a tenth of the robot's radius


def test_arm_stays_within_reach_in_the_testbed(paper_config):
    assert _arm_reach_run(paper_config, load_scenario("testbed")) <= REACH_TOLERANCE


def test_arm_stays_within_a_short_reach(paper_config, tmp_path):
    """The testbed with an arm that just reaches the box (150 from a base 129 from the box centre)."""
    data = scenario_data("testbed")
    data["robots"][0]["reach"] = 150
    scenario = load_scenario(str(write_scenario(tmp_path, data)))
    worst = _arm_reach_run(paper_config, scenario)
    assert worst <= REACH_TOLERANCE, f"the end effector went {worst:.2f} beyond its reach of 150"


# -- robots never inside the box ------------------------------------------------------------------------


def _watch_frames(sim):
    """Instrument a simulation (the world untouched): record the smallest robot-to-box distance
    after every frame (the world's steps of several frames are run one frame at a time)."""
    worst = {"depth": math.inf, "where": None}
    step = sim.world.step

    def watched(frames=1):
        for _ in range(frames):
            step()
            for robot, d in zip(sim.world.robots, robot_depths(sim.world)):
                if d < worst["depth"]:
                    worst["depth"], worst["where"] = d, (robot.name, robot.position, sim.world.box_pose(), sim.world.frames)

    sim.world.step = watched
    return worst


@pytest.mark.parametrize("name", ["open", "paper-8b"])
def test_no_robot_inside_the_box_during_a_round(paper_config, name):
    lab = Lab(paper_config, load_scenario(name), round_seed(3, 0))
    worst = _watch_frames(lab.plant)
    for _ in range(250):
        lab.step()
    assert len(lab.learning.records) >= 200
    assert math.dist(lab.plant.world.box_pose()[:2], (150, 120)) > 50  # the box went places
    assert worst["depth"] >= ROBOT_RADIUS - INSIDE_TOLERANCE, worst


@pytest.mark.parametrize("name", ["open", "paper-8b"])
def test_no_robot_inside_the_box_under_random_commands(paper_config, name):
    sim = make_sim(paper_config, load_scenario(name), seed=4)
    worst = _watch_frames(sim)
    rng = np.random.default_rng(17)
    for _ in range(120):
        for driver in sim.drivers:
            if rng.random() < 0.8:
                driver.send(push_at(rng.uniform(-math.pi, math.pi), rng.choice([30.0, 60.0]), beta=rng.uniform(-0.5, 0.5)))
            else:
                driver.send(HoldCommand(driver.feedback().position))  # wait where it is
        run_periods(sim, paper_config, 1)
    assert worst["depth"] >= ROBOT_RADIUS - INSIDE_TOLERANCE, worst


# -- model identification ------------------------------------------------------------------------------


@pytest.mark.parametrize("mass, drag, forgetting", [(1.7, 2.3, 0.995), (0.6, 0.4, 1.0), (3.0, 5.0, 0.99)])
def test_rls_converges_to_mass_and_drag(mass, drag, forgetting):
    rng = np.random.default_rng(1)
    model = ModelIdentifier(1.0, forgetting)
    for _ in range(600):
        a, v = rng.normal(0, 50), rng.normal(0, 30)
        model.update(a, v, mass * a + drag * v)
    assert model.mass == pytest.approx(mass, rel=0.02)
    assert model.drag == pytest.approx(drag, rel=0.02)


def test_rls_on_a_simulated_trajectory_with_noise():
    """m dv/dt = u - b v driven by a varying force, measured with a little noise."""
    rng = np.random.default_rng(2)
    m, b, dt = 1.3, 2.5, 1 / 60
    model = ModelIdentifier(1.0, 0.999)
    v = 0.0
    for k in range(3000):
        u = 80 * math.sin(0.05 * k) + 40 * math.sin(0.31 * k)
        a = (u - b * v) / m
        model.update(a + rng.normal(0, 0.2), v + rng.normal(0, 0.02), u)
        v += a * dt
    assert model.mass == pytest.approx(m, rel=0.02)
    assert model.drag == pytest.approx(b, rel=0.02)


def test_rls_follows_a_change_of_the_plant():
    rng = np.random.default_rng(3)
    model = ModelIdentifier(1.0, 0.99)
    for m, b in ((1.0, 1.0), (2.5, 3.0)):
        for _ in range(1500):
            a, v = rng.normal(0, 50), rng.normal(0, 30)
            model.update(a, v, m * a + b * v)
        assert (model.mass, model.drag) == pytest.approx((m, b), rel=0.02)


def test_rls_ignores_standing_still():
    model = ModelIdentifier(1.0, 0.995)
    before = (model.mass, model.drag)
    for _ in range(100):
        model.update(0.0, 0.0, 5.0)
    assert (model.mass, model.drag) == before


def test_simulated_robot_is_identified_on_line(paper_config):
    """Started from a wrong model (three times the mass, no drag), the identifier finds the
    robot's mass and drag while it drives around the box to contact points."""
    sim = make_sim(paper_config, load_scenario("open"))
    driver = sim.drivers[0]
    p = paper_config.physics
    driver.servo.model = ModelIdentifier(3.0 * p.robot_mass, paper_config.control.rls_forgetting)
    # The other robot waits far off: a bump into it is no free motion to learn from.
    far = (600.0, 500.0)
    sim.world.put_robot(sim.world.robots[1], far, 0.0)
    sim.drivers[1].send(HoldCommand(far))
    for alpha in (0.0, 2.0, -2.0, 1.0, -0.5):
        driver.send(push_at(alpha, 30.0))
        sim.run_period(paper_config.rounds.approach_max_frames, paper_config.rounds.sweep_max_frames, approach=Approach.DRIVEN)
    assert driver.servo.model.mass == pytest.approx(p.robot_mass, rel=0.1)
    assert driver.servo.model.drag == pytest.approx(p.robot_drag, rel=0.1)


# -- selection matrices -------------------------------------------------------------------------------------


def _mat(m):
    return np.array(m, dtype=float)


@pytest.mark.parametrize("angle_deg", [0, 30, 90, 135, 180, 200.5, 270, 333])
def test_selection_matrices_split_the_plane(angle_deg):
    t = math.radians(angle_deg)
    d = np.array([math.cos(t), math.sin(t)])
    sel = Selection((float(d[0]), float(d[1])))
    lam, lam_f = _mat(sel.position_matrix), _mat(sel.force_matrix)
    assert lam + lam_f == pytest.approx(np.eye(2), abs=1e-12)
    assert lam_f == pytest.approx(np.outer(d, d), abs=1e-12)  # projection on the force direction
    assert lam_f @ lam_f == pytest.approx(lam_f, abs=1e-12) and lam @ lam == pytest.approx(lam, abs=1e-12)
    assert lam @ d == pytest.approx([0, 0], abs=1e-12)
    assert np.trace(lam) == pytest.approx(1.0) and np.trace(lam_f) == pytest.approx(1.0)
    rng = np.random.default_rng(int(angle_deg * 10))
    for v in rng.normal(0, 10, size=(5, 2)):
        assert lam_f @ v == pytest.approx((v @ d) * d, abs=1e-9)
        assert lam @ v == pytest.approx(v - (v @ d) * d, abs=1e-9)


def test_hold_selects_position_control_everywhere():
    assert _mat(HOLD_ALL.position_matrix) == pytest.approx(np.eye(2))
    assert _mat(HOLD_ALL.force_matrix) == pytest.approx(np.zeros((2, 2)))


# -- paths around the box ---------------------------------------------------------------------------------

BOX = (120.0, 80.0)
BOUNDS = (950.0, 700.0)


def _free_point(rng, pose):
    """A random floor point where a robot does not touch the box."""
    while True:
        p = (rng.uniform(ROBOT_RADIUS + 1, BOUNDS[0] - ROBOT_RADIUS - 1), rng.uniform(ROBOT_RADIUS + 1, BOUNDS[1] - ROBOT_RADIUS - 1))
        if distance_to_rectangle(to_box_frame(pose, p), *(0.5 * s for s in BOX)) > ROBOT_RADIUS + 0.5:
            return p


def _random_case(rng, margin):
    """A box pose and two points that do not touch it (a robot there keeps off the box)."""
    pose = (rng.uniform(margin, BOUNDS[0] - margin), rng.uniform(margin, BOUNDS[1] - margin), rng.uniform(-math.pi, math.pi))
    return pose, _free_point(rng, pose), _free_point(rng, pose)


def _clear(pose, a, b) -> float:
    """How far the segment a-b keeps off the box (box frame, exact)."""
    return segment_rectangle_distance(to_box_frame(pose, a), to_box_frame(pose, b), 0.5 * BOX[0], 0.5 * BOX[1])


def _follow(start, goal, pose, clearance=15.0):
    """Follow path_waypoint hop by hop; every segment it returns must keep off the box."""
    here, hops = start, 0
    while True:
        w = path_waypoint(here, goal, pose, BOX, clearance=clearance, radius=ROBOT_RADIUS, bounds=BOUNDS)
        if w is None:
            return None, hops
        assert _clear(pose, here, w) >= ROBOT_RADIUS - 1e-9, (here, w, pose)
        hops += 1
        if w == goal:
            return w, hops
        assert hops <= 4, (start, goal, pose)
        here = w


def test_waypoints_never_cross_the_box_away_from_walls():
    rng = np.random.default_rng(5)
    for _ in range(1500):
        pose, start, goal = _random_case(rng, margin=160)  # corners never clamped by the walls
        reached, _ = _follow(start, goal, pose)
        assert reached == goal


def test_waypoints_never_cross_the_box_near_walls():
    rng = np.random.default_rng(6)
    found = 0
    for _ in range(1500):
        pose, start, goal = _random_case(rng, margin=50)
        reached, _ = _follow(start, goal, pose)
        found += reached is not None
    assert found > 1300  # a way round is found nearly always


def test_waypoints_to_the_contact_points():
    """The goals the drivers use: the entry of the lane along a contact point's normal (clearance
    + radius + 2 off the outline), and points just off the outline where the push starts."""
    rng = np.random.default_rng(7)
    lane = 15.0 + ROBOT_RADIUS + 2.0
    for _ in range(300):
        pose = (rng.uniform(200, 750), rng.uniform(200, 500), rng.uniform(-math.pi, math.pi))
        cmd = push_at(rng.uniform(-math.pi, math.pi), 60.0)
        start = _free_point(rng, pose)
        for off in (lane, ROBOT_RADIUS + 0.6):
            target = to_world(pose, (cmd.contact[0] - cmd.normal[0] * off, cmd.contact[1] - cmd.normal[1] * off))
            reached, _ = _follow(start, target, pose)
            assert reached == target, (start, target, pose)
        # exactly where a pushing robot stands: no segment may cross the box (None is allowed)
        target = to_world(pose, (cmd.contact[0] - cmd.normal[0] * (ROBOT_RADIUS + 0.5), cmd.contact[1] - cmd.normal[1] * (ROBOT_RADIUS + 0.5)))
        _follow(start, target, pose)


def test_pressed_against_the_box_steps_straight_out():
    pose = (400.0, 300.0, 0.3)
    for local in ((60.0 + 2.0, 10.0), (-30.0, -40.0 - 1.0), (0.0, 44.0)):
        start = to_world(pose, local)
        w = path_waypoint(start, (900.0, 650.0), pose, BOX, clearance=15, radius=ROBOT_RADIUS, bounds=BOUNDS)
        out = to_box_frame(pose, w)
        assert distance_to_rectangle(out, 60.0, 40.0) >= ROBOT_RADIUS
        assert math.dist(start, w) < ROBOT_RADIUS + 2.0  # a short step, not a crossing


# -- robot kinds ------------------------------------------------------------------------------------------


def test_arm_joint_angles_reach_the_end_effector(paper_config):
    """Two equal links of reach / 2 with the shoulder and elbow angles land on the end effector,
    and the wrist points where it was asked to."""
    sim = make_sim(paper_config, load_scenario("testbed"))
    driver, robot = sim.drivers[0], sim.world.robots[0]
    (bx, by), link = robot.base, 0.5 * robot.reach
    for target in ((150.0, 30.0), (300.0, 200.0), (60.0, 250.0), (250.0, 60.0)):
        driver.send(HoldCommand(target))
        run_periods(sim, paper_config, 8)
        for wrist_direction in (0.0, 1.0, -2.5):
            shoulder, elbow, wrist, roll = driver.steering.joint_angles(wrist_direction)
            x = bx + link * math.cos(shoulder) + link * math.cos(shoulder + elbow)
            y = by + link * math.sin(shoulder) + link * math.sin(shoulder + elbow)
            assert (x, y) == pytest.approx(robot.position, abs=1e-6)
            heading = shoulder + elbow + wrist
            assert (math.cos(heading), math.sin(heading)) == pytest.approx((math.cos(wrist_direction), math.sin(wrist_direction)), abs=1e-9)


def test_mobile_robot_drives_only_along_its_heading(paper_config):
    """A differential drive cannot move sideways or backwards: its servo aims along its heading,
    and it turns towards a target beside or behind it instead."""
    sim = make_sim(paper_config, load_scenario("open"))
    driver, robot = sim.drivers[0], sim.world.robots[0]
    heading = robot.body.angle
    here = robot.position
    ahead = (math.cos(heading), math.sin(heading))
    side = (-ahead[1], ahead[0])
    aim = driver.steering.aim((here[0] + 100.0 * side[0], here[1] + 100.0 * side[1]))
    assert aim == pytest.approx(here, abs=1e-9)
    # It turns towards the target instead, as far as its turning rate allows until the next aim.
    turned = robot.body.angle - heading
    p = paper_config.physics
    assert turned == pytest.approx(p.robot_turn_rate * STEER_EVERY * p.dt)
    robot.body.angle = heading
    target = (here[0] + 50.0 * ahead[0] + 20.0 * side[0], here[1] + 50.0 * ahead[1] + 20.0 * side[1])
    aim = driver.steering.aim(target)
    # Nearly ahead: it drives on along its (a little turned) heading, to where the target is abreast.
    now = robot.body.angle
    assert 0.0 < now - heading < math.atan2(20.0, 50.0)
    along = (target[0] - here[0]) * math.cos(now) + (target[1] - here[1]) * math.sin(now)
    assert aim == pytest.approx((here[0] + along * math.cos(now), here[1] + along * math.sin(now)), abs=1e-9)
    robot.body.angle = heading
    assert driver.steering.aim((here[0] - 50.0 * ahead[0], here[1] - 50.0 * ahead[1])) == pytest.approx(here, abs=1e-9)
    # Driving somewhere: never sideways, never above top speed. (pymunk moves a body by the
    # velocity of the frame before, so each frame's motion lies along the heading the robot had
    # when the frame began.)
    driver.send(push_at(math.pi / 2, 60.0))  # the top side, round the box
    top, sideways = 0.0, 0.0
    dt = paper_config.physics.dt
    for _ in range(120):
        heading, start = robot.body.angle, robot.position
        sim._steered_frames(1)
        dx, dy = robot.position[0] - start[0], robot.position[1] - start[1]
        top = max(top, math.hypot(dx, dy) / dt)
        sideways = max(sideways, abs(-math.sin(heading) * dx + math.cos(heading) * dy) / dt)
    assert top <= paper_config.physics.robot_max_speed * (1 + 1e-9)
    assert top > 50.0
    assert sideways < 0.02 * top  # (what the box lets through when the robot grazes it)


# -- pymunk read and written only as much as needed ------------------------------------------------


def _count_sets(joint, sets: list) -> None:
    """From now on, ``joint``'s field writes are appended to ``sets`` as (joint kind, field)."""
    kind = type(joint)

    class Counted(kind):
        def __setattr__(self, name, value):
            sets.append((kind.__name__, name))
            super().__setattr__(name, value)

    joint.__class__ = Counted


def test_the_servo_sets_a_joint_field_only_when_it_changes(paper_config):
    held = dataclasses.replace(paper_config, control=dataclasses.replace(paper_config.control, lateral_ratio=0.5))
    servo = make_sim(held, load_scenario("open")).drivers[0].servo
    sets = []
    _count_sets(servo.pivot, sets)
    _count_sets(servo.groove, sets)
    servo.push((1.0, 0.0), (100.0, 50.0), 20.0, (150.0, 50.0))
    assert sorted(sets) == sorted([("PivotJoint", "anchor_a"), ("PivotJoint", "max_force"), ("PivotJoint", "error_bias"),
                                   ("GrooveJoint", "groove_a"), ("GrooveJoint", "groove_b"), ("GrooveJoint", "max_force")])  # fmt: skip
    sets.clear()
    servo.push((1.0, 0.0), (100.0, 50.0), 20.0, (150.0, 50.0))  # the same push again: nothing to set
    assert sets == []
    servo.push((1.0, 0.0), (100.0, 52.0), 20.0, (150.0, 50.0))  # the push line moved, nothing else
    assert sorted(sets) == [("GrooveJoint", "groove_a"), ("GrooveJoint", "groove_b")]
    sets.clear()
    servo.hold((90.0, 40.0))
    assert sorted(sets) == sorted([("PivotJoint", "anchor_a"), ("PivotJoint", "max_force"), ("PivotJoint", "error_bias"), ("GrooveJoint", "max_force")])
    sets.clear()
    servo.hold((90.0, 40.0))
    servo.aim((90.0, 40.0))
    assert sets == []
    # What the servo keeps is what pymunk holds.
    pivot, groove = servo.pivot, servo.groove
    assert tuple(pivot.anchor_a) == (90.0, 40.0) and pivot.max_force == servo.max_force and groove.max_force == 0.0
    assert (tuple(groove.groove_a), tuple(groove.groove_b)) == ((100.0 - 1e5, 52.0), (100.0 + 1e5, 52.0))


def test_a_robot_is_read_once_a_frame_and_afresh_once_it_moved(paper_config):
    world = make_sim(paper_config, load_scenario("open")).world
    robot = world.robots[0]
    robot.body.velocity = (30.0, -10.0)
    robot.moved()
    position, velocity, box = robot.position, robot.velocity, world.box_state
    assert robot.position is position and robot.velocity is velocity and world.box_state is box  # kept within the frame
    assert velocity == (30.0, -10.0) and position == tuple(robot.body.position)
    world.step()
    assert robot.position == tuple(robot.body.position) and robot.position != position
    assert robot.velocity == tuple(robot.body.velocity) and world.box_state == world.box_pose() and world.box_state is not box
    world.put_robot(robot, (200.0, 150.0), 0.5)
    assert robot.position == (200.0, 150.0) and robot.velocity == (0.0, 0.0)


def test_a_hold_across_the_push_without_force_is_never_moved(paper_config):
    """paper.yaml holds nothing across the push (lateral_ratio 0): the groove's line is left
    where it is, two pymunk calls a robot and period saved."""
    assert paper_config.control.lateral_ratio == 0.0
    servo = make_sim(paper_config, load_scenario("open")).drivers[0].servo
    sets = []
    _count_sets(servo.groove, sets)
    for y in (50.0, 52.0):
        servo.push((1.0, 0.0), (100.0, y), 20.0, (150.0, y))
        servo.hold((90.0, 40.0))
    assert sets == [] and servo.groove.max_force == 0.0
