"""JSON in an archive is refused when nested too deep, counted without recursion and without
counting what lies inside strings (escaped quotes included)."""

from __future__ import annotations

import json
import time

import pytest

from pushlab.core.npz import OutOfBounds, parse_json


@pytest.mark.parametrize(
    "value",
    [
        {"a": "[[[[[[[[[[[["},
        {"path": "C:\\runs\\", "deep": [[[1]]]},
        {"quote": 'say "[[[[[["', "b": ["\\\"[[[[[["]},
        [[[[1]]]],
    ],
    ids=["brackets-in-a-string", "a-string-ending-in-a-backslash", "escaped-quotes", "four-deep"],
)
def test_what_nests_within_the_bound_parses_as_json_does(value):
    text = json.dumps(value).encode()
    assert parse_json(text, max_depth=4) == json.loads(text)


def test_the_depth_counts_lists_and_mappings_outside_strings():
    assert parse_json(b'{"a": [{"b": [1]}]}', max_depth=4) == {"a": [{"b": [1]}]}
    with pytest.raises(OutOfBounds, match="its JSON nests deeper than 3 levels"):
        parse_json(b'{"a": [{"b": [1]}]}', max_depth=3)


def test_100000_deep_is_refused_at_once():
    started = time.process_time()
    with pytest.raises(OutOfBounds):
        parse_json(b"[" * 100_000 + b"]" * 100_000, max_depth=64)
    with pytest.raises(OutOfBounds):  # after a string that ends
        parse_json(b'[1, "x"' + b"[" * 100_000, max_depth=64)
    with pytest.raises(json.JSONDecodeError):  # inside one whose quote is escaped: it never ends, and json.loads says so
        parse_json(b'["\\"' + b"[" * 100_000, max_depth=64)
    assert time.process_time() - started < 1
