"""The wire's messages (robots/protocol.py): what an act's fields become on the robot's side."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pushlab.robots.drivers import PushCommand
from pushlab.robots.protocol import ProtocolError, act_of, act_params, encode, parse


def act_message(command: PushCommand) -> dict:
    primitive, params = act_params(command)
    return parse(encode({"op": "act", "seq": 1, "t": 0.0, "primitive": str(primitive), "params": params, "max_s": 1.0}))


def test_a_push_computed_in_floating_point_arrives_as_it_was_sent_to_the_bit():
    angles = np.random.default_rng(0).uniform(-math.pi, math.pi, 2000)
    rounded = 0
    for angle in angles:
        direction = (math.cos(angle), math.sin(angle))
        normal = (math.cos(angle + 0.3), math.sin(angle + 0.3))
        rounded += math.hypot(*direction) != 1.0
        sent = PushCommand((-20.0, 3.5), normal, direction, 41.25)
        assert act_of(act_message(sent)).command == sent
    assert rounded >= 10  # unit only up to rounding: those the robot once renormalised, a bit off the simulator


def test_a_direction_a_little_off_unit_is_normalised_and_one_far_off_refused():
    command = act_of(act_message(PushCommand((-20.0, 0.0), (1.0, 0.0), (0.0, 1.0005), 10.0))).command
    assert command.direction == (0.0, 1.0)
    with pytest.raises(ProtocolError, match=r"params.direction: must be a unit vector, got length 1.01"):
        act_of(act_message(PushCommand((-20.0, 0.0), (1.0, 0.0), (0.0, 1.01), 10.0)))
