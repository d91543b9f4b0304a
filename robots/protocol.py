"""The robot protocol, ``pushlab-robot/1``: the messages between a coordinator and one robot.

docs/robot-protocol.md defines the wire; this module is its one implementation, shared by the
robot's side (robots/robot_server.py) and the coordinator's (robots/network_driver.py). A
message is one JSON object on one line of UTF-8, at most ``MAX_LINE`` bytes with its newline.
Every message has ``op``, ``seq`` (the sender's, increasing) and ``t`` (the sender's monotonic
clock, seconds); a reply carries ``re``, the ``seq`` it answers. Lengths are scenario units,
forces the scenario's force units, times seconds.

``parse`` checks a line's frame (size, UTF-8, JSON, an object, a known op, seq and t);
``command_of`` checks an ``act``'s fields and turns them into the driver command they name;
``hello_of``, ``act_of``, ``welcome_of``, ``done_of`` and ``state_of`` read the other messages'
fields into plain data. All raise ``ProtocolError`` with a code and a reason the other side is
told. ``Caps.clamp`` is the robot's side of the Safety section: a command brought within caps.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from enum import StrEnum

from .drivers import Command, HoldCommand, Phase, PushCommand, RobotFeedback, SweepCommand
from .scenario import CAN_SWEEP

PROTO = "pushlab-robot/1"
MAX_LINE = 64 * 1024  # bytes of one message, its newline included
MAX_BLOCKS = 64  # removable blocks one sweep may name
MAX_NAME = 64  # characters of a client's or robot's name
MAX_ACT_S = 3600.0  # the longest an act may be given to run
UNIT_ROUNDING = 1e-9  # how far from 1 the length of a unit vector computed in floating point may be
MAX_FAULTS = 16  # fault strings one state may carry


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
    SILENT = "silent"  # a connection that sent nothing for too long: the robot closes it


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

    def clamp(self, command: Command) -> Command:
        """The command within caps: a push force at most ``force_max``, world points (hold
        position, sweep goal and return point) moved to the nearest point of ``workspace``."""
        if isinstance(command, PushCommand):
            return command if command.force <= self.force_max else PushCommand(command.contact, command.normal, command.direction, self.force_max)
        if isinstance(command, SweepCommand):
            back = None if command.return_to is None else self._inside(command.return_to)
            return SweepCommand(command.block_ids, self._inside(command.goal), back)
        return command if command.position is None else HoldCommand(self._inside(command.position))

    def _inside(self, point: tuple[float, float]) -> tuple[float, float]:
        x_min, y_min, x_max, y_max = self.workspace
        return min(max(point[0], x_min), x_max), min(max(point[1], y_min), y_max)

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


@dataclass(frozen=True)
class Hello:
    """A client's ``hello``: who it is and what it may do."""

    client: str
    role: Role


@dataclass(frozen=True)
class Welcome:
    """A robot's ``welcome``: who it is, what it can do and how it keeps time."""

    robot: str
    kind: str  # "mobile" or "arm"
    caps: Caps
    watchdog_s: float
    period_s: float
    state_hz: float
    session: str  # changes each time the robot server starts


@dataclass(frozen=True)
class Act:
    """An ``act``: the command it names and how long it may run."""

    command: Command
    max_s: float


@dataclass(frozen=True)
class Done:
    """A robot's ``done``: how the act it answers ended."""

    re: int
    ok: bool
    reason: str
    executed: Command  # after clamping; for a refused act, the hold it did
    feedback: RobotFeedback


@dataclass(frozen=True)
class Telemetry:
    """A robot's ``state``."""

    seq_exec: int | None  # the act in force
    phase: Phase
    force_on_box: tuple[float, float]
    position: tuple[float, float]
    faults: tuple[str, ...]
    clamped: int
    estop: bool
    trips: int


def hello_of(message: dict) -> Hello:
    """A parsed ``hello``'s fields (ProtocolError VERSION for another protocol)."""
    re = message["seq"]
    if message.get("proto") != PROTO:
        raise ProtocolError(Code.VERSION, f"this robot speaks {PROTO}, the client {_show(message.get('proto'))}", re)
    try:
        role = Role(message.get("role"))
    except ValueError:
        raise ProtocolError(Code.FIELD, f"role: must be one of {', '.join(Role)}, got {_show(message.get('role'))}", re) from None
    return Hello(_name(message.get("client"), "client", re), role)


def act_of(message: dict) -> Act:
    """A parsed ``act``'s command and ``max_s``, every field checked."""
    re = message["seq"]
    max_s = _number(message.get("max_s"), "max_s", low=0.0, high=MAX_ACT_S, re=re)
    if max_s <= 0.0:
        raise ProtocolError(Code.FIELD, f"max_s: must be > 0, got {max_s}", re)
    return Act(command_of(message.get("primitive"), message.get("params"), re), max_s)


def welcome_of(message: dict) -> Welcome:
    """A parsed ``welcome``'s fields."""
    re = message["seq"]
    if message.get("proto") != PROTO:
        raise ProtocolError(Code.VERSION, f"the robot speaks {_show(message.get('proto'))}, this client {PROTO}", re)
    kind = message.get("kind")
    if kind not in CAN_SWEEP:
        raise ProtocolError(Code.FIELD, f"kind: must be one of {', '.join(CAN_SWEEP)}, got {_show(kind)}", re)
    session = message.get("session")
    if not isinstance(session, str) or not 0 < len(session) <= MAX_NAME:
        raise ProtocolError(Code.FIELD, f"session: must be a string of 1 to {MAX_NAME} characters, got {_show(session)}", re)
    return Welcome(
        _name(message.get("robot"), "robot", re), kind, Caps.from_wire(message.get("caps")),
        _positive(message.get("watchdog_s"), "watchdog_s", re), _positive(message.get("period_s"), "period_s", re),
        _positive(message.get("state_hz"), "state_hz", re), session,
    )  # fmt: skip


def done_of(name: str, message: dict) -> Done:
    """A parsed ``done``'s fields, for the robot called ``name``."""
    re = message.get("re")
    if not _is_int(re):
        raise ProtocolError(Code.FIELD, "re: a done answers an act: it must carry re", message["seq"])
    ok = _bool(message.get("ok"), "ok", re)
    reason = message.get("reason")
    if not isinstance(reason, str) or len(reason) > MAX_LINE:
        raise ProtocolError(Code.FIELD, f"reason: must be a string, got {_show(reason)}", re)
    executed = _object(message.get("executed"), "executed", re)
    command = command_of(executed.get("primitive"), executed.get("params"), re)
    return Done(re, ok, reason, command, feedback_from_wire(name, message.get("feedback"), re))


def state_of(message: dict) -> Telemetry:
    """A parsed ``state``'s fields."""
    re = message["seq"]
    seq_exec = message.get("seq_exec")
    if seq_exec is not None and (not _is_int(seq_exec) or seq_exec < 0):
        raise ProtocolError(Code.FIELD, f"seq_exec: must be null or an integer >= 0, got {_show(seq_exec)}", re)
    try:
        phase = Phase(message.get("phase"))
    except ValueError:
        raise ProtocolError(Code.FIELD, f"phase: must be one of {', '.join(Phase)}, got {_show(message.get('phase'))}", re) from None
    faults = message.get("faults")
    if not isinstance(faults, list) or len(faults) > MAX_FAULTS or not all(isinstance(f, str) and len(f) <= MAX_NAME for f in faults):
        raise ProtocolError(Code.FIELD, f"faults: must be a list of at most {MAX_FAULTS} short strings", re)
    return Telemetry(
        seq_exec, phase, _numbers(message.get("force_on_box"), "force_on_box", 2, re), _numbers(message.get("position"), "position", 2, re),
        tuple(faults), _count(message.get("clamped"), "clamped", re), _bool(message.get("estop"), "estop", re), _count(message.get("trips"), "trips", re),
    )  # fmt: skip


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
    if abs(length - 1.0) <= UNIT_ROUNDING:
        return x, y  # a unit vector up to rounding is executed as sent: the robot does what the simulator would, to the bit
    return x / length, y / length


def _positive(value: object, field: str, re: int | None) -> float:
    number = _number(value, field, low=0.0, re=re)
    if number <= 0.0:
        raise ProtocolError(Code.FIELD, f"{field}: must be > 0, got {number}", re)
    return number


def _count(value: object, field: str, re: int | None) -> int:
    if not _is_int(value) or value < 0:
        raise ProtocolError(Code.FIELD, f"{field}: must be an integer >= 0, got {_show(value)}", re)
    return value


def _name(value: object, field: str, re: int | None) -> str:
    if not isinstance(value, str) or not 0 < len(value) <= MAX_NAME or not value.isprintable():
        raise ProtocolError(Code.FIELD, f"{field}: must be a printable string of 1 to {MAX_NAME} characters, got {_show(value)}", re)
    return value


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
