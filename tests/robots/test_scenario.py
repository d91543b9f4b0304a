"""Scenario files (robots/scenario.py, docs/scenarios.md): the shipped files, random posts, one-line errors."""

from __future__ import annotations

import dataclasses
import math
import re
import time

import numpy as np
import pytest
import yaml
from simtools import SHIPPED, circle_rectangle_gap, scenario_data, write_scenario

from pushlab.core.schema import MAX_NODES, ConfigError, build, to_plain
from pushlab.core.world import Shape
from pushlab.robots.scenario import ROBOT_RADIUS, SCENARIOS, Scenario, known_scenarios, load_scenario
from pushlab.robots.world import SimWorld

# -- the shipped scenarios ---------------------------------------------------------------------


def test_known_scenarios_are_the_shipped_five():
    assert known_scenarios() == sorted(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_loads_with_its_file_values(name):
    data = scenario_data(name)
    sc = load_scenario(name)
    assert sc.name == data["name"] == name
    assert (sc.arena.width, sc.arena.height) == (data["arena"]["width"], data["arena"]["height"])
    assert (sc.box.width, sc.box.height, sc.box.x, sc.box.y) == tuple(data["box"][k] for k in ("width", "height", "x", "y"))
    assert (sc.goal.x, sc.goal.y) == (data["goal"]["x"], data["goal"]["y"])
    assert [r.name for r in sc.robots] == [r["name"] for r in data["robots"]]
    assert [r.kind for r in sc.robots] == [r["kind"] for r in data["robots"]]
    assert len(sc.obstacles) == len(data.get("obstacles") or [])
    for entry, raw in zip(sc.obstacles, data.get("obstacles") or []):
        assert (entry.kind, entry.shape, entry.x, entry.y) == (raw["kind"], raw["shape"], raw["x"], raw["y"])
        assert entry.shape is Shape(raw["shape"])
        assert entry.extent == raw.get("radius", raw.get("size"))


def test_a_scenario_written_back_holds_the_shapes_as_words():
    scenario = load_scenario("paper-8b")
    plain = to_plain(scenario)
    assert [(type(o["shape"]), o["shape"]) for o in plain["obstacles"]] == [(str, o.shape.value) for o in scenario.obstacles]
    assert build(Scenario, yaml.safe_load(yaml.safe_dump(plain))) == scenario  # a saved floor reads back as it was


def test_shipped_scenarios_by_file_path_equal_by_name():
    for name in SHIPPED:
        assert load_scenario(str(SCENARIOS / f"{name}.yaml")) == load_scenario(name)


def test_specific_values_of_the_shipped_scenarios():
    b = load_scenario("paper-8b")
    assert len(b.obstacles) == 8
    assert [o.kind for o in b.obstacles].count("removable") == 1
    assert b.goal.tolerance == 25
    t = load_scenario("testbed")
    assert [(r.name, r.kind, r.reach) for r in t.robots] == [("arm", "arm", 360), ("mobile", "mobile", None)]
    r = load_scenario("random")
    assert (r.random_obstacles.count, r.random_obstacles.seed) == (8, 7)
    assert r.dynamic.removable_rate_per_1000_steps == 2
    assert load_scenario("open").obstacles == ()


# -- random posts --------------------------------------------------------------------------------


def _posts(world):
    return [o for o in world.obstacles() if o.kind == "fixed"]


def test_random_posts_come_from_the_scenario_seed_not_the_world_rng(paper_config):
    sc = load_scenario("random")
    a = SimWorld(sc, paper_config.physics, np.random.default_rng(1)).obstacles()
    b = SimWorld(sc, paper_config.physics, np.random.default_rng(2)).obstacles()
    c = SimWorld(load_scenario("random"), paper_config.physics, np.random.default_rng(3)).obstacles()
    assert len(a) == 8
    assert a == b == c
    assert all(o.kind == "fixed" and o.shape is Shape.CIRCLE for o in a)
    spec = sc.random_obstacles
    assert all(spec.radius_min <= o.size <= spec.radius_max for o in a)


def test_another_seed_places_the_posts_elsewhere(paper_config):
    sc = load_scenario("random")
    other = dataclasses.replace(sc, random_obstacles=dataclasses.replace(sc.random_obstacles, seed=8))
    a = [(o.x, o.y, o.size) for o in SimWorld(sc, paper_config.physics, np.random.default_rng(0)).obstacles()]
    b = [(o.x, o.y, o.size) for o in SimWorld(other, paper_config.physics, np.random.default_rng(0)).obstacles()]
    assert len(b) == 8
    assert not set(a) & set(b)


@pytest.mark.parametrize("seed", [7, 0, 1, 2, 3, 4, 5, 6, 99, 12345])
def test_random_posts_overlap_nothing(paper_config, seed):
    sc = load_scenario("random")
    sc = dataclasses.replace(sc, random_obstacles=dataclasses.replace(sc.random_obstacles, seed=seed))
    world = SimWorld(sc, paper_config.physics, np.random.default_rng(0))
    posts = _posts(world)
    assert len(posts) == sc.random_obstacles.count
    pose = (sc.box.x, sc.box.y, math.radians(sc.box.angle_deg))
    for i, p in enumerate(posts):
        # inside the arena
        assert p.size <= p.x <= sc.arena.width - p.size and p.size <= p.y <= sc.arena.height - p.size
        # not on the box, nor on a robot, nor on another post
        assert circle_rectangle_gap((p.x, p.y), p.size, pose, (sc.box.width, sc.box.height)) > 0
        for r in sc.robots:
            assert math.hypot(p.x - r.x, p.y - r.y) > p.size + ROBOT_RADIUS
        for q in posts[:i]:
            assert math.hypot(p.x - q.x, p.y - q.y) > p.size + q.size
        # and the goal is left free for the box
        assert math.hypot(p.x - sc.goal.x, p.y - sc.goal.y) > p.size + 0.5 * math.hypot(sc.box.width, sc.box.height)


# -- errors ----------------------------------------------------------------------------------------


def _error(tmp_path, data) -> tuple[ConfigError, str]:
    path = write_scenario(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    err = info.value
    text = str(err)
    assert "\n" not in text, text
    assert text.startswith(f"{path}: "), text  # the file is named
    return err, text[len(f"{path}: "):]


def _set(data, keys, value):
    target = data
    for k in keys[:-1]:
        target = target[k]
    target[keys[-1]] = value
    return data


def _drop(data, keys):
    target = data
    for k in keys[:-1]:
        target = target[k]
    del target[keys[-1]]
    return data


CIRCLE_AT = lambda x, y, r: {"kind": "fixed", "shape": "circle", "x": x, "y": y, "radius": r}  # noqa: E731

# (label, base scenario, change, regular expression the located message must match in full)
ERRORS = [
    ("unknown top-level key", "paper-8a", lambda d: _set(d, ["colour"], "red"), r"colour: unknown key .*"),
    ("unknown nested key", "paper-8a", lambda d: _set(d, ["obstacles", 1, "colour"], "red"), r"obstacles\[1\]\.colour: unknown key .*"),
    ("unknown key in a robot", "paper-8a", lambda d: _set(d, ["robots", 0, "speed"], 3), r"robots\[0\]\.speed: unknown key .*"),
    ("missing section", "paper-8a", lambda d: _drop(d, ["goal"]), r"goal: missing required key.*"),
    ("missing robot kind", "paper-8a", lambda d: _drop(d, ["robots", 1, "kind"]), r"robots\[1\]\.kind: missing required key.*"),
    ("missing box x", "paper-8a", lambda d: _drop(d, ["box", "x"]), r"box\.x: missing required key.*"),
    ("string for a number", "paper-8a", lambda d: _set(d, ["arena", "width"], "wide"), r"arena\.width: must be a number, got 'wide'"),
    ("list for a number", "paper-8a", lambda d: _set(d, ["obstacles", 0, "x"], [1, 2]), r"obstacles\[0\]\.x: must be a number, got a list"),
    ("bool for a number", "paper-8a", lambda d: _set(d, ["box", "x"], True), r"box\.x: must be a number, got True"),
    ("nan coordinate", "paper-8a", lambda d: _set(d, ["goal", "y"], float("nan")), r"goal\.y: must be a finite number, got nan"),
    ("mapping for a list", "paper-8a", lambda d: _set(d, ["robots"], {"r1": 1}), r"robots: must be a list, got a mapping"),
    ("number for a name", "paper-8a", lambda d: _set(d, ["name"], 5), r"name: must be a string, got 5"),
    ("unknown kind", "paper-8a", lambda d: _set(d, ["obstacles", 0, "kind"], "lava"), r"obstacles\[0\]\.kind: must be one of fixed, removable, got 'lava'"),
    ("unknown shape", "paper-8a", lambda d: _set(d, ["obstacles", 0, "shape"], "hexagon"), r"obstacles\[0\]\.shape: must be one of circle, square, got 'hexagon'"),
    ("shape in capitals", "paper-8a", lambda d: _set(d, ["obstacles", 0, "shape"], "CIRCLE"), r"obstacles\[0\]\.shape: must be one of circle, square, got 'CIRCLE'"),
    ("number for a shape", "paper-8a", lambda d: _set(d, ["obstacles", 0, "shape"], 3), r"obstacles\[0\]\.shape: must be a string, got 3"),
    ("negative radius", "paper-8a", lambda d: _set(d, ["obstacles", 3, "radius"], -4), r"obstacles\[3\]\.radius: must be .*, got -4"),
    ("zero size", "paper-8a", lambda d: _set(d, ["obstacles", 2, "size"], 0), r"obstacles\[2\]\.size: must be .*, got 0"),
    ("circle with a size", "paper-8a", lambda d: _set(d, ["obstacles", 0, "size"], 10), r"obstacles\[0\]\.size: .*circle.*"),
    ("square without size", "paper-8a", lambda d: _drop(d, ["obstacles", 2, "size"]), r"obstacles\[2\]\.size: missing required key.*"),
    ("square with a radius", "paper-8a", lambda d: _set(d, ["obstacles", 2, "radius"], 10), r"obstacles\[2\]\.radius: .*square.*"),
    ("obstacle on the box", "paper-8a", lambda d: _set(d, ["obstacles", 0], CIRCLE_AT(200, 120, 20)), r"obstacles\[0\]: overlaps the box"),
    ("obstacle on an obstacle", "paper-8a", lambda d: _set(d, ["obstacles", 1], CIRCLE_AT(260, 360, 20)), r"obstacles\[1\]: overlaps obstacles\[0\]"),
    ("obstacle on a robot", "paper-8a", lambda d: _set(d, ["obstacles", 1], CIRCLE_AT(80, 132, 8)),
     r"(robots\[1\]: overlaps obstacles\[1\]|obstacles\[1\]: overlaps robots\[1\])"),
    ("obstacle outside the arena", "paper-8a", lambda d: _set(d, ["obstacles", 1, "x"], 940), r"obstacles\[1\]: must lie inside the arena"),
    ("robot outside the arena", "paper-8a", lambda d: _set(d, ["robots", 1, "x"], -3), r"robots\[1\]: must lie inside the arena"),
    ("robot on the box", "paper-8a", lambda d: _set(d, ["robots", 0, "y"], 82), r"robots\[0\]: overlaps the box"),
    ("box outside the arena", "paper-8a", lambda d: _set(d, ["box", "x"], 40), r"box: must lie inside the arena"),
    ("goal outside the arena", "paper-8a", lambda d: _set(d, ["goal", "x"], 1000), r"goal: must lie inside the arena.*"),
    ("duplicate robot names", "paper-8a", lambda d: _set(d, ["robots", 1, "name"], "r1"), r"robots\[1\]\.name: must be unique, got 'r1' twice"),
    ("duplicate obstacle ids", "paper-8b", lambda d: _set(_set(d, ["obstacles", 0, "id"], 4), ["obstacles", 2, "id"], 4), r"obstacles\[2\]\.id: must be unique, got 4 twice"),
    ("bad robot name", "paper-8a", lambda d: _set(d, ["robots", 1, "name"], "r 2"), r"robots\[1\]\.name: .*'r 2'"),
    ("no robots", "paper-8a", lambda d: _set(d, ["robots"], []), r"robots: must have at least 1 entries, got 0"),
    ("arm without reach", "testbed", lambda d: _drop(d, ["robots", 0, "reach"]), r"robots\[0\]\.reach: missing required key.*"),
    ("mobile with a reach", "testbed", lambda d: _set(d, ["robots", 1, "reach"], 50), r"robots\[1\]\.reach: .*arm.*"),
    ("arm that cannot reach the box", "testbed", lambda d: _set(d, ["robots", 0, "reach"], 60), r"robots\[0\]\.reach: .*reach.*60"),
    ("negative reach", "testbed", lambda d: _set(d, ["robots", 0, "reach"], -5), r"robots\[0\]\.reach: must be .*, got -5"),
    ("random radii reversed", "random", lambda d: _set(d, ["random_obstacles", "radius_min"], 50), r"random_obstacles\.radius_min: .*50"),
    ("negative rate", "random", lambda d: _set(d, ["dynamic", "removable_rate_per_1000_steps"], -1), r"dynamic\.removable_rate_per_1000_steps: must be .*, got -1"),
]


@pytest.mark.parametrize("label, base, change, expected", ERRORS, ids=[e[0] for e in ERRORS])
def test_error_names_the_offending_path(tmp_path, label, base, change, expected):
    err, located = _error(tmp_path, change(scenario_data(base)))
    assert re.fullmatch(expected, located), located
    assert isinstance(err, ConfigError)


def test_negative_radius_message_is_the_spec_example(tmp_path):
    """docs/scenarios.md gives the message for exactly this input: ``obstacles[3].radius: must be > 0, got -4``."""
    _, located = _error(tmp_path, _set(scenario_data("paper-8a"), ["obstacles", 3, "radius"], -4))
    assert located == "obstacles[3].radius: must be > 0, got -4"


def test_error_path_attribute_points_at_the_field(tmp_path):
    err, _ = _error(tmp_path, _set(scenario_data("paper-8a"), ["obstacles", 3, "radius"], -4))
    assert err.path == "obstacles[3].radius"


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError) as info:
        load_scenario("no-such-floor")
    text = str(info.value)
    assert "\n" not in text
    assert "'no-such-floor'" in text
    for name in SHIPPED:
        assert name in text


def test_missing_scenario_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_scenario(str(tmp_path / "absent.yaml"))
    assert "\n" not in str(info.value) and "absent.yaml" in str(info.value)


def test_yaml_python_tag_is_refused_and_not_run(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.yaml"
    path.write_text(f"name: !!python/object/apply:os.system ['touch {marker}']\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert not marker.exists()
    text = str(info.value)
    assert "\n" not in text and str(path) in text


@pytest.mark.parametrize("content", ["", "\n\n", "# only a comment\n"])
def test_empty_file_is_a_config_error(tmp_path, content):
    path = tmp_path / "empty.yaml"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert str(info.value) == f"{path}: the file is empty"


@pytest.mark.parametrize("content", ["- a\n- b\n", "just text\n", "name: [unclosed\n"])
def test_not_a_mapping_or_broken_yaml_is_one_line(tmp_path, content):
    path = tmp_path / "odd.yaml"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_a_scenario_of_thousands_of_obstacles_is_refused_fast(tmp_path):
    path = tmp_path / "crowded.yaml"
    posts = "".join(f"  - {{kind: fixed, shape: circle, x: {i % 900 + 20}, y: 20, radius: 1}}\n" for i in range(2000))
    path.write_text(open_scenario_text() + "obstacles:\n" + posts, encoding="utf-8")
    started = time.process_time()  # CPU time: the work done, whatever else the machine runs
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert time.process_time() - started < 1
    assert str(info.value) == f"{path}: not a scenario: more than {MAX_NODES} keys, values and list entries"


def open_scenario_text() -> str:
    """The shipped ``open`` scenario without its (empty) obstacles."""
    data = scenario_data("open")
    data.pop("obstacles", None)
    return yaml.safe_dump(data, sort_keys=False)
