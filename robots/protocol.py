"""The robot protocol, ``pushlab-robot/1``: the messages between a coordinator and one robot.

docs/robot-protocol.md defines the wire; this module is its one implementation, shared by the
robot's side (robots/robot_server.py) and the coordinator's (robots/network_driver.py). A
message is one JSON object on one line of UTF-8, at most ``MAX_LINE`` bytes with its newline.
Every message has ``op``, ``seq`` (the sender's, increasing) and ``t`` (the sender's monotonic
clock, seconds); a reply carries ``re``, the ``seq`` it answers. Lengths are scenario units,
forces the scenario's force units, times seconds.

``parse`` checks a line's frame (size, UTF-8, JSON, an object, a known op, seq and t);
``command_of`` checks an ``act``'s fields and turns them into the driver command they name.
Both raise ``ProtocolError`` with a code and a reason the other side is told.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from enum import StrEnum

from .drivers import Command, HoldCommand, Phase, PushCommand, RobotFeedback, SweepCommand

PROTO = "pushlab-robot/1"
MAX_LINE = 64 * 1024  # bytes of one message, its newline included
MAX_BLOCKS = 64  # removable blocks one sweep may name


class Op(StrEnum):
    # coordinator -> robot
    HELLO = "hello"
    ACT = "act"
    STOP = "stop"
    ESTOP = "estop"
    CLEAR = "clear"
    BYE = "bye"
    # robot -> coordinator
    WELCOME = "welcome"
    BUSY = "busy"
    ERROR = "error"
    DONE = "done"
    STATE = "state"
    # both ways
    PING = "ping"
    PONG = "pong"


class Role(StrEnum):
    CONTROL = "control"  # one at a time: sends acts
    OBSERVE = "observe"  # any number: telemetry only


class Primitive(StrEnum):
    PUSH = "push"  # drive to a contact point on the box, then push with a force
    APPROACH = "approach"  # drive to a contact point on the box and stand there, pushing nothing
    HOLD = "hold"  # stay at a point (or where the robot is)
    SWEEP = "sweep"  # push removable blocks out of the box's corridor to the goal, then come back


class Code(StrEnum):
    """Why a message was refused (``error.code``, ``done.reason`` starts with the same words)."""

    FRAME = "frame"  # not one JSON object of at most MAX_LINE bytes of UTF-8
    FIELD = "field"  # a field missing, of the wrong type, not finite or out of range
    VERSION = "version"  # another protocol
    ORDER = "order"  # a message out of turn (an act before hello, from an observer, a seq not increasing)
    STALE = "stale"  # an act whose t + max_s has passed
    ESTOP = "estop"  # an act while the e-stop is latched


class ProtocolError(Exception):
    def __init__(self, code: Code, reason: str, re: int | None = None):
        super().__init__(f"{code}: {reason}")
        self.code = code
        self.reason = reason
        self.re = re  # the seq of the message refused, when it had one


@dataclass(frozen=True)
class Caps:
    """What a robot can do, as its ``welcome`` states; commands beyond it are clamped."""

    force_max: float  # the push force it can exert
    speed_max: float  # units per second
    workspace: tuple[float, float, float, float]  # x_min, y_min, x_max, y_max: where it may be sent
    can_sweep: bool

    def to_wire(self) -> dict:
        return {"force_max": self.force_max, "speed_max": self.speed_max, "workspace": list(self.workspace), "can_sweep": self.can_sweep}

    @classmethod
    def from_wire(cls, data: object) -> Caps:
        data = _object(data, "caps")
        workspace = _numbers(data.get("workspace"), "caps.workspace", 4)
        if workspace[0] >= workspace[2] or workspace[1] >= workspace[3]:
            raise ProtocolError(Code.FIELD, "caps.workspace: must be x_min, y_min, x_max, y_max with min < max")
        return cls(
            _number(data.get("force_max"), "caps.force_max", low=0.0), _number(data.get("speed_max"), "caps.speed_max", low=0.0),
            workspace, _bool(data.get("can_sweep"), "caps.can_sweep"),
        )  # fmt: skip


def encode(message: dict) -> bytes:
    """One message as its line; ValueError for a message no peer could read (NaN, too long)."""
    line = json.dumps(message, separators=(",", ":"), allow_nan=False).encode() + b"\n"
    if len(line) > MAX_LINE:
        raise ValueError(f"a {message.get('op')} message of {len(line):,} bytes is over the {MAX_LINE:,} a line may have")
    return line


def parse(line: bytes) -> dict:
    """A received line (its newline may be there) as a message whose op, seq and t are checked."""
    if len(line) > MAX_LINE:
        raise ProtocolError(Code.FRAME, f"a line of {len(line):,} bytes is over the {MAX_LINE:,} a message may have")
    try:
        message = json.loads(line.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as error:
        raise ProtocolError(Code.FRAME, f"not a JSON object of UTF-8: {_short(error)}") from None
    if not isinstance(message, dict):
        raise ProtocolError(Code.FRAME, f"a message is a JSON object, got {type(message).__name__}")
    seq = message.get("seq")
    if not _is_int(seq) or seq < 0:
        raise ProtocolError(Code.FIELD, f"seq: must be an integer >= 0, got {_show(seq)}")
    try:
        message["op"] = Op(message.get("op"))
    except ValueError:
        raise ProtocolError(Code.FIELD, f"op: unknown {_show(message.get('op'))}", re=seq) from None
    _number(message.get("t"), "t", re=seq)
    if "re" in message and (not _is_int(message["re"]) or message["re"] < 0):
        raise ProtocolError(Code.FIELD, f"re: must be an integer >= 0, got {_show(message['re'])}", re=seq)
    return message


def act_params(command: Command) -> tuple[Primitive, dict]:
    """A driver command as an ``act``'s primitive and params."""
    if isinstance(command, PushCommand):
        primitive = Primitive.PUSH if command.force > 0 else Primitive.APPROACH
        params = {"contact": list(command.contact), "normal": list(command.normal), "direction": list(command.direction)}
        if primitive == Primitive.PUSH:
            params["force"] = command.force
        return primitive, params
    if isinstance(command, SweepCommand):
        back = None if command.return_to is None else list(command.return_to)
        return Primitive.SWEEP, {"block_ids": list(command.block_ids), "goal": list(command.goal), "return_to": back}
    return Primitive.HOLD, {"position": None if command.position is None else list(command.position)}


def command_of(primitive: object, params: object, re: int | None = None) -> Command:
    """The command an ``act`` names, its fields checked (ProtocolError: which field, and why)."""
    try:
        primitive = Primitive(primitive)
    except ValueError:
        raise ProtocolError(Code.FIELD, f"primitive: must be one of {', '.join(Primitive)}, got {_show(primitive)}", re) from None
    params = _object(params, "params", re)
    if primitive in (Primitive.PUSH, Primitive.APPROACH):
        contact = _numbers(params.get("contact"), "params.contact", 2, re)
        normal = _unit(params.get("normal"), "params.normal", re)
        direction = _unit(params.get("direction"), "params.direction", re)
        force = _number(params.get("force"), "params.force", low=0.0, re=re) if primitive == Primitive.PUSH else 0.0
        return PushCommand(contact, normal, direction, force)
    if primitive == Primitive.SWEEP:
        ids = params.get("block_ids")
        if not isinstance(ids, list) or not 0 < len(ids) <= MAX_BLOCKS or not all(_is_int(i) and i >= 0 for i in ids):
            raise ProtocolError(Code.FIELD, f"params.block_ids: must be 1 to {MAX_BLOCKS} integers >= 0", re)
        back = params.get("return_to")
        return SweepCommand(tuple(ids), _numbers(params.get("goal"), "params.goal", 2, re), None if back is None else _numbers(back, "params.return_to", 2, re))
    position = params.get("position")
    return HoldCommand(None if position is None else _numbers(position, "params.position", 2, re))


def feedback_to_wire(feedback: RobotFeedback) -> dict:
    return {
        "position": list(feedback.position), "force_on_box": list(feedback.force_on_box),
        "mean_force_on_box": list(feedback.mean_force_on_box), "phase": str(feedback.phase), "sweep_done": feedback.sweep_done,
    }  # fmt: skip


def feedback_from_wire(name: str, data: object, re: int | None = None) -> RobotFeedback:
    data = _object(data, "feedback", re)
    try:
        phase = Phase(data.get("phase"))
    except ValueError:
        raise ProtocolError(Code.FIELD, f"feedback.phase: must be one of {', '.join(Phase)}, got {_show(data.get('phase'))}", re) from None
    return RobotFeedback(
        name, _numbers(data.get("position"), "feedback.position", 2, re), _numbers(data.get("force_on_box"), "feedback.force_on_box", 2, re),
        _numbers(data.get("mean_force_on_box"), "feedback.mean_force_on_box", 2, re), phase, _bool(data.get("sweep_done"), "feedback.sweep_done", re),
    )  # fmt: skip


# -- field checks -----------------------------------------------------------------------------


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _number(value: object, field: str, *, low: float | None = None, high: float | None = None, re: int | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProtocolError(Code.FIELD, f"{field}: must be a finite number, got {_show(value)}", re)
    if (low is not None and value < low) or (high is not None and value > high):
        raise ProtocolError(Code.FIELD, f"{field}: must be in [{low}, {high}], got {value}", re)
    return float(value)


def _numbers(value: object, field: str, n: int, re: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise ProtocolError(Code.FIELD, f"{field}: must be a list of {n} numbers, got {_show(value)}", re)
    return tuple(_number(v, field, re=re) for v in value)


def _unit(value: object, field: str, re: int | None) -> tuple[float, float]:
    x, y = _numbers(value, field, 2, re)
    length = math.hypot(x, y)
    if abs(length - 1.0) > 1e-3:
        raise ProtocolError(Code.FIELD, f"{field}: must be a unit vector, got length {length:.4g}", re)
    return x / length, y / length


def _bool(value: object, field: str, re: int | None = None) -> bool:
    if not isinstance(value, bool):
        raise ProtocolError(Code.FIELD, f"{field}: must be true or false, got {_show(value)}", re)
    return value


def _object(value: object, field: str, re: int | None = None) -> dict:
    if not isinstance(value, dict):
        raise ProtocolError(Code.FIELD, f"{field}: must be an object, got {_show(value)}", re)
    return value


def _show(value: object) -> str:
    return _short(json.dumps(value) if isinstance(value, str | int | float | bool | None) else type(value).__name__)


def _short(text: object, limit: int = 80) -> str:
    text = str(text)
    return text if len(text) <= limit else text[: limit - 3] + "..."
