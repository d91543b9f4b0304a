"""Recordings: every decision step as the run made it, the same for the same seed, compact,
and a foreign or damaged file refused in one line."""

from __future__ import annotations

import numpy as np
import pytest

from pushlab.core.files import write_atomically
from pushlab.core.knowledge import save_knowledge
from pushlab.core.schema import to_plain
from pushlab.robots.injection import InjectionLog
from pushlab.robots.recording import QHistory, Recorder, RecordingError, load_recording, obstacles_at
from pushlab.robots.lab import Lab, round_seed
from pushlab.robots.rounds import RoundsPlan, run_rounds, train_rounds
from pushlab.robots.scenario import load_scenario
from tests.robots.simtools import with_rounds


# What a recording's header holds of what ran, as far as reading it needs: the scenario's robots.
SCENARIO = {"scenario": to_plain(load_scenario("paper-8b"))}


@pytest.fixture(scope="module")
def config(tiny_config):
    return with_rounds(tiny_config, step_cap=40)


def record(config, tmp_path, name, run=run_rounds):
    recorder, log = Recorder(), InjectionLog()
    results = run(RoundsPlan(config, load_scenario("paper-8b"), rounds=3, seed=4, injections=log, recorder=recorder))
    results = results[0] if run is train_rounds else results
    path = tmp_path / name
    write_atomically({path: recorder.content({"note": "test", **SCENARIO}, log)})
    return results, load_recording(path)


@pytest.mark.parametrize("run", [run_rounds, train_rounds], ids=["run", "train"])
def test_a_recording_holds_every_step_as_the_run_made_it(config, tmp_path, run):
    results, (header, steps, changes) = record(config, tmp_path, "a.npz", run)
    records = [r for result in results for r in result.records]
    assert header["format"] == "pushlab-recording" and header["note"] == "test"
    assert len(steps["step"]) == len(records) == sum(r.steps for r in results)
    assert list(steps["round"]) == [result.round for result in results for _ in result.records]
    assert list(steps["step"]) == [k for result in results for k in range(result.steps)] and list(steps["state"]) == [r.state for r in records]
    assert [tuple(a) for a in steps["actions"]] == [r.actions for r in records]
    np.testing.assert_allclose(steps["box"], [r.box for r in records], rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(steps["reward"], [r.reward for r in records], rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(np.hypot(steps["forces"][..., 0], steps["forces"][..., 1]), [r.forces for r in records], rtol=1e-4, atol=1e-3)
    assert set(np.unique(steps["mechanism"])) <= {0, 1} and steps["robots"].shape == (len(records), 2, 3)
    w, h = 950, 700
    assert ((steps["robots"][..., 0] > 0) & (steps["robots"][..., 0] < w) & (steps["robots"][..., 1] > 0) & (steps["robots"][..., 1] < h)).all()
    assert changes["rows"] == []
    start, obstacles = steps["obstacle_start"], steps["obstacles"]
    assert len(start) == len(records) + 1 and (np.diff(start) == 8).all()  # paper-8b's eight, every step
    first = obstacles[start[0] : start[1]]
    shipped = load_scenario("paper-8b").obstacles
    np.testing.assert_allclose(first[:, 3:5], [(o.x, o.y) for o in shipped], atol=0.5)  # at the first step: where the scenario puts them
    assert list(first[:, 1]) == [float(o.kind == "removable") for o in shipped]


def test_obstacles_at_gives_back_each_steps_obstacles_as_the_world_had_them(config, tmp_path):
    _, (_, steps, _) = record(config, tmp_path, "a.npz")
    shipped = load_scenario("paper-8b").obstacles
    first = obstacles_at(steps, 0)
    assert [(o.kind, o.shape, o.size) for o in first] == [(o.kind, o.shape, o.extent) for o in shipped]
    np.testing.assert_allclose([(o.x, o.y) for o in first], [(o.x, o.y) for o in shipped], atol=0.5)
    last = len(steps["step"]) - 1
    rows = steps["obstacles"][steps["obstacle_start"][last] : steps["obstacle_start"][last + 1]]
    assert [(o.id, o.x, o.y, o.angle) for o in obstacles_at(steps, last)] == [(int(r[0]), float(r[3]), float(r[4]), float(r[5])) for r in rows]


def test_the_same_seed_records_the_same_steps(config, tmp_path):
    _, (_, first, _) = record(config, tmp_path, "a.npz")
    _, (_, second, _) = record(config, tmp_path, "b.npz")
    for name in first:
        np.testing.assert_array_equal(first[name], second[name])


def test_a_recording_is_compact(config, tmp_path):
    results, _ = record(config, tmp_path, "a.npz")
    steps = sum(r.steps for r in results)
    assert (tmp_path / "a.npz").stat().st_size / steps * 10_000 < 5_000_000  # per 10,000 steps


def test_a_foreign_or_damaged_file_is_one_line(config, tmp_path):
    record(config, tmp_path, "good.npz")
    good = (tmp_path / "good.npz").read_bytes()
    (tmp_path / "half.npz").write_bytes(good[: len(good) // 2])
    np.savez(tmp_path / "other.npz", weights=np.zeros(3))
    (tmp_path / "text.npz").write_text("hello")
    np.save(tmp_path / "array.npy", np.zeros(3))
    (tmp_path / "empty.npz").write_bytes(b"")
    not_one = " is not a PushLab recording: make one with pushlab run --record FILE or the console's Record button"
    cases = {"half.npz": ": corrupt or truncated recording", "other.npz": not_one, "text.npz": not_one, "array.npy": not_one, "empty.npz": not_one}
    for name, reason in cases.items():
        with pytest.raises(RecordingError) as refused:
            load_recording(tmp_path / name)
        assert str(refused.value) == f"{tmp_path / name}{reason}"
    with pytest.raises(RecordingError):
        load_recording(tmp_path)  # a folder


def _tables_as_chosen_from(config, recorder, rounds, *, knowledge=None, attach_at=0):
    """Step train-like rounds by hand, recording; per recorded step, each table's block of the
    state its decision saw, as it was then (learning from a step happens as the next begins)."""
    scenario, seen, learner = load_scenario("paper-8b"), [], None
    for r in range(rounds):
        lab = Lab(config, scenario, round_seed(4, r), knowledge=knowledge if learner is None else None, learned=learner)
        while not lab.done:
            if r == 0 and attach_at and len(lab.learning.records) == attach_at - 1 and lab.learning.decision is not None:
                recorder.attach(lab)  # from the next step on, as the console's Record button does
            lab.step()
            if lab.done or (r == 0 and len(lab.learning.records) < attach_at):
                continue
            state = lab.learning.decision.observation.index
            seen.append((state, [t.get(state).copy() for t in lab.maker.learner.tables]))
            recorder.after_step(lab)
        recorder.round_finished(r, lab.learning.records)
        learner = lab.maker.learner
    return seen, learner


@pytest.mark.parametrize("attach_at", [0, 12], ids=["from-the-start", "mid-round"])
def test_the_tables_are_rebuilt_as_each_decision_saw_them(config, tmp_path, attach_at):
    recorder = Recorder()
    seen, learner = _tables_as_chosen_from(config, recorder, 3, attach_at=attach_at)
    path = tmp_path / "q.npz"
    write_atomically({path: recorder.content(SCENARIO, InjectionLog())})
    _, arrays, _ = load_recording(path)
    assert len(arrays["step"]) == len(seen) and arrays["step"][0] == attach_at
    history = QHistory(arrays, learner)
    for row, (state, blocks) in enumerate(seen):
        assert int(arrays["state"][row]) == state
        for i, block in enumerate(blocks):
            np.testing.assert_array_equal(history.block(i, state, row), block)
    assert list(arrays["segment_base"]) == ([-1, -2, -2] if attach_at == 0 else [0, -2, -2])  # continued learning
    for i, table in enumerate(learner.tables):  # after the last write
        for state, block in table.blocks.items():
            np.testing.assert_array_equal(history.block(i, state, len(seen)), block)


def test_rounds_from_a_knowledge_base_store_it_once(config, tmp_path):
    _, learner = train_rounds(RoundsPlan(config, load_scenario("paper-8b"), rounds=2, seed=1))
    kb = tmp_path / "kb.npz"
    save_knowledge(kb, learner, config.state)
    recorder = Recorder()
    results = run_rounds(RoundsPlan(config, load_scenario("paper-8b"), rounds=3, seed=4, knowledge=kb, recorder=recorder))
    write_atomically({tmp_path / "r.npz": recorder.content(SCENARIO, InjectionLog())})
    _, arrays, _ = load_recording(tmp_path / "r.npz")
    assert list(arrays["segment_base"]) == [0, 0, 0] and "base1_0_states" not in arrays
    history = QHistory(arrays, learner)
    for first in np.cumsum([0] + [r.steps for r in results[:-1]]).tolist():  # each round's first decision sees the file's tables
        state = int(arrays["state"][first])
        for i, table in enumerate(learner.tables):
            np.testing.assert_array_equal(history.block(i, state, first), table.get(state))
