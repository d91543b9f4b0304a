"""Typed, validated construction of frozen dataclasses from plain YAML data.

Config sections are frozen dataclasses declared next to the code that uses them.
Each field may carry bounds or choices through ``bounded(...)``; ``build`` turns a
mapping into the dataclass and reports the first problem as a ``ConfigError`` whose
message names the dotted path and quotes the bad value, e.g.
``learning.epsilon: must be in (0, 1), got 1.7``.

Overrides (``--set KEY=VALUE`` on the command line) are written into the YAML data before
``build``, so that they are validated exactly as if the file held them.

Input files are read by ``read_text`` (regular files of at most MAX_FILE_BYTES, through
``core.files``) and parsed by a ``yaml.SafeLoader`` that gives up after MAX_NODES nodes.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Mapping, Sequence
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import yaml

from .errors import InputError
from .files import FileError, read_limited

T = TypeVar("T")
MAX_FILE_BYTES = 1 << 20  # config, scenario and vision-profile files
MAX_NODES = 10_000  # keys, values and list entries of one file; the shipped files have under 200
MAX_INT_CHARS = 1000  # the longest integer literal (see _Loader.construct_yaml_int)


class ConfigError(InputError):
    """A problem in user-supplied configuration data, with the dotted path it is at."""

    def __init__(self, path: str, message: str, source: str = ""):
        self.path = path
        self.message = message
        self.source = source = source if source.isprintable() else repr(source)
        located = f"{path}: {message}" if path else message
        super().__init__(f"{source}: {located}" if source else located)

    def under(self, prefix: str) -> ConfigError:
        """The same error, located below ``prefix``."""
        return ConfigError(join_path(prefix, self.path), self.message, self.source)

    def in_file(self, source: str) -> ConfigError:
        """The same error, naming the file it is in."""
        return ConfigError(self.path, self.message, source)


def join_path(prefix: str, name: str) -> str:
    if not prefix:
        return name
    if not name:
        return prefix
    return f"{prefix}{name}" if name.startswith("[") else f"{prefix}.{name}"


def bounded(
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
    min_len: int | None = None,
    doc: str = "",
    default: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field with validation metadata (numbers: bounds; strings: choices).

    An ``Enum`` field needs no choices: its members' values are the choices, and it is built
    as the member (``to_plain`` writes the value back).

    For tuple fields the bounds apply to every element and ``min_len`` to the length. A
    field with a ``default`` may be left out; ``X | None`` fields default to None (absent).
    """
    return dataclasses.field(
        default=default,
        metadata={"gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices, "min_len": min_len, "doc": doc},
    )


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _key_name(key: Any) -> str:
    """A mapping key as it appears in a path: quoted when it would not read as a plain name."""
    return key if isinstance(key, str) and key.isprintable() and key else _short(repr(key))


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return _short(repr(value))
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    if value is None:
        return "nothing (null)"
    return _short(repr(value))


def _check_bounds(path: str, value: float, meta: Mapping[str, Any], shown: Any = None) -> None:
    """Raise unless ``value`` is within the field's bounds; the error quotes ``shown`` (default: value)."""
    gt, ge, lt, le = meta.get("gt"), meta.get("ge"), meta.get("lt"), meta.get("le")
    lower_ok = (gt is None or value > gt) and (ge is None or value >= ge)
    upper_ok = (lt is None or value < lt) and (le is None or value <= le)
    if lower_ok and upper_ok:
        return
    low = f"({gt:g}" if gt is not None else f"[{ge:g}" if ge is not None else None
    high = f"{lt:g})" if lt is not None else f"{le:g}]" if le is not None else None
    if low and high:
        rule = f"must be in {low}, {high}"
    elif low:
        rule = f"must be > {gt:g}" if gt is not None else f"must be >= {ge:g}"
    else:
        rule = f"must be < {lt:g}" if lt is not None else f"must be <= {le:g}"
    raise ConfigError(path, f"{rule}, got {_describe(value if shown is None else shown)}")


def _scalar(path: str, kind: type, value: Any, meta: Mapping[str, Any]) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(path, f"must be true or false, got {_describe(value)}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, f"must be an integer, got {_describe(value)}")
        _check_bounds(path, value, meta)
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(path, f"must be a number, got {_describe(value)}")
        try:
            number = float(value)
        except OverflowError:
            raise ConfigError(path, f"must be a finite number, got {_describe(value)}") from None
        if not math.isfinite(number):
            raise ConfigError(path, f"must be a finite number, got {number!r}")
        _check_bounds(path, number, meta, shown=value)
        return number
    if isinstance(kind, type) and issubclass(kind, Enum):
        if not isinstance(value, str):
            raise ConfigError(path, f"must be a string, got {_describe(value)}")
        choices = [member.value for member in kind]
        if value not in choices:
            raise ConfigError(path, f"must be one of {', '.join(choices)}, got {_describe(value)}")
        return kind(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(path, f"must be a string, got {_describe(value)}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(path, f"must be one of {', '.join(choices)}, got {_describe(value)}")
        return value
    raise TypeError(f"unsupported config field type {kind!r} at {path}")


def _value(path: str, hint: Any, value: Any, meta: Mapping[str, Any]) -> Any:
    if dataclasses.is_dataclass(hint):
        return build(hint, value, path)
    origin = typing.get_origin(hint)
    if origin is tuple:
        (item, _ellipsis) = typing.get_args(hint)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(path, f"must be a list, got {_describe(value)}")
        min_len = meta.get("min_len")
        if min_len is not None and len(value) < min_len:
            raise ConfigError(path, f"must have at least {min_len} entries, got {len(value)}")
        return tuple(_value(f"{path}[{i}]", item, v, meta) for i, v in enumerate(value))
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(inner) == 2 and str in inner:  # e.g. int | str: a number in its bounds, or one of the choices
            return _scalar(path, str if isinstance(value, str) else next(a for a in inner if a is not str), value, meta)
        (only,) = inner
        return _value(path, only, value, meta)
    return _scalar(path, hint, value, meta)


def build(cls: type[T], data: Any, path: str = "") -> T:
    """Build the frozen dataclass ``cls`` from a mapping, validating every field.

    Fields without a default are required, unknown keys are refused. After the fields, the
    dataclass's optional ``validate()`` method checks relations between fields; it
    raises ``ConfigError`` with a path relative to the section.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(path, f"must be a mapping, got {_describe(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            known = ", ".join(fields)
            raise ConfigError(join_path(path, _key_name(key)), f"unknown key (known keys here: {known})")
    values = {}
    for name, field in fields.items():
        where = join_path(path, name)
        if name not in data:
            if field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
                raise ConfigError(where, "missing required key")
            continue
        values[name] = _value(where, hints[name], data[name], field.metadata)
    obj = cls(**values)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        try:
            validate()
        except ConfigError as err:
            raise err.under(path) from None
    return obj


def to_plain(obj: Any) -> Any:
    """A dataclass tree as plain dicts, lists and scalars (the YAML shape, which ``build``
    reads back: a field that is None is left out, as a file leaves it out for its default; an
    ``Enum`` member is its value)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if getattr(obj, f.name) is not None}
    if isinstance(obj, tuple):
        return [to_plain(v) for v in obj]
    if isinstance(obj, Enum):
        return obj.value
    return obj


def read_text(path: str | Path, what: str) -> str:
    """The UTF-8 text of a small input file (``core.files.read_limited``: a regular file of at
    most MAX_FILE_BYTES); every problem is a one-line ``ConfigError``."""
    source = str(path)
    try:
        raw = read_limited(path, MAX_FILE_BYTES, what)
    except FileError as err:
        raise ConfigError("", err.reason, source) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("", "not UTF-8 text", source) from None


class _TooManyNodes(Exception):
    """Raised by ``_Loader`` at the (MAX_NODES + 1)-th node."""


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that gives up after MAX_NODES nodes, so that a file of tens of
    thousands of keys is refused in a fraction of a second instead of read for seconds (the
    pure-Python parser is slow), and reports a value that cannot be read as a YAML error at
    its line rather than as Python's exception."""

    def __init__(self, stream):
        super().__init__(stream)
        self._nodes = 0

    def compose_node(self, parent, index):
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise _TooManyNodes
        return super().compose_node(parent, index)

    def construct_object(self, node, deep=False):
        # Explicit tags and dates reach Python's constructors: !!float "x", 2001-02-30.
        try:
            return super().construct_object(node, deep)
        except (ValueError, TypeError, KeyError, AttributeError, OverflowError) as err:
            kind = node.tag.rpartition(":")[2]
            raise yaml.constructor.ConstructorError(None, None, f"cannot be read as {kind} ({_short(str(err))})", node.start_mark) from None

    def construct_yaml_int(self, node):
        """Integers of at most MAX_INT_CHARS characters: longer ones take long to read or to
        print, and Python refuses to read decimals of more than 4300 digits."""
        if len(node.value) > MAX_INT_CHARS:
            raise yaml.constructor.ConstructorError(None, None, f"an integer of more than {MAX_INT_CHARS} characters", node.start_mark)
        return super().construct_yaml_int(node)


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
# YAML 1.1 (PyYAML's) reads 1e-3 and 1e9 as strings: its floats need a dot and a signed
# exponent. YAML 1.2, and everyone writing a learning rate, reads them as numbers.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"), list("-+.0123456789")
)


def load_yaml(text: str, source: str, what: str) -> Any:
    """``yaml.safe_load(text)``, within MAX_NODES nodes; a problem is a one-line ``ConfigError``
    naming ``source``."""
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError("", f"not valid YAML{where}: {problem}", source) from None
    except RecursionError:
        raise ConfigError("", f"not a {what}: nested too deeply", source) from None
    except _TooManyNodes:
        raise ConfigError("", f"not a {what}: more than {MAX_NODES} keys, values and list entries", source) from None


def _check_key(cls: type, names: list[str], source: str) -> None:
    """Raise unless ``names`` lead through the sections of ``cls`` to one of its fields.

    Checked against the dataclasses, not the file's data: a field the file leaves to its
    default can be set, a misspelt one is refused rather than left for ``build`` to call
    an unknown key of the file.
    """
    for depth, name in enumerate(names):
        fields = [f.name for f in dataclasses.fields(cls)]
        if name not in fields:
            where = f"keys in {'.'.join(names[:depth])}" if depth else "sections"
            raise ConfigError("", f"no such key (known {where}: {', '.join(fields)})", source)
        cls = typing.get_type_hints(cls)[name]
        if depth < len(names) - 1 and not dataclasses.is_dataclass(cls):
            raise ConfigError("", f"no such key ({'.'.join(names[: depth + 1])} is a value, not a section)", source)


def _parse_override(cls: type, text: str) -> tuple[list[str], Any]:
    """One ``KEY=VALUE`` override of a ``cls`` config: the field names of the dotted KEY,
    and VALUE read with ``yaml.safe_load`` (``0.5`` a number, ``[1, 2]`` a list)."""
    source = f"--set {text}"
    key, equals, value = text.partition("=")
    if not equals:
        raise ConfigError("", "expected KEY=VALUE", source)
    names = key.split(".")
    _check_key(cls, names, source)
    return names, load_yaml(value, source, "value")


def _with_value(data: dict, names: list[str], value: Any, source: str) -> dict:
    """``data`` with ``value`` at ``names``; the mappings on the way are copied, because YAML
    aliases can share one mapping between two sections."""
    head, *rest = names
    if not rest:
        return {**data, head: value}
    section = data.get(head, {})
    if not isinstance(section, dict):
        raise ConfigError(head, f"must be a mapping, got {_describe(section)}", source)
    try:
        return {**data, head: _with_value(section, rest, value, source)}
    except ConfigError as err:
        raise err.under(head) from None


def _blamed(path: str, source: str, overrides: Sequence[str]) -> str:
    """Whom an error at ``path`` of the overridden data is reported against: the last override
    that set ``path`` or a section holding it, else the file with all the overrides."""
    for text in reversed(overrides):
        key = text.partition("=")[0]
        if path == key or path.startswith((f"{key}.", f"{key}[")):
            return f"--set {text}"
    if not overrides:
        return source
    return f"{source} with {' '.join(f'--set {text}' for text in overrides)}".lstrip()


def build_from_yaml(cls: type[T], text: str, source: str, what: str, overrides: Sequence[str] = ()) -> T:
    """``build(cls, ...)`` from YAML text read with ``yaml.safe_load``, with the ``KEY=VALUE``
    ``overrides`` applied in order; errors name ``source`` or the override at fault."""
    data = load_yaml(text, source, what)
    if data is None:
        raise ConfigError("", "the file is empty", source)
    if not isinstance(data, dict):
        raise ConfigError("", f"the top level must be a mapping, got {type(data).__name__}", source)
    for override in overrides:
        data = _with_value(data, *_parse_override(cls, override), source)
    try:
        return build(cls, data)
    except ConfigError as err:
        raise err.in_file(_blamed(err.path, source, overrides)) from None
