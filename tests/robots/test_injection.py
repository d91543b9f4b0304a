"""Scheduled obstacle injections: carried out before the step they name, logged, refused
events logged with their reason, same seed and schedule same results, bad schedules refused."""

from __future__ import annotations

import csv
import io
import math

import pytest
import yaml

from pushlab.core.schema import ConfigError
from pushlab.robots.injection import InjectionLog, load_schedule
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario
from tests.robots.simtools import with_rounds

SEED = 2
AT = 50  # the step the block is dropped before


@pytest.fixture(scope="module")
def paper_8b():
    return load_scenario("paper-8b")


def write(tmp_path, events, name="schedule.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"events": events}))
    return path


def rows(log: InjectionLog) -> list[dict]:
    return list(csv.DictReader(io.StringIO(log.csv().decode())))


def boxes(result) -> list[tuple]:
    return [r.box for r in result.records]


def ahead_of_the_box(config, scenario) -> tuple[float, float]:
    """A spot 120 units ahead of the box centre at step AT, towards the goal (clear of the box,
    within its detection range), in a run without injections."""
    (plain,) = run_rounds(RoundsPlan(config, scenario, rounds=1, seed=SEED))
    x, y, _ = plain.records[AT - 1].box
    gx, gy = scenario.goal.x, scenario.goal.y
    d = math.dist((x, y), (gx, gy))
    return x + 120 * (gx - x) / d, y + 120 * (gy - y) / d


def test_a_block_dropped_in_the_boxs_way_changes_the_path_from_that_step_on(paper_config, paper_8b, tmp_path):
    x, y = ahead_of_the_box(paper_config, paper_8b)
    schedule = load_schedule(write(tmp_path, [{"round": 0, "step": AT, "action": "add", "kind": "removable", "shape": "square", "x": x, "y": y, "size": 30}]))
    log = InjectionLog()
    (plain,) = run_rounds(RoundsPlan(paper_config, paper_8b, rounds=1, seed=SEED))
    (injected,) = run_rounds(RoundsPlan(paper_config, paper_8b, rounds=1, seed=SEED, schedule=schedule, injections=log))
    assert boxes(injected)[:AT] == boxes(plain)[:AT]  # not before
    assert boxes(injected)[AT:] != boxes(plain)[AT:len(injected.records)]
    (row,) = rows(log)
    assert (row["round"], row["step"], row["source"], row["action"], row["kind"], row["shape"], row["accepted"]) == (
        "0", str(AT), "schedule", "add", "removable", "square", "1",
    )  # fmt: skip
    assert int(row["obstacle_id"]) == len(paper_8b.obstacles) and math.isclose(float(row["x"]), x, abs_tol=1e-3)
    assert float(row["time"]) > 0 and row["reason"] == ""


def test_refused_events_are_logged_with_their_reason_and_the_rounds_go_on(tiny_config, tmp_path):
    config = with_rounds(tiny_config, step_cap=40)
    scenario = load_scenario("paper-8b")
    box = scenario.box
    events = [
        {"round": "every", "step": 3, "action": "remove", "id": 77},
        {"round": 1, "step": 0, "action": "add", "kind": "fixed", "shape": "circle", "x": box.x, "y": box.y, "radius": 10},
        {"round": 0, "step": 5, "action": "move", "id": 0, "x": 150.0, "y": 450.0},
    ]
    log = InjectionLog()
    results = run_rounds(RoundsPlan(config, scenario, rounds=2, seed=SEED, schedule=load_schedule(write(tmp_path, events)), injections=log))
    assert [r.round for r in results] == [0, 1]
    table = [(r["round"], r["step"], r["action"], r["accepted"], r["reason"]) for r in rows(log)]
    assert table == [
        ("0", "3", "remove", "0", "no obstacle with id 77"),
        ("0", "5", "move", "1", ""),
        ("1", "0", "add", "0", "it would overlap the box"),
        ("1", "3", "remove", "0", "no obstacle with id 77"),
    ]
    assert_read_back(log)


def assert_read_back(log: InjectionLog) -> None:
    """A resumed run goes on from the log its injections.csv holds: the same rows, the same bytes."""
    again = InjectionLog.of_csv(log.csv())
    assert again.rows == log.rows and again.csv() == log.csv()


def test_a_file_that_is_not_an_injection_log_is_refused():
    for data in (b"", b"round,step\n0,1\n", InjectionLog().csv() + b"0,1,2\n"):
        with pytest.raises(ValueError, match="its header is not round,step,time"):
            InjectionLog.of_csv(data)


def test_random_blocks_are_logged_too(tiny_config):
    config = with_rounds(tiny_config, step_cap=300)
    scenario = load_scenario("random")
    log = InjectionLog()
    results = run_rounds(RoundsPlan(config, scenario, rounds=3, seed=SEED, injections=log))
    logged = rows(log)
    assert logged and {r["source"] for r in logged} == {"random"} and all(r["accepted"] == "1" for r in logged)
    assert sum(r.steps for r in results) >= len(logged)
    assert_read_back(log)


BAD = [
    ({"round": 0, "step": 5, "action": "explode"}, "events[0].action: must be one of add, remove, move, got 'explode'"),
    ({"round": 0, "step": 5, "action": "add", "kind": "fixed", "shape": "circle", "x": 2000, "y": 10, "radius": 10}, "events[0]: (2000, 10) is outside the arena (950 x 700)"),
    ({"round": 7, "step": 5, "action": "remove", "id": 1}, "events[0].round: round 7 never comes: the run has rounds 0-1"),
    ({"round": "evry", "step": 5, "action": "remove", "id": 1}, "events[0].round: must be one of every, got 'evry'"),
    ({"round": 0, "step": 5, "action": "remove"}, "events[0].id: missing required key (a remove names it)"),
    ({"round": 0, "step": 5, "action": "remove", "id": 1, "x": 4}, "events[0].x: not used by remove"),
    ({"round": 0, "step": 5, "action": "add", "kind": "fixed", "shape": "circle", "x": 40, "y": 40, "size": 9}, "events[0].radius: missing required key (a circle needs its radius)"),
    ({"round": 0, "step": 999_999, "action": "remove", "id": 1}, "events[0].step: step 999999 never comes: rounds end by step 4999 (rounds.step_cap)"),
]  # fmt: skip


@pytest.mark.parametrize("event, reason", BAD, ids=["action", "outside", "round", "every", "id", "unused", "extent", "step"])
def test_a_bad_schedule_is_one_line_before_the_run_starts(paper_config, paper_8b, tmp_path, event, reason):
    path = write(tmp_path, [event])
    with pytest.raises(ConfigError) as refused:
        load_schedule(path).check(paper_8b, first=0, rounds=2, step_cap=paper_config.rounds.step_cap, source=str(path))
    assert str(refused.value) == f"{path}: {reason}"


def test_steps_count_from_0_in_every_round_of_training_and_from_a_knowledge_base(tiny_config, tmp_path):
    """The learner's step count goes on across rounds; a schedule's steps and the step records
    are the round's own, so an event fires in every round, whatever the tables start from."""
    from pushlab.core.knowledge import save_knowledge
    from pushlab.robots.rounds import RoundsPlan, train_rounds

    config = with_rounds(tiny_config, step_cap=20)
    scenario = load_scenario("paper-8b")
    schedule = load_schedule(write(tmp_path, [{"round": "every", "step": 4, "action": "remove", "id": 0}]))
    log = InjectionLog()
    results, learner = train_rounds(RoundsPlan(config, scenario, rounds=2, seed=SEED, schedule=schedule, injections=log))
    assert learner.steps == 40
    assert [(r["round"], r["step"], r["accepted"]) for r in rows(log)] == [("0", "4", "1"), ("1", "4", "1")]
    assert all([record.step for record in result.records] == list(range(20)) for result in results)

    kb = tmp_path / "kb.npz"
    save_knowledge(kb, learner, config.state)
    log = InjectionLog()
    (evaluated,) = run_rounds(RoundsPlan(config, scenario, rounds=1, seed=SEED, first=3, knowledge=kb, schedule=schedule, injections=log))
    assert [(r["round"], r["step"], r["accepted"]) for r in rows(log)] == [("3", "4", "1")]
    assert [record.step for record in evaluated.records] == list(range(20))
