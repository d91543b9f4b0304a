"""State encoding of the paper's section 4.1 (Fig. 3): goal bins, sector bits, detection range, removable-in-path."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pushlab.core.state import StateEncoder, _wall_outline, obstacle_outline, theta_bin
from pushlab.core.world import Box, Obstacle, WorldView

ARENA = (950.0, 700.0)


def view(*obstacles, box=None, goal=(800.0, 350.0)):
    box = box or Box(400.0, 350.0, 0.0, 120.0, 80.0)
    return WorldView(*ARENA, box, goal[0], goal[1], tuple(obstacles))


def post(x, y, radius=10.0, id=0):
    return Obstacle(id, "fixed", "circle", x, y, radius)


def block(x, y, size=20.0, id=0):
    return Obstacle(id, "removable", "square", x, y, size)


@pytest.fixture
def encoder(paper_config):
    return StateEncoder(paper_config.state)


def test_theta_bins_are_centred_on_zero():
    width = 360 / 8
    assert theta_bin(0.0, 8) == 0
    assert theta_bin(math.radians(width / 2 - 0.1), 8) == 0
    assert theta_bin(math.radians(width / 2 + 0.1), 8) == 1
    assert theta_bin(math.radians(-width / 2 - 0.1), 8) == 7
    assert theta_bin(math.radians(180), 8) == 4


def test_goal_direction_is_taken_in_the_box_frame(encoder):
    # Goal straight above the box; the box turned by +90 deg sees it along its own x axis.
    upright = encoder.encode(view(goal=(400.0, 650.0)))
    turned = encoder.encode(view(box=Box(400.0, 350.0, math.pi / 2, 120.0, 80.0), goal=(400.0, 650.0)))
    assert upright.goal_angle == pytest.approx(math.pi / 2)
    assert upright.theta_bin == 2
    assert turned.goal_angle == pytest.approx(0.0, abs=1e-12)
    assert turned.theta_bin == 0


def test_sector_of_an_obstacle_counts_counter_clockwise_from_box_x(encoder):
    # A small post 30 deg above the box's +x axis, just outside the outline: sector 1 (22.5-45 deg).
    r = 85.0
    obs = encoder.encode(view(post(400 + r * math.cos(math.radians(30)), 350 + r * math.sin(math.radians(30)), 3.0)))
    assert obs.code == 1 << 1
    assert encoder.cell(obs.index).sectors == tuple(1 if k == 1 else 0 for k in range(16))
    assert obs.index == obs.theta_bin * 2**16 + obs.code


def test_rotated_box_rotates_the_sectors(encoder):
    # Post on the world's +y side of a box turned by +90 deg: in the box frame it is at -90 deg.
    turned = Box(400.0, 350.0, math.pi / 2, 120.0, 80.0)
    obs = encoder.encode(view(post(400.0, 350.0 + 60.0 + 30.0, 5.0), box=turned))
    assert obs.code == (1 << 0) | (1 << 15)  # it straddles 0 deg
    obs = encoder.encode(view(post(400.0 + 40.0 + 30.0, 350.0, 5.0), box=turned))
    assert obs.code == (1 << 11) | (1 << 12)  # -90 deg = 270 deg, where sector 12 starts


def test_range_is_measured_from_the_outline(encoder):
    # Right side of the box is at x = 460; a post of radius 10 whose surface is 72 away is seen.
    assert encoder.encode(view(post(460 + 72 + 10 - 0.5, 350.0))).code != 0
    assert encoder.encode(view(post(460 + 72 + 10 + 0.5, 350.0))).code == 0


def test_center_reading_measures_from_the_box_centre(paper_config):
    encoder = StateEncoder(dataclasses.replace(paper_config.state, measured_from="center"))
    assert encoder.encode(view(post(400 + 72 + 10 - 0.5, 350.0))).code != 0
    assert encoder.encode(view(post(400 + 72 + 10 + 0.5, 350.0))).code == 0


def test_a_large_obstacle_lights_every_sector_it_reaches(encoder):
    # A wide post right of the box spans about +-40 deg as seen from the centre.
    obs = encoder.encode(view(post(400 + 60 + 50 + 5, 350.0, 50.0)))
    lit = [k for k in range(16) if obs.code >> k & 1]
    assert lit == [0, 1, 14, 15]


def test_walls_count_as_fixed_obstacles_unless_configured_off(paper_config, encoder):
    near_left_wall = Box(100.0, 350.0, 0.0, 120.0, 80.0)  # left side at x = 40
    obs = encoder.encode(view(box=near_left_wall))
    lit = [k for k in range(16) if obs.code >> k & 1]
    assert 7 in lit and 8 in lit and all(4 <= k <= 11 for k in lit)
    assert not obs.removable_in_path
    no_walls = StateEncoder(dataclasses.replace(paper_config.state, walls_are_obstacles=False))
    assert no_walls.encode(view(box=near_left_wall)).code == 0


def test_removable_in_path_only_towards_the_goal(encoder):
    ahead = encoder.encode(view(block(520.0, 350.0, id=7)))
    behind = encoder.encode(view(block(280.0, 350.0, id=7)))
    fixed_ahead = encoder.encode(view(post(520.0, 350.0)))
    assert ahead.removable_in_path and ahead.removable_ids == (7,)
    assert not behind.removable_in_path and behind.code != 0
    assert not fixed_ahead.removable_in_path and fixed_ahead.code != 0


def test_nearest_obstacle_is_the_closest_detected_point(encoder):
    obs = encoder.encode(view(post(520.0, 350.0, 10.0), post(400.0, 470.0, 10.0, id=1)))
    # Closest surface points: (510, 350) is 50 from the outline, (400, 460) is 60 from it.
    assert obs.nearest_obstacle == pytest.approx((110.0, 0.0), abs=0.5)
    assert encoder.encode(view()).nearest_obstacle is None


def test_open_floor_gives_code_zero(encoder):
    obs = encoder.encode(view())
    assert obs.code == 0 and obs.index == obs.theta_bin * 2**16


def evolving_worlds(seed, steps=150):
    """Views of one round in which removable blocks move every step and, now and then, an operator
    adds, moves or removes an obstacle. Half the worlds sit on a 10-unit grid with the box square to
    the walls, where several points are equally near the box and the nearest one is chosen by order."""
    rng = np.random.default_rng(seed)
    grid = seed % 2 == 0

    def place():
        if grid:
            return float(rng.integers(0, 96) * 10), float(rng.integers(0, 71) * 10), float(rng.integers(1, 5) * 10), 0.0
        return rng.uniform(0, 950), rng.uniform(0, 700), rng.uniform(5, 60), rng.uniform(-3, 3)

    def obstacle(i):
        return Obstacle(i, str(rng.choice(["fixed", "removable"])), str(rng.choice(["circle", "square"])), *place())

    obstacles = [obstacle(i) for i in range(int(rng.integers(0, 9)))]
    for step in range(steps):
        obstacles = [
            dataclasses.replace(o, x=o.x + float(rng.integers(-10, 11)), y=o.y + float(rng.integers(-10, 11)))
            if o.kind == "removable"
            else o
            for o in obstacles
        ]
        event = rng.random()
        if event < 0.08:
            obstacles.insert(int(rng.integers(len(obstacles) + 1)), obstacle(100 + step))
        elif event < 0.16 and obstacles:
            k = int(rng.integers(len(obstacles)))
            obstacles[k] = dataclasses.replace(obstacles[k], x=obstacles[k].x + 10.0)
        elif event < 0.2 and obstacles:
            obstacles.pop(int(rng.integers(len(obstacles))))
        if grid:
            x, y = float(rng.integers(10, 86) * 10), float(rng.integers(10, 61) * 10)
            box = Box(x, y, float(rng.choice([0.0, math.pi / 2])), 120.0, 80.0)
        else:
            box = Box(rng.uniform(60, 890), rng.uniform(60, 640), rng.uniform(-3, 3), 120.0, 80.0)
        yield WorldView(*ARENA, box, float(rng.uniform(0, 950)), float(rng.uniform(0, 700)), tuple(obstacles))


def brute_force(config, world):
    """The state encoding over every outline point of the world, with no cut and no cache: the sector code,
    the removable ids towards the goal, and the distance of the nearest point from the outline."""
    spacing = config.outline_spacing
    clouds = [obstacle_outline(o, spacing) for o in world.obstacles]
    owners = [np.full(len(c), o.id if o.kind == "removable" else -1) for c, o in zip(clouds, world.obstacles)]
    if config.walls_are_obstacles:
        clouds.append(_wall_outline(*ARENA, spacing))
        owners.append(np.full(len(clouds[-1]), -1))
    if not clouds:
        return 0, (), None
    box = world.box
    rel = np.concatenate(clouds) - (box.x, box.y)
    owner = np.concatenate(owners)
    c, s = math.cos(box.angle), math.sin(box.angle)
    lx, ly = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
    dist = np.hypot(np.maximum(np.abs(lx) - 60.0, 0.0), np.maximum(np.abs(ly) - 40.0, 0.0))
    seen = dist <= config.detection_range
    if not seen.any():
        return 0, (), None
    sectors = np.minimum((np.arctan2(ly[seen], lx[seen]) % (2 * math.pi) / (2 * math.pi / 16)).astype(int), 15)
    code = sum(1 << int(k) for k in np.unique(sectors))
    towards = rel[seen] @ np.array([world.goal_x - box.x, world.goal_y - box.y]) > 0
    ids = tuple(int(i) for i in np.unique(owner[seen][towards]) if i >= 0)
    return code, ids, float(dist[seen].min())


@pytest.mark.parametrize("walls", [True, False])
@pytest.mark.parametrize("seed", range(6))
def test_kept_and_cut_outlines_encode_as_every_point_would(paper_config, seed, walls):
    """The encoder keeps the walls' and fixed obstacles' points from step to step and looks only
    at those within reach; the state is what every point of the world gives."""
    config = dataclasses.replace(paper_config.state, walls_are_obstacles=walls)
    kept = StateEncoder(config)  # keeps the outline cloud from step to step
    for world in evolving_worlds(seed):
        obs = kept.encode(world)
        assert obs == StateEncoder(config).encode(world)
        code, ids, nearest = brute_force(config, world)
        assert (obs.code, obs.removable_ids) == (code, ids)
        if nearest is None:
            assert obs.nearest_obstacle is None
        else:
            # The nearest point reported is one of the nearest (several may be equally near).
            b = world.box
            x, y = obs.nearest_obstacle
            c, s = math.cos(b.angle), math.sin(b.angle)
            lx, ly = c * x + s * y, -s * x + c * y
            assert math.hypot(max(abs(lx) - 60.0, 0.0), max(abs(ly) - 40.0, 0.0)) == pytest.approx(nearest, abs=1e-9)


def test_a_fixed_post_added_moved_or_removed_is_seen_at_once(paper_config, encoder):
    # The same encoder throughout; a block behind the box in every view.
    behind = block(280.0, 350.0, id=0)
    alone = encoder.encode(view(behind)).code
    post_ahead = StateEncoder(paper_config.state).encode(view(post(520.0, 350.0, id=1))).code
    assert alone != 0 and post_ahead & ~alone != 0
    assert encoder.encode(view(behind, post(800.0, 100.0, id=1))).code == alone  # added, out of range
    assert encoder.encode(view(behind, post(520.0, 350.0, id=1))).code == alone | post_ahead  # moved in
    assert encoder.encode(view(behind)).code == alone  # removed


def test_a_state_index_decodes_into_its_goal_bin_and_sector_bits(encoder):
    r = 85.0
    at = [math.radians(a) for a in (30.0, 120.0)]  # sectors 1 and 5
    obs = encoder.encode(view(*(post(400 + r * math.cos(a), 350 + r * math.sin(a), 3.0, id=k) for k, a in enumerate(at)), goal=(400.0, 650.0)))
    cell = encoder.cell(obs.index)
    assert (cell.theta_bin, cell.occupied) == (obs.theta_bin, 2) and sum(bit << k for k, bit in enumerate(cell.sectors)) == obs.code
    assert cell.theta_bin == 2 and [k for k, bit in enumerate(cell.sectors) if bit] == [1, 5]
    last = encoder.cell(encoder.config.n_states - 1)
    assert (last.theta_bin, last.sectors) == (encoder.config.n_theta - 1, (1,) * 16)
