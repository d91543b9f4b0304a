"""The console's commands: every value from a browser is checked before it is queued."""

from __future__ import annotations

import math

import pytest

from pushlab.app.console import commands as cmd

BAD_NUMBERS = [math.nan, math.inf, -math.inf, "1", None, True, False, [1.0], {"x": 1}]
BAD_WHOLE = [math.nan, math.inf, 1.5, "3", None, True, -1]
SCENARIOS = ("open", "paper-8b")


def test_speed_accepts_its_range_and_none():
    assert cmd.SetSpeed(None, None).steps_per_s is None
    assert cmd.SetSpeed(None, 0.1).steps_per_s == 0.1
    assert cmd.SetSpeed(None, 20).steps_per_s == 20.0 and isinstance(cmd.SetSpeed(None, 20).steps_per_s, float)
    assert cmd.SetSpeed(None, cmd.MAX_STEPS_PER_S).steps_per_s == cmd.MAX_STEPS_PER_S


@pytest.mark.parametrize("value", [v for v in BAD_NUMBERS if v is not None] + [0.0, 0.09, -5, cmd.MAX_STEPS_PER_S + 1, 1e300])
def test_speed_rejects(value):  # None is not among them: it means as fast as possible
    with pytest.raises(cmd.BadCommand, match="speed"):
        cmd.SetSpeed(None, value)


def test_mode_algorithm_scenario_choices():
    assert cmd.SetMode(1, "evaluate").mode == "evaluate"
    assert cmd.SetAlgorithm(1, "team").algorithm == "team"
    assert cmd.SetScenario(1, "open", SCENARIOS).scenario == "open"
    for make, field in ((lambda v: cmd.SetMode(1, v), "mode"), (lambda v: cmd.SetAlgorithm(1, v), "algorithm"),
                        (lambda v: cmd.SetScenario(1, v, SCENARIOS), "scenario")):  # fmt: skip
        for value in ("", "TRAIN", "nope", None, 3, ["train"], "../open"):
            with pytest.raises(cmd.BadCommand, match=field):
                make(value)


def test_scenario_must_be_one_of_those_known():
    with pytest.raises(cmd.BadCommand, match="random"):
        cmd.SetScenario(None, "random", SCENARIOS)


def test_seed_whole_numbers_in_range():
    assert cmd.SetSeed(None, 0).seed == 0
    assert cmd.SetSeed(None, 7.0).seed == 7 and isinstance(cmd.SetSeed(None, 7.0).seed, int)
    assert cmd.SetSeed(None, cmd.MAX_SEED).seed == cmd.MAX_SEED
    for value in BAD_WHOLE + [cmd.MAX_SEED + 1, 2**64]:
        with pytest.raises(cmd.BadCommand, match="seed"):
            cmd.SetSeed(None, value)


def test_parameters_ranges():
    p = cmd.SetParameters(None, rl_probability=0, epsilon=1, mu=0.5, tau=0.2)
    assert (p.rl_probability, p.epsilon, p.mu, p.tau) == (0.0, 1.0, 0.5, 0.2)
    assert cmd.SetParameters(None).epsilon is None  # None leaves a value as it is
    bad = {
        "rl_probability": [-0.01, 1.01],
        "epsilon": [0.0, 1.5],
        "mu": [-0.1, 1.0],
        "tau": [0.0, 1e-4, 101.0],
    }
    for name, values in bad.items():
        for value in values + [v for v in BAD_NUMBERS if v is not None]:
            with pytest.raises(cmd.BadCommand, match=name):
                cmd.SetParameters(None, **{name: value})


@pytest.mark.parametrize("name", ["kb.npz", "run-3_a.b.npz", "A" * 60 + ".npz"])
def test_knowledge_names_accepted(name):
    assert cmd.SaveKnowledge(None, name).name == name
    assert cmd.LoadKnowledge(None, name).name == name


@pytest.mark.parametrize(
    "name",
    ["../x.npz", "a/b.npz", "/etc/x.npz", "..\\x.npz", "a\\b.npz", ".hidden.npz", "kb.npy", "kb", "kb.npz.txt", "",
     "kb .npz", "k\x00b.npz", "kb.npz\n", "A" * 90 + ".npz", None, 3, b"kb.npz", ["kb.npz"]],
)  # fmt: skip
def test_knowledge_names_refused(name):
    for make in (cmd.SaveKnowledge, cmd.LoadKnowledge):
        with pytest.raises(cmd.BadCommand, match="plain file name"):
            make(None, name)


def test_obstacle_commands():
    add = cmd.AddObstacle(2, "fixed", 100, 200.5, 25)
    assert (add.client, add.kind, add.x, add.y, add.size) == (2, "fixed", 100.0, 200.5, 25.0)
    assert cmd.AddObstacle(None, "removable", 1, 1, 1).kind == "removable"
    with pytest.raises(cmd.BadCommand, match="kind"):
        cmd.AddObstacle(None, "wall", 1, 1, 1)
    for field in ("x", "y", "size"):
        for value in BAD_NUMBERS + [2e6]:
            values = {"x": 1.0, "y": 1.0, "size": 1.0, field: value}
            with pytest.raises(cmd.BadCommand, match=field):
                cmd.AddObstacle(None, "fixed", **values)
    assert cmd.RemoveObstacle(None, 3).obstacle_id == 3
    move = cmd.MoveObstacle(None, 4.0, 10, 20)
    assert type(move.obstacle_id) is int and type(move.x) is float and (move.obstacle_id, move.x, move.y) == (4, 10.0, 20.0)
    for value in BAD_WHOLE + [2**31 + 1]:
        with pytest.raises(cmd.BadCommand, match="obstacle id"):
            cmd.RemoveObstacle(None, value)
        with pytest.raises(cmd.BadCommand, match="obstacle id"):
            cmd.MoveObstacle(None, value, 1, 1)
    for value in BAD_NUMBERS:
        with pytest.raises(cmd.BadCommand, match="x"):
            cmd.MoveObstacle(None, 1, value, 1)


def test_random_blocks_only_booleans():
    assert cmd.SetRandomBlocks(None, True).on is True
    for value in (1, 0, "on", "true", None):
        with pytest.raises(cmd.BadCommand, match="random blocks"):
            cmd.SetRandomBlocks(None, value)


def test_messages_quote_the_bad_value_in_one_short_line():
    with pytest.raises(cmd.BadCommand) as err:
        cmd.SetSpeed(None, "x" * 500)
    text = str(err.value)
    assert "xxxx" in text and len(text) < 120 and "\n" not in text
    with pytest.raises(cmd.BadCommand, match=r"got 1e\+300"):
        cmd.SetParameters(None, tau=1e300)
