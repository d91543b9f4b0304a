"""A sweep's progress and the push that takes a block out of the corridor (robots/sweep.py)."""

import math

import pytest

from pushlab.core.world import Obstacle
from pushlab.robots.sweep import SweepProgress, plan_block_push


def test_progress_goes_behind_each_block_then_pushes_it_then_back():
    sweep = SweepProgress((4, 7))
    seen = [(sweep.on_blocks, sweep.current())]
    for step in (sweep.behind_block, sweep.slipped_off, sweep.behind_block, sweep.next_block, sweep.next_block):
        step()
        seen.append((sweep.on_blocks, sweep.current()))
    assert seen == [(True, (0, 0)), (True, (0, 1)), (True, (0, 0)), (True, (0, 1)), (True, (1, 0)), (False, (2, 0))]
    assert not sweep.done  # the way back is still to go: the driver says when it is there


def test_a_block_is_pushed_away_from_the_corridor_line_until_clear_of_the_box():
    goal, box = (100.0, 0.0), (0.0, 0.0, 0.3)  # corridor along +x; the box's angle plays no part
    above = plan_block_push(goal, Obstacle(0, "removable", "square", 50.0, 10.0, 10.0), box, 20.0, 5.0)
    assert above.direction == pytest.approx((0.0, 1.0))
    assert above.half == pytest.approx(5 * math.sqrt(2))  # a square's circumradius
    assert above.remaining == pytest.approx(20.0 + 5 * math.sqrt(2) + 5.0 - 10.0)
    below = plan_block_push(goal, Obstacle(1, "removable", "circle", 50.0, -10.0, 8.0), box, 20.0, 5.0)
    assert below.direction == pytest.approx((0.0, -1.0)) and below.half == 8.0
    assert below.remaining == pytest.approx(23.0)
    clear = plan_block_push(goal, Obstacle(2, "removable", "circle", 50.0, 40.0, 8.0), box, 20.0, 5.0)
    assert clear.remaining < 0  # already out of the way
