"""The simulated world (robots/world.py, docs/simulation.md): live obstacle changes, random blocks, floor friction.

Everything runs in the real pymunk world; the tests look at it through its public readings
(``obstacles()``, ``view()``, ``box_pose()``) and through pymunk queries on its space.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pymunk
import pytest
from simtools import (
    ALL_SHAPES,
    SHIPPED,
    circle_rectangle_gap,
    distance_to_box,
    make_sim,
    scenario_data,
    side_push,
    square_corners,
    with_physics,
    write_scenario,
)

from pushlab.core.schema import ConfigError
from pushlab.core.world import Shape
from pushlab.robots.agents import MessageKind
from pushlab.robots.drivers import HoldCommand, Phase
from pushlab.robots.lab import Lab, round_seed
from pushlab.robots.scenario import ROBOT_RADIUS, load_scenario
from pushlab.robots.world import Refused, SimWorld

HH = 40.0  # half the box's short side
LEFT_PUSHERS = (side_push((-60, -2 / 3 * HH), (1, 0), 60.0), side_push((-60, 2 / 3 * HH), (1, 0), 60.0))


def new_world(config, name="paper-8b", seed=0) -> SimWorld:
    return SimWorld(load_scenario(name), config.physics, np.random.default_rng(seed))


def snapshot(world: SimWorld):
    """Everything a live change could alter: obstacles, bodies, their poses, the space's contents."""
    space = world.space
    return (
        world.obstacles(),
        world.view(),
        world.box_pose(),
        tuple(r.position for r in world.robots),
        len(space.bodies),
        len(space.shapes),
        len(space.constraints),
        tuple(sorted((round(b.position.x, 9), round(b.position.y, 9)) for b in space.bodies)),
    )


def hit(world: SimWorld, point):
    """The shape of the world at a point, or None."""
    info = world.space.point_query_nearest(point, 0.0, ALL_SHAPES)
    return None if info is None or info.distance > 0 else info.shape


# -- adding, removing, moving ------------------------------------------------------------------


def test_added_post_appears_in_obstacles_view_and_physics(paper_config):
    world = new_world(paper_config)
    before = world.obstacles()
    assert hit(world, (600, 200)) is None
    oid = world.add_obstacle("fixed", "circle", 600, 200, 20)
    assert oid not in [o.id for o in before]
    added = [o for o in world.obstacles() if o.id == oid]
    assert len(added) == 1
    o = added[0]
    assert (o.kind, o.shape, o.x, o.y, o.size) == ("fixed", "circle", 600.0, 200.0, 20.0)
    assert world.obstacles()[: len(before)] == before
    assert o in world.view().obstacles
    shape = hit(world, (600, 200))
    assert shape is not None and shape.body.body_type == pymunk.Body.STATIC
    assert hit(world, (600 + 19.5, 200)) is shape and hit(world, (600 + 20.5, 200)) is None


def test_added_block_is_a_dynamic_body_of_block_mass(paper_config):
    world = new_world(paper_config)
    oid = world.add_obstacle("removable", "square", 650, 120, 24)
    o = next(o for o in world.obstacles() if o.id == oid)
    assert (o.kind, o.shape, o.size) == ("removable", "square", 24.0)
    shape = hit(world, (650, 120))
    assert shape is not None and shape.body.body_type == pymunk.Body.DYNAMIC
    assert shape.body.mass == pytest.approx(paper_config.physics.block_mass)
    assert hit(world, (650 + 11.5, 120 + 11.5)) is shape  # a square, not a disc
    assert o in world.view().obstacles


def test_removed_obstacle_is_gone_from_everything(paper_config):
    world = new_world(paper_config)
    start = snapshot(world)
    oid = world.add_obstacle("fixed", "square", 600, 200, 30)
    world.remove_obstacle(oid)
    assert oid not in [o.id for o in world.obstacles()]
    assert hit(world, (600, 200)) is None
    assert snapshot(world) == start
    # a scenario obstacle can be removed too
    world.remove_obstacle(3)
    assert 3 not in [o.id for o in world.obstacles()] and hit(world, (592, 433)) is None
    assert all(o.id != 3 for o in world.view().obstacles)


def test_moved_obstacle_is_at_its_new_place_only(paper_config):
    world = new_world(paper_config)
    world.move_obstacle(0, 600, 200)
    o = next(o for o in world.obstacles() if o.id == 0)
    assert (o.x, o.y) == (600.0, 200.0)
    assert hit(world, (600, 200)) is not None and hit(world, (268, 339)) is None
    world.move_obstacle(3, 620, 120)  # the removable block
    b = next(o for o in world.obstacles() if o.id == 3)
    assert (b.x, b.y) == (620.0, 120.0)
    body = hit(world, (620, 120)).body
    assert tuple(body.velocity) == (0.0, 0.0)
    for _ in range(30):
        world.step()
    b = next(o for o in world.obstacles() if o.id == 3)
    assert (b.x, b.y) == pytest.approx((620.0, 120.0), abs=1e-9)  # friction: it stays put


def test_ids_are_not_reused(paper_config):
    world = new_world(paper_config)
    a = world.add_obstacle("fixed", "circle", 600, 200, 20)
    world.remove_obstacle(a)
    b = world.add_obstacle("fixed", "circle", 600, 200, 20)
    assert b != a


def _push_box_right(config, setup, periods):
    """Two robots push the open scenario's box towards +x; returns the world after ``periods``."""
    sim = make_sim(config, load_scenario("open"))
    setup(sim.world)
    for driver, command in zip(sim.drivers, LEFT_PUSHERS):
        driver.send(command)
    for _ in range(periods):
        sim.run_period(config.rounds.approach_max_frames, config.rounds.sweep_max_frames)
    return sim.world


def test_dropped_post_stops_the_pushed_box(paper_config):
    free = _push_box_right(paper_config, lambda w: None, 40)
    assert free.box_pose()[0] > 210  # without the post the box travels well past x = 210
    blocked = _push_box_right(paper_config, lambda w: w.add_obstacle("fixed", "circle", 265, 120, 20), 40)
    x, y, _ = blocked.box_pose()
    # right side of the box (x + 60 when unrotated) never passes the post's left edge at 245
    assert x < 245 - 60 + 5
    assert x > 175  # it did get pushed up to the post
    post = next(o for o in blocked.obstacles() if o.kind == "fixed")
    assert (post.x, post.y) == (265, 120)
    pose = blocked.box_pose()
    assert circle_rectangle_gap((post.x, post.y), post.size, pose, blocked.box_size) > -1.0


def test_dropped_block_is_pushed_along_by_the_box(paper_config):
    world = _push_box_right(paper_config, lambda w: w.add_obstacle("removable", "square", 240, 120, 20), 40)
    block = next(o for o in world.obstacles() if o.kind == "removable")
    assert block.x > 250  # it moved with the box
    assert world.box_pose()[0] > 190


# -- refusals ------------------------------------------------------------------------------------

REFUSED_ADDS = [
    ("outside", ("fixed", "circle", -50, 200, 20), "outside"),
    ("partly outside", ("fixed", "circle", 5, 200, 20), "outside"),
    ("beyond the top", ("removable", "square", 500, 695, 20), "outside"),
    ("on the box", ("fixed", "circle", 200, 120, 20), "box"),
    ("touching into the box", ("removable", "square", 150, 166, 20), "box"),
    ("on robot r1", ("fixed", "circle", 150, 45, 8), "r1"),
    ("on robot r2", ("removable", "square", 80, 130, 10), "r2"),
    ("on obstacle 0", ("fixed", "circle", 268, 339, 10), "obstacle 0"),
    ("on the block", ("fixed", "square", 600, 440, 20), "obstacle 3"),
    ("nan x", ("fixed", "circle", float("nan"), 200, 20), "x"),
    ("inf y", ("fixed", "circle", 600, float("inf"), 20), "y"),
    ("-inf size", ("fixed", "circle", 600, 200, float("-inf")), "size"),
    ("nan size", ("fixed", "circle", 600, 200, float("nan")), "size"),
    ("bool x", ("fixed", "circle", True, 200, 20), "x"),
    ("bool size", ("fixed", "circle", 600, 200, True), "size"),
    ("string x", ("fixed", "circle", "600", 200, 20), "x"),
    ("None size", ("fixed", "circle", 600, 200, None), "size"),
    ("list y", ("fixed", "circle", 600, [200], 20), "y"),
    ("size 0", ("fixed", "circle", 600, 200, 0), "size"),
    ("negative size", ("fixed", "circle", 600, 200, -5), "size"),
    ("tiny size", ("fixed", "square", 600, 200, 1e-300), "size"),
    ("size above max_obstacle_size", ("fixed", "circle", 600, 200, 151), "size"),
    ("absurd size", ("removable", "square", 600, 200, 1e300), "size"),
    ("huge integer x", ("fixed", "circle", 10**400, 200, 20), "x"),
    ("huge integer size", ("fixed", "circle", 600, 200, 10**400), "size"),
    ("unknown kind", ("lava", "circle", 600, 200, 20), "kind"),
    ("no kind", (None, "circle", 600, 200, 20), "kind"),
    ("unknown shape", ("fixed", "triangle", 600, 200, 20), "shape"),
    ("unhashable shape", ("fixed", ["circle"], 600, 200, 20), "shape"),
]


def _check_refused(world, call, reason_word):
    before = snapshot(world)
    with pytest.raises(Refused) as info:
        call()
    reason = str(info.value)
    assert reason and "\n" not in reason
    assert reason_word.lower() in reason.lower(), reason
    assert snapshot(world) == before
    return reason


def _still_works(config, world, ops):
    """The world steps on, nothing moves while nobody pushes, and the next valid add gets the id a
    fresh world gives after the same valid operations."""
    pose = world.box_pose()
    for _ in range(30):
        world.step()
    assert world.box_pose() == pytest.approx(pose, abs=1e-9)
    fresh = new_world(config)
    for op in ops:
        op(fresh)
    assert world.add_obstacle("fixed", "circle", 820, 120, 15) == fresh.add_obstacle("fixed", "circle", 820, 120, 15)


@pytest.mark.parametrize("label, args, reason_word", REFUSED_ADDS, ids=[r[0] for r in REFUSED_ADDS])
def test_invalid_add_is_refused_and_changes_nothing(paper_config, label, args, reason_word):
    world = new_world(paper_config)
    _check_refused(world, lambda: world.add_obstacle(*args), reason_word)
    _still_works(paper_config, world, [])


REFUSED_IDS = [("unknown id", 99), ("negative id", -1), ("string id", "1"), ("float id", 1.0), ("bool id", True), ("None id", None), ("huge id", 2**80)]


@pytest.mark.parametrize("label, oid", REFUSED_IDS, ids=[r[0] for r in REFUSED_IDS])
def test_remove_with_a_bad_id_is_refused(paper_config, label, oid):
    world = new_world(paper_config)
    _check_refused(world, lambda: world.remove_obstacle(oid), "id")
    _still_works(paper_config, world, [])


@pytest.mark.parametrize("label, oid", REFUSED_IDS, ids=[r[0] for r in REFUSED_IDS])
def test_move_with_a_bad_id_is_refused(paper_config, label, oid):
    world = new_world(paper_config)
    _check_refused(world, lambda: world.move_obstacle(oid, 600, 200), "id")
    _still_works(paper_config, world, [])


REFUSED_MOVES = [
    ("onto the box", 0, (150, 120), "box"),
    ("onto robot r1", 0, (150, 40), "r1"),
    ("onto another obstacle", 0, (400, 165), "obstacle 1"),
    ("block onto a post", 3, (705, 450), "obstacle 4"),
    ("out of the arena", 0, (960, 300), "outside"),
    ("partly out", 5, (930, 250), "outside"),
    ("nan", 0, (float("nan"), 300), "x"),
    ("inf", 3, (600, float("inf")), "y"),
    ("bool", 0, (True, 300), "x"),
    ("string", 0, ("600", 300), "x"),
    ("huge integer", 0, (10**400, 300), "x"),
]


@pytest.mark.parametrize("label, oid, where, reason_word", REFUSED_MOVES, ids=[r[0] for r in REFUSED_MOVES])
def test_invalid_move_is_refused_and_the_obstacle_stays(paper_config, label, oid, where, reason_word):
    world = new_world(paper_config)
    _check_refused(world, lambda: world.move_obstacle(oid, *where), reason_word)
    _still_works(paper_config, world, [])


def test_obstacle_cap_refuses_and_changes_nothing(paper_config):
    config = with_physics(paper_config, max_obstacles=9)  # paper-8b has 8
    world = new_world(config)
    first = world.add_obstacle("fixed", "circle", 600, 200, 20)
    assert len(world.obstacles()) == 9
    reason = _check_refused(world, lambda: world.add_obstacle("fixed", "circle", 820, 120, 15), "too many")
    assert "9" in reason
    assert world.appear_random_block(20) is None
    assert len(world.obstacles()) == 9
    # removing one makes room again
    world.remove_obstacle(first)
    world.add_obstacle("fixed", "circle", 820, 120, 15)
    assert len(world.obstacles()) == 9


def test_refusals_in_a_row_leave_a_working_world(paper_config):
    world = new_world(paper_config)
    start = snapshot(world)
    for label, args, _ in REFUSED_ADDS:
        if label.startswith("huge"):
            continue  # tested on their own above
        try:
            world.add_obstacle(*args)
        except Refused:
            pass
        except Exception as err:  # noqa: BLE001 - report which request broke the API
            pytest.fail(f"{label}: {type(err).__name__}: {err}")
    assert snapshot(world) == start


# -- the world at rest ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_no_robot_starts_on_the_box(paper_config, name):
    world = new_world(paper_config, name)
    for robot in world.robots:
        assert distance_to_box(world, robot.position) >= ROBOT_RADIUS, (robot.name, robot.position)


@pytest.mark.parametrize("name", SHIPPED)
def test_idle_world_stays_at_rest(paper_config, name):
    """Nobody is told to push: the box must not move (every driver holds where it starts)."""
    sim = make_sim(paper_config, load_scenario(name))
    start = sim.world.box_pose()
    for driver in sim.drivers:
        driver.send(HoldCommand(driver.robot.position))
    sim.run_period(0, 1)
    for _ in range(7):
        sim.run_period(0, 1)
    assert sim.world.box_pose() == pytest.approx(start, abs=1e-6)


# -- random appearance of removable blocks ------------------------------------------------------------


def _dynamic(rate: float, name="paper-8b"):
    sc = load_scenario(name)
    return dataclasses.replace(sc, dynamic=dataclasses.replace(sc.dynamic, removable_rate_per_1000_steps=rate))


def _drops(config, scenario, seed, calls):
    sim = make_sim(config, scenario, seed)
    ids = [sim.maybe_drop_block() for _ in range(calls)]
    return sim, ids


def test_blocks_appear_at_free_spots_at_a_high_rate(paper_config):
    scenario = _dynamic(1000)  # one per step
    sim, ids = _drops(paper_config, scenario, 5, 12)
    world = sim.world
    assert None not in ids and len(set(ids)) == 12
    existing = [o for o in world.obstacles() if o.id not in ids]
    new = [o for o in world.obstacles() if o.id in ids]
    assert len(new) == 12
    size = scenario.dynamic.size
    for i, b in enumerate(new):
        assert (b.kind, b.shape, b.size) == ("removable", "square", size)
        corners = square_corners(b.x, b.y, b.size)
        assert (corners >= 0).all() and (corners[:, 0] <= world.width).all() and (corners[:, 1] <= world.height).all()
        # free: off the box, the robots and every other obstacle
        assert min(distance_to_box(world, c) for c in corners) > 0 and distance_to_box(world, (b.x, b.y)) > 0.5 * b.size
        for r in world.robots:
            assert circle_rectangle_gap(r.position, ROBOT_RADIUS, (b.x, b.y, 0.0), (b.size, b.size)) > 0
        for o in existing + new[:i]:
            if o.shape == Shape.CIRCLE:
                assert circle_rectangle_gap((o.x, o.y), o.size, (b.x, b.y, 0.0), (b.size, b.size)) > 0
            else:  # both squares unrotated: separated along x or along y
                reach = 0.5 * (b.size + o.size)
                assert abs(b.x - o.x) >= reach or abs(b.y - o.y) >= reach
        assert hit(world, (b.x, b.y)) is not None  # the physics sees it
    assert [o for o in world.view().obstacles if o.id in ids] == new


def test_block_appearance_is_deterministic_for_a_seed(paper_config):
    scenario = _dynamic(400)
    a, ids_a = _drops(paper_config, scenario, 11, 60)
    b, ids_b = _drops(paper_config, scenario, 11, 60)
    c, ids_c = _drops(paper_config, scenario, 12, 60)
    assert ids_a == ids_b
    assert a.world.obstacles() == b.world.obstacles()
    assert a.world.obstacles() != c.world.obstacles()
    dropped = sum(i is not None for i in ids_a)
    assert 10 <= dropped <= 40  # about 0.4 per step


def test_no_blocks_at_rate_zero_and_never_above_the_cap(paper_config):
    _, ids = _drops(paper_config, _dynamic(0), 1, 200)
    assert ids == [None] * 200
    sim, ids = _drops(paper_config, _dynamic(1000), 1, 60)
    assert len(sim.world.obstacles()) <= paper_config.physics.max_obstacles


# -- floor friction -------------------------------------------------------------------------------------


def _box_speed(world):
    return world.box.velocity.length


@pytest.mark.parametrize("force, moves", [(30, False), (60, False), (79, False), (81, True), (120, True)])
def test_coulomb_threshold_of_the_box(paper_config, force, moves):
    """A constant force on the box: below box_friction_force (80) it does not move at all."""
    world = new_world(paper_config, "open")
    for _ in range(120):
        world.box.force = (float(force), 0.0)
        world.step()
    moved = world.box_pose()[0] - 150.0
    if moves:
        assert moved > 0.1
    else:
        assert moved == pytest.approx(0.0, abs=1e-9) and _box_speed(world) == pytest.approx(0.0, abs=1e-9)


def test_one_robot_at_f_high_does_not_slide_the_box(paper_config):
    sim = make_sim(paper_config, load_scenario("open"))
    sim.drivers[1].send(side_push((-60, 0), (1, 0), 60.0))  # r2 starts on the left of the box
    rounds = paper_config.rounds
    for _ in range(8):
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames)
    assert sim.drivers[1].phase == Phase.PUSH
    mid = sim.world.box_pose()
    for _ in range(8):  # two more seconds of pushing
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames)
    end = sim.world.box_pose()
    assert math.dist(mid[:2], end[:2]) < 0.25
    assert math.dist(end[:2], (150, 120)) < 3.0  # at most the nudge of the first contact


def test_two_robots_at_f_high_slide_the_box_at_the_friction_limited_speed(paper_config):
    sim = make_sim(paper_config, load_scenario("open"))
    for driver, command in zip(sim.drivers, LEFT_PUSHERS):
        driver.send(command)
    rounds = paper_config.rounds
    for _ in range(8):
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames)
    x0 = sim.world.box_pose()[0]
    for _ in range(8):
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames)
    speed = (sim.world.box_pose()[0] - x0) / (8 * paper_config.physics.frames_per_step * paper_config.physics.dt)
    # The quasi-static floor: (2 * 60 - 80) / box_drag (the force loop makes up for the robots'
    # own drag). Without Coulomb friction it would be three times as fast.
    p = paper_config.physics
    expected = (2 * 60 - p.box_friction_force) / p.box_drag
    assert speed == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize("what", ["box", "block"])
def test_friction_stops_a_sliding_body_completely(paper_config, what):
    world = new_world(paper_config, "open")
    if what == "box":
        body = world.box
        body.velocity, body.angular_velocity = (100.0, 0.0), 2.0
    else:
        world.add_obstacle("removable", "square", 500, 400, 20)
        body = hit(world, (500, 400)).body
        body.velocity = (0.0, 80.0)
    dt = paper_config.physics.dt
    stopped_at = None
    for frame in range(int(3.0 / dt)):
        world.step()
        if body.velocity.length == 0.0 and body.angular_velocity == 0.0:
            stopped_at = frame
            break
    # viscous damping alone would still leave 100 * 0.08**3 = 0.05 units/s after 3 s
    assert stopped_at is not None
    at = tuple(body.position)
    for _ in range(60):
        world.step()
    assert tuple(body.position) == pytest.approx(at, abs=1e-12)


# -- live changes while a round runs ----------------------------------------------------------------------


def test_operator_drop_shows_in_the_next_world_state(tiny_config):
    lab = Lab(tiny_config, load_scenario("open"), round_seed(0, 0), log_messages=True)
    lab.step()
    x, y, _ = lab.plant.world.box_pose()
    code_before = lab.maker.encoder.encode(lab.plant.world.view()).code
    oid = lab.plant.world.add_obstacle("fixed", "circle", x, y + 40 + 30, 15)  # just above the box
    lab.step()
    states = [m for m in lab.bus.log if m.kind == MessageKind.WORLD_STATE]
    assert any(o.id == oid for o in states[-1].payload.obstacles)
    assert "1 obstacles" in states[-1].summary
    obs = lab.learning.decision.observation
    assert obs.code != code_before and obs.nearest_obstacle is not None


def test_blocks_appear_while_a_round_runs(tiny_config):
    scenario = _dynamic(1000, "open")
    lab = Lab(tiny_config, scenario, round_seed(0, 0), log_messages=True)
    for _ in range(5):
        lab.step()
    blocks = [o for o in lab.plant.world.obstacles() if o.kind == "removable"]
    assert len(blocks) == 5
    last_state = [m for m in lab.bus.log if m.kind == MessageKind.WORLD_STATE][-1].payload
    assert len([o for o in last_state.obstacles if o.kind == "removable"]) == 4  # seen before the 5th drop


# -- the rail --------------------------------------------------------------------------------------


def test_a_block_dropped_between_the_rail_and_the_wall_is_refused(paper_config):
    world = make_sim(paper_config, load_scenario("open")).world
    before = world.obstacles()
    gap = paper_config.physics.rail_gap
    with pytest.raises(Refused, match="inside the rail"):
        world.add_obstacle("removable", "square", 500.0, world.height - gap + 2.0, 10.0)
    assert world.obstacles() == before
    # A post may stand there: posts do not slide.
    world.add_obstacle("fixed", "circle", 500.0, world.height - gap + 2.0, 5.0)
    # Just inside the rail, a block is fine.
    world.add_obstacle("removable", "square", 600.0, world.height - gap - 6.0, 10.0)


def test_a_scenario_box_across_the_rail_is_a_config_error(paper_config, tmp_path):
    data = scenario_data("open")
    data["box"]["y"] = 45.0  # bottom side at 5, inside the 12-unit rail gap
    data["robots"][0]["y"] = 100.0
    data["robots"][0]["x"] = 300.0
    scenario = load_scenario(str(write_scenario(tmp_path, data)))
    with pytest.raises(ConfigError, match=r"box: must keep physics.rail_gap \(12\) off the walls"):
        make_sim(paper_config, scenario)


# -- the goal stays reachable -------------------------------------------------------------------------


def _goal_reach(world: SimWorld) -> float:
    """How far from the goal the box may have to stand: its circumradius plus the tolerance."""
    return math.hypot(*world.box_size) / 2 + world.scenario.goal.tolerance


@pytest.mark.parametrize("kind, shape", [("fixed", "circle"), ("removable", "square")])
def test_a_drop_on_the_goal_is_refused_and_one_beside_it_is_not(paper_config, kind, shape):
    world = new_world(paper_config)
    gx, gy = world.goal
    reach = _goal_reach(world)
    for x, y in ((gx, gy), (gx - reach, gy), (gx + 0.7 * reach, gy - 0.7 * reach)):  # on it, touching its edge
        reason = _check_refused(world, lambda x=x, y=y: world.add_obstacle(kind, shape, x, y, 10), "block the goal")
        assert reason == "it would block the goal"
    world.add_obstacle(kind, shape, gx - reach - 12, gy, 10)  # just clear of it (a square's corner reaches 7.1 out)


def test_a_move_onto_the_goal_is_refused_and_the_obstacle_stays(paper_config):
    world = new_world(paper_config)
    reason = _check_refused(world, lambda: world.move_obstacle(3, *world.goal), "block the goal")
    assert reason == "it would block the goal"
    _still_works(paper_config, world, [])


def test_random_blocks_and_posts_keep_the_goal_clear(paper_config):
    scenario = _dynamic(1000, "random")
    for seed in range(8):
        sim, ids = _drops(paper_config, scenario, seed, 40)
        world = sim.world
        assert sum(i is not None for i in ids) >= 10  # enough of them to tell
        reach = _goal_reach(world)
        for o in world.obstacles():
            if o.shape == Shape.CIRCLE:
                assert math.dist((o.x, o.y), world.goal) > reach + o.size, o
            else:
                assert circle_rectangle_gap(world.goal, reach, (o.x, o.y, o.angle), (o.size, o.size)) > 0, o


def test_the_first_frame_after_bring_to_rest_moves_the_bodies_by_what_it_solved(paper_config):
    """pymunk moves bodies before it solves: from rest, a frame would move nothing. The first
    frame after ``bring_to_rest`` moves the box by the velocity it solved; later frames are
    pymunk's own."""
    dt, p = paper_config.physics.dt, paper_config.physics
    world = new_world(paper_config, "open")
    box, robot = world.box, world.robots[0]
    speed = (200.0 - p.box_friction_force) / p.box_drag  # 60 units/s under 200
    world.bring_to_rest()
    robot.body.velocity = (10.0, 0.0)  # a robot already moving keeps what pymunk gives it
    robot.moved()
    x0, r0 = box.position.x, robot.body.position.x
    box.force = (200.0, 0.0)
    world.step()
    assert box.velocity.x == pytest.approx(speed) and box.position.x - x0 == pytest.approx(speed * dt)
    assert robot.body.position.x - r0 == pytest.approx(robot.body.velocity.x * dt)
    world.step()  # no force: pymunk moves the box by the last frame's velocity, then it stops
    assert box.position.x - x0 == pytest.approx(2 * speed * dt) and box.velocity.x == pytest.approx(0.0, abs=1e-9)
    box.force = (200.0, 0.0)
    world.step()  # not after bring_to_rest: the frame moves nothing, as pymunk does
    assert box.position.x - x0 == pytest.approx(2 * speed * dt) and box.velocity.x == pytest.approx(speed)
