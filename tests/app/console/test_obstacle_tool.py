"""What a click on the floor asks for: hit-testing obstacles, and the drop / remove / move flows."""

from __future__ import annotations

import math

import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console.obstacle_tool import DROP, HIT_MARGIN, MOVE, ObstacleTool, obstacle_at
from pushlab.core.world import FIXED, REMOVABLE, Obstacle, Shape

POST = Obstacle(0, FIXED, Shape.CIRCLE, 100.0, 100.0, 20.0)  # radius 20
BLOCK = Obstacle(1, REMOVABLE, Shape.SQUARE, 300.0, 200.0, 40.0, math.radians(45))  # side 40, turned 45 deg
FLOOR = (POST, BLOCK)


def test_circle_hit_up_to_the_margin():
    assert obstacle_at(FLOOR, 100, 100) is POST
    assert obstacle_at(FLOOR, 100 + 20 + HIT_MARGIN - 0.01, 100) is POST
    assert obstacle_at(FLOOR, 100, 100 - 20 - HIT_MARGIN + 0.01) is POST
    assert obstacle_at(FLOOR, 100 + 20 + HIT_MARGIN + 0.01, 100) is None
    d = (20 + HIT_MARGIN + 0.5) / math.sqrt(2)  # along the diagonal, just outside
    assert obstacle_at(FLOOR, 100 + d, 100 + d) is None


def test_rotated_square_is_hit_in_its_own_frame():
    half = 20.0
    # A 45-degree square reaches half * sqrt(2) along the world axes (its corners)...
    corner = half * math.sqrt(2)
    assert obstacle_at(FLOOR, 300 + corner - 0.5, 200) is BLOCK
    assert obstacle_at(FLOOR, 300 + corner + HIT_MARGIN * math.sqrt(2) + 0.5, 200) is None
    # ...but only half + margin along its own axes, which are the world's diagonals.
    for t, hit in ((half + HIT_MARGIN - 0.1, BLOCK), (half + HIT_MARGIN + 0.1, None)):
        assert obstacle_at(FLOOR, 300 + t / math.sqrt(2), 200 + t / math.sqrt(2)) is hit
        assert obstacle_at(FLOOR, 300 - t / math.sqrt(2), 200 + t / math.sqrt(2)) is hit
    # Unrotated, the same point near a world-axis corner of the bounding box misses / hits the other way.
    straight = Obstacle(2, REMOVABLE, Shape.SQUARE, 300.0, 200.0, 40.0, 0.0)
    assert obstacle_at((straight,), 300 + half + 1, 200 + half + 1) is straight
    assert obstacle_at((BLOCK,), 300 + half + 1, 200 + half + 1) is None


def test_nothing_hit_on_an_empty_floor_or_far_away():
    assert obstacle_at((), 100, 100) is None
    assert obstacle_at(FLOOR, 600, 600) is None


def test_first_obstacle_wins_where_two_overlap():
    a = Obstacle(5, FIXED, Shape.CIRCLE, 0, 0, 10)
    b = Obstacle(6, FIXED, Shape.CIRCLE, 5, 0, 10)
    assert obstacle_at((a, b), 4, 0).id == 5
    assert obstacle_at((b, a), 4, 0).id == 6


def test_drop_on_free_floor_adds_a_removable_block_of_the_tool_size():
    tool = ObstacleTool(size=33.0)
    command, note = tool.click(7, FLOOR, 500, 400)
    assert command == cmd.AddObstacle(7, REMOVABLE, 500.0, 400.0, 33.0) and note is None


def test_fixed_toggle_or_shift_drops_a_fixed_post():
    assert ObstacleTool(fixed=True).click(1, FLOOR, 500, 400)[0].kind == FIXED
    assert ObstacleTool().click(1, FLOOR, 500, 400, shift=True)[0].kind == FIXED
    assert ObstacleTool().click(1, FLOOR, 500, 400, shift=False)[0].kind == REMOVABLE


def test_click_on_an_obstacle_removes_it():
    command, note = ObstacleTool().click(3, FLOOR, 101, 99)
    assert command == cmd.RemoveObstacle(3, POST.id) and note is None
    assert ObstacleTool().click(3, FLOOR, 300, 200, shift=True)[0] == cmd.RemoveObstacle(3, BLOCK.id)


def test_move_picks_then_places():
    tool = ObstacleTool(mode=MOVE)
    command, note = tool.click(4, FLOOR, 600, 600)
    assert command is None and "click an obstacle" in note and tool.picked is None
    command, note = tool.click(4, FLOOR, 300, 200)
    assert command is None and tool.picked == BLOCK.id and f"obstacle {BLOCK.id} picked" in note
    command, note = tool.click(4, FLOOR, 650, 120)
    assert command == cmd.MoveObstacle(4, BLOCK.id, 650.0, 120.0) and note is None
    assert tool.picked is None  # the next click picks again
    assert tool.click(4, FLOOR, 100, 100)[0] is None and tool.picked == POST.id


def test_move_to_a_spot_on_another_obstacle_is_still_a_move():
    """The world refuses an overlap when the runner applies it; the tool only asks."""
    tool = ObstacleTool(mode=MOVE)
    tool.click(1, FLOOR, 100, 100)
    assert tool.click(1, FLOOR, 300, 200)[0] == cmd.MoveObstacle(1, POST.id, 300.0, 200.0)


def test_modes():
    assert ObstacleTool().mode == DROP
    with pytest.raises(cmd.BadCommand):  # a drop outside the numbers a command takes
        ObstacleTool().click(1, FLOOR, math.nan, 10)
