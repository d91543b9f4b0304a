"""The driver interface (robots/drivers.py): the seam a networked robot implements, free of the simulator."""

from __future__ import annotations

import subprocess
import sys

from pushlab.robots.drivers import HoldCommand, Phase, RobotDriver, RobotFeedback


def test_the_interface_loads_no_simulator():
    loaded = "import sys, pushlab.robots.drivers; print(sorted(m for m in sys.modules if m.startswith(('pymunk', 'pushlab.robots.world', 'pushlab.robots.sim_driver'))))"
    out = subprocess.run([sys.executable, "-c", loaded], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


class EchoDriver(RobotDriver):
    """A driver that is no simulator: it stands where it is told to hold."""

    def __init__(self, name: str, kind: str):
        self.name, self.kind = name, kind
        self.position = (0.0, 0.0)

    def send(self, command) -> None:
        self.position = command.position

    def feedback(self) -> RobotFeedback:
        return RobotFeedback(self.name, self.position, (0.0, 0.0), (0.0, 0.0), Phase.HOLD, False)


def test_a_driver_of_its_own_needs_only_send_and_feedback():
    mobile, arm = EchoDriver("r1", "mobile"), EchoDriver("r2", "arm")
    mobile.send(HoldCommand((3.0, 4.0)))
    assert mobile.feedback().position == (3.0, 4.0) and mobile.feedback().phase == "hold"
    assert (mobile.can_sweep, arm.can_sweep) == (True, False)
