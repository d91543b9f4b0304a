"""Knowledge-base files (core/knowledge.py): exact round trips, refusals with one-line reasons, atomic saves."""

from __future__ import annotations

import dataclasses
import errno
import io
import json
import os
import random
import signal
import stat
import struct
import subprocess
import sys
import textwrap
import time
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from pushlab.core.actions import ActionSet
from pushlab.core.config import Config, parse_config
from pushlab.core.files import write_atomically
from pushlab.core.knowledge import (
    SHIPPED, KnowledgeError, knowledge_content, knowledge_path, known_knowledge_bases, load_knowledge, save_knowledge,
)
from pushlab.core.qlearning import make_learner
from pushlab.core.team import RobotSpec

ROOT = Path(__file__).resolve().parents[2]


def core_config_text(path: Path, **learning) -> str:
    """The learning core's sections of a shipped config file (which also holds the lab's), as
    YAML, with ``learning`` keys changed."""
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    data["learning"].update(learning)
    return yaml.safe_dump({f.name: data[f.name] for f in dataclasses.fields(Config)})


# Round trips are exact only when the saved tau comes back too (tau_on_load: restore).
TINY_TEXT = core_config_text(ROOT / "assets" / "configs" / "tiny.yaml", tau_on_load="restore")
TINY = parse_config(TINY_TEXT)
PAPER = parse_config(core_config_text(ROOT / "assets" / "configs" / "paper.yaml", tau_on_load="restore"))
ROBOTS = (RobotSpec("r1", "mobile", True), RobotSpec("r2", "arm", False), RobotSpec("r3", "mobile", True))
ALGORITHMS = ("sequential", "single", "team")


def new_learner(algorithm="sequential", *, seed=0, config=TINY, robots=ROBOTS, actions_config=None):
    actions = ActionSet(actions_config or config.actions, 120, 80)
    return make_learner(config.learning, actions, robots, np.random.default_rng(seed), algorithm)


def make_script(algorithm, *, steps=300, seed=0, n_states=12, config=TINY, robots=ROBOTS):
    """A fixed training script: (s, joint, r, s', removable in s') per step, with feasible joints.

    The joints come from a separate, untrained learner, so replaying the script through
    ``update`` never touches the trained learner's own random stream.
    """
    rng = np.random.default_rng(seed)
    driver = new_learner(algorithm, seed=seed + 1000, config=config, robots=robots)
    pool = rng.choice(config.state.n_states, size=n_states, replace=False).tolist()
    script, state, removable = [], pool[0], False
    for _ in range(steps):
        joint = driver.select(state, removable)
        next_state, next_removable = pool[int(rng.integers(len(pool)))], bool(rng.random() < 0.3)
        script.append((state, joint, float(rng.normal()), next_state, next_removable))
        state, removable = next_state, next_removable
    return script


def replay(learner, script):
    for state, joint, reward, next_state, next_removable in script:
        learner.update(state, joint, reward, next_state, next_removable)
        learner.end_step()
    return learner


def trained(algorithm="sequential", *, seed=0, script_seed=0, steps=300, **kwargs):
    script_kwargs = {k: v for k, v in kwargs.items() if k in ("config", "robots")}
    return replay(new_learner(algorithm, seed=seed, **kwargs), make_script(algorithm, steps=steps, seed=script_seed, **script_kwargs))


def snapshot(learner):
    """Everything a knowledge base holds, as bytes: tau, steps and every block of every table."""
    tables = []
    for table in learner.tables:
        blocks = {}
        for state, block in table.blocks.items():
            blocks[state] = (block.dtype.str, block.shape, block.tobytes())
        tables.append(blocks)
    return learner.tau.hex(), learner.steps, tables


def drive(learner, *, steps=200, seed=7, config=TINY, n_states=12):
    """Run select / update / end_step on a fixed sequence of states and rewards; the joints chosen."""
    rng = np.random.default_rng(seed)
    # The states the script of make_script(seed=0) visited, so the learned values matter.
    pool = np.random.default_rng(0).choice(config.state.n_states, size=n_states, replace=False).tolist()
    chosen, state, removable = [], pool[0], False
    for _ in range(steps):
        joint = learner.select(state, removable)
        chosen.append(joint)
        next_state, next_removable = pool[int(rng.integers(len(pool)))], bool(rng.random() < 0.3)
        learner.update(state, joint, float(rng.normal()), next_state, next_removable)
        learner.end_step()
        state, removable = next_state, next_removable
    return chosen


def one_line_error(call) -> str:
    with pytest.raises(KnowledgeError) as info:
        call()
    text = str(info.value)
    assert text and "\n" not in text and "\r" not in text, f"not one line: {text!r}"
    return text


def assert_refused(path, learner, state_config, *fragments) -> str:
    """Loading ``path`` fails with a one-line KnowledgeError holding ``fragments``; ``learner`` is untouched."""
    before = snapshot(learner)
    text = one_line_error(lambda: load_knowledge(path, learner, state_config))
    assert text.startswith(f"{path}: "), text
    for fragment in fragments:
        assert fragment in text, f"{fragment!r} not in {text!r}"
    assert snapshot(learner) == before
    return text


def temp_files(folder: Path, name: str) -> list[Path]:
    return sorted(folder.glob(f".{name}.*.tmp"))


def npz_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as archive:
        return {k: archive[k] for k in archive.files}


def header_of(arrays) -> dict:
    return json.loads(arrays["header"].tobytes().decode())


def with_header(arrays, **changes) -> dict:
    header = {**header_of(arrays), **changes}
    return {**arrays, "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)}


@pytest.fixture
def saved(tmp_path):
    """A trained sequential learner (three robots, tiny config) and its knowledge base."""
    learner = trained("sequential", script_seed=4)
    path = tmp_path / "kb.npz"
    save_knowledge(path, learner, TINY.state)
    return learner, path


# --- round trips ---------------------------------------------------------------------------


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_round_trip_restores_every_block_tau_and_steps(tmp_path, algorithm):
    original = trained(algorithm)
    assert original.steps == 300 and original.tau < TINY.learning.tau0
    assert all(len(t) > 0 for t in original.tables)
    assert any(np.any(np.isfinite(b) & (b != 0)) for t in original.tables for b in t.blocks.values())
    path = tmp_path / f"{algorithm}.npz"
    save_knowledge(path, original, TINY.state)

    reloaded = new_learner(algorithm, seed=99)
    assert all(len(t) == 0 for t in reloaded.tables)
    load_knowledge(path, reloaded, TINY.state)
    assert snapshot(reloaded) == snapshot(original)
    assert reloaded.tau == original.tau and reloaded.steps == 300
    # The maxima used by the update must come from the loaded values.
    for mine, theirs in zip(reloaded.tables, original.tables):
        for state in theirs.blocks:
            assert mine.best(state, True) == theirs.best(state, True)
            assert mine.best(state, False) == theirs.best(state, False)


def test_a_load_restarts_tau_at_tau0_unless_told_to_restore_it(tmp_path):
    original = trained("sequential", steps=1000)
    path = tmp_path / "kb.npz"
    save_knowledge(path, original, TINY.state)
    assert original.tau < 0.5 * TINY.learning.tau0
    restarting = new_learner("sequential", config=parse_config(core_config_text(ROOT / "assets" / "configs" / "tiny.yaml")))
    assert restarting.config.tau_on_load == "restart"  # the shipped default
    load_knowledge(path, restarting, TINY.state)
    restored = new_learner("sequential")
    load_knowledge(path, restored, TINY.state)
    assert restarting.tau == TINY.learning.tau0 and restored.tau == original.tau
    assert restarting.steps == restored.steps == original.steps
    assert snapshot(restarting)[2] == snapshot(restored)[2]  # the same tables


def test_round_trip_with_the_paper_action_set(tmp_path):
    robots = ROBOTS[:2]
    original = trained("sequential", config=PAPER, robots=robots)
    assert original.tables[1].shape == (26, 26)
    path = tmp_path / "paper.npz"
    save_knowledge(path, original, PAPER.state)
    reloaded = new_learner("sequential", seed=3, config=PAPER, robots=robots)
    load_knowledge(path, reloaded, PAPER.state)
    assert snapshot(reloaded) == snapshot(original)


def test_saving_an_untrained_learner_round_trips(tmp_path):
    empty = new_learner("sequential")
    path = tmp_path / "empty.npz"
    save_knowledge(path, empty, TINY.state)
    target = trained("sequential")
    load_knowledge(path, target, TINY.state)
    assert snapshot(target) == snapshot(empty)
    assert all(len(t) == 0 for t in target.tables) and target.steps == 0 and target.tau == TINY.learning.tau0


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_reloaded_learner_decides_like_the_original(tmp_path, algorithm):
    script = make_script(algorithm)
    # update() draws no random numbers, so both learners below hold the same tables and
    # start their own random streams from the same seed.
    original = replay(new_learner(algorithm, seed=1), script)
    path = tmp_path / "kb.npz"
    save_knowledge(path, original, TINY.state)

    same_seed_original = replay(new_learner(algorithm, seed=5), script)
    reloaded = new_learner(algorithm, seed=5)
    load_knowledge(path, reloaded, TINY.state)
    assert drive(reloaded) == drive(same_seed_original)
    assert snapshot(reloaded) == snapshot(same_seed_original)
    # The learned values do steer the decisions: without them the same seed decides otherwise.
    assert drive(new_learner(algorithm, seed=5)) != drive(replay(new_learner(algorithm, seed=5), script))


def test_load_replaces_tables_rather_than_merging(tmp_path):
    small = trained("sequential", script_seed=1, steps=20)
    path = tmp_path / "small.npz"
    save_knowledge(path, small, TINY.state)
    big = trained("sequential", script_seed=2, steps=400)
    assert set(big.tables[0].blocks) - set(small.tables[0].blocks)
    load_knowledge(path, big, TINY.state)
    assert snapshot(big) == snapshot(small)


# --- another setup -------------------------------------------------------------------------


def test_another_algorithm_is_refused(saved):
    _, path = saved
    text = assert_refused(path, trained("single"), TINY.state, "learned under another setup", "algorithm", '"sequential"', '"single"')
    assert "robots" not in text and "state." not in text and "actions." not in text


def test_another_robot_order_is_refused(saved):
    _, path = saved
    reordered = trained("sequential", robots=(ROBOTS[1], ROBOTS[0], ROBOTS[2]))
    text = assert_refused(path, reordered, TINY.state, "learned under another setup (robots: file has ")
    assert "algorithm" not in text and "actions." not in text and "state." not in text


def test_another_robot_kind_is_refused(saved):
    _, path = saved
    robots = (ROBOTS[0], RobotSpec("r2", "mobile", True), ROBOTS[2])
    assert_refused(path, trained("sequential", robots=robots), TINY.state, "robots: file has ")


def test_another_exclusion_rule_is_refused(saved):
    _, path = saved
    exact = dataclasses.replace(TINY.actions, exclusion="exact")
    text = assert_refused(
        path, trained("sequential", actions_config=exact), TINY.state,
        'actions.exclusion: file has "location", this setup has "exact"',
    )
    assert "robots" not in text and "algorithm" not in text


def test_another_force_set_is_refused(saved):
    _, path = saved
    forces = dataclasses.replace(TINY.actions, forces=(30.0, 90.0))
    assert_refused(path, trained("sequential", actions_config=forces), TINY.state, "actions.forces: file has [30.0, 60.0], this setup has [30.0, 90.0]")


def test_another_state_encoding_is_refused(saved):
    _, path = saved
    other = dataclasses.replace(TINY.state, n_theta=8)
    text = assert_refused(path, trained("sequential", script_seed=3), other, "state.n_theta: file has 4, this setup has 8")
    assert "actions." not in text and "robots" not in text


def test_every_difference_is_listed(saved):
    _, path = saved
    learner = trained("sequential", script_seed=4, actions_config=dataclasses.replace(TINY.actions, exclusion="exact"))
    state = dataclasses.replace(TINY.state, measured_from="center", detection_range=80.0)
    text = assert_refused(path, learner, state, "actions.exclusion", "state.detection_range", "state.measured_from")
    assert text.count(";") == 2


# --- damaged and foreign files -------------------------------------------------------------


def test_random_bytes_are_refused(tmp_path):
    path = tmp_path / "random.npz"
    path.write_bytes(np.random.default_rng(3).bytes(4096))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "not a PushLab knowledge base")


def test_truncated_file_is_refused(saved, tmp_path):
    _, good = saved
    raw = good.read_bytes()
    path = tmp_path / "half.npz"
    path.write_bytes(raw[: len(raw) // 2])
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "corrupt or truncated knowledge base")


def test_flipped_byte_inside_a_table_is_refused(saved, tmp_path):
    _, good = saved
    raw = bytearray(good.read_bytes())
    with zipfile.ZipFile(good) as archive:
        info = archive.getinfo("table1_values.npy")
    assert info.compress_type == zipfile.ZIP_DEFLATED
    name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26 : info.header_offset + 30])
    raw[info.header_offset + 30 + name_len + extra_len + info.compress_size // 2] ^= 0xFF
    path = tmp_path / "flipped.npz"
    path.write_bytes(bytes(raw))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "corrupt or truncated knowledge base")


def test_foreign_npz_is_refused(tmp_path):
    path = tmp_path / "foreign.npz"
    np.savez(path, weights=np.arange(10.0), bias=np.zeros(3))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "not a PushLab knowledge base")


def test_npz_with_another_programs_header_is_refused(saved, tmp_path):
    _, good = saved
    path = tmp_path / "other.npz"
    np.savez(path, **with_header(npz_arrays(good), format="someone-else"))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "not a PushLab knowledge base")


def test_npy_file_is_refused(tmp_path):
    path = tmp_path / "table.npy"
    np.save(path, np.zeros((4, 10)))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "not a PushLab knowledge base")


def test_empty_file_is_refused(tmp_path):
    path = tmp_path / "empty.npz"
    path.write_bytes(b"")
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "corrupt or truncated knowledge base")


def test_missing_file_and_folder_are_refused(tmp_path):
    learner = trained("sequential", script_seed=4)
    assert assert_refused(tmp_path / "nope.npz", learner, TINY.state) == f"{tmp_path / 'nope.npz'}: no such file"
    assert assert_refused(tmp_path, learner, TINY.state) == f"{tmp_path}: is a folder, not a file"


def test_other_format_version_is_refused(saved, tmp_path):
    _, good = saved
    path = tmp_path / "v2.npz"
    np.savez(path, **with_header(npz_arrays(good), version=2))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "format version 2, this PushLab reads version 1")


def test_arrays_written_back_untouched_load(saved, tmp_path):
    """The control for the tampering tests below: rewriting the arrays as they are is accepted."""
    original, good = saved
    path = tmp_path / "rewritten.npz"
    np.savez(path, **npz_arrays(good))
    reloaded = new_learner("sequential")
    load_knowledge(path, reloaded, TINY.state)
    assert snapshot(reloaded) == snapshot(original)


def _tamper_values(arrays, table, change):
    values = arrays[f"table{table}_values"].copy()
    change(values)
    return {**arrays, f"table{table}_values": values}


def _first_feasible(values):
    return tuple(int(i) for i in np.argwhere(np.isfinite(values))[0])


def _first_infeasible(values):
    return tuple(int(i) for i in np.argwhere(np.isneginf(values))[0])


@pytest.mark.parametrize(
    "table, change",
    [
        (1, lambda v: v.__setitem__(_first_feasible(v), np.nan)),
        (2, lambda v: v.__setitem__(_first_feasible(v), np.inf)),
        (0, lambda v: v.__setitem__(_first_feasible(v), -np.inf)),
        (1, lambda v: v.__setitem__(_first_infeasible(v), 0.5)),
        (2, lambda v: v.__setitem__(_first_infeasible(v), 0.0)),
    ],
    ids=["nan-feasible", "inf-feasible", "neginf-feasible", "finite-infeasible-t1", "zero-infeasible-t2"],
)
def test_tampered_values_are_refused(saved, tmp_path, table, change):
    _, good = saved
    path = tmp_path / "tampered.npz"
    np.savez(path, **_tamper_values(npz_arrays(good), table, change))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state,
                   f"table {table} is damaged (values must be finite where feasible and -inf elsewhere)")


@pytest.mark.parametrize(
    "key, change, reason",
    [
        ("table0_states", lambda a: a.astype(np.int32), "wrong data types"),
        ("table1_values", lambda a: a.astype(np.float32), "wrong data types"),
        ("table0_states", lambda a: np.concatenate([a[:1], a[:-1]]), "invalid state indices"),
        ("table0_states", lambda a: np.where(np.arange(len(a)) == 0, -1, a), "invalid state indices"),
        ("table0_states", lambda a: np.where(np.arange(len(a)) == len(a) - 1, TINY.state.n_states, a), "invalid state indices"),
        ("table2_values", lambda a: a[:-1], "shape"),
        ("table1_values", lambda a: a[:, :, :5], "shape"),
    ],
    ids=["states-int32", "values-float32", "duplicate-state", "negative-state", "state-too-large", "missing-row", "narrow-block"],
)
def test_tampered_tables_are_refused(saved, tmp_path, key, change, reason):
    _, good = saved
    arrays = npz_arrays(good)
    arrays[key] = change(arrays[key])
    path = tmp_path / "tampered.npz"
    np.savez(path, **arrays)
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, f"table {key[5]} is damaged", reason)


def test_missing_table_is_refused(saved, tmp_path):
    _, good = saved
    arrays = npz_arrays(good)
    del arrays["table2_states"], arrays["table2_values"]
    path = tmp_path / "two_tables.npz"
    np.savez(path, **arrays)
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "holds 2 tables, expected 3")


TAU_RULE = "invalid header (tau must be a number in (0, 1e+06], got "
STEPS_RULE = "invalid header (steps must be a whole number in [0, 2^53], got "


@pytest.mark.parametrize(
    "changes, reason",
    [
        ({"tau": -0.5}, TAU_RULE + "-0.5)"),
        ({"tau": 0.0}, TAU_RULE + "0.0)"),
        ({"tau": float("nan")}, TAU_RULE + "NaN)"),
        ({"tau": float("inf")}, TAU_RULE + "Infinity)"),
        ({"tau": 1e308}, TAU_RULE + "1e+308)"),
        ({"tau": "0.5"}, TAU_RULE + '"0.5")'),
        ({"tau": True}, TAU_RULE + "true)"),
        ({"tau": [0.5]}, TAU_RULE + "a list)"),
        ({"steps": -1}, STEPS_RULE + "-1)"),
        ({"steps": 2.5}, STEPS_RULE + "2.5)"),
        ({"steps": 1e30}, STEPS_RULE + "1e+30)"),
        ({"steps": 2**53 + 1}, STEPS_RULE + "9007199254740993)"),
        ({"steps": 10**200}, STEPS_RULE + "1" + "0" * 36 + "...)"),
        ({"steps": True}, STEPS_RULE + "true)"),
        ({"steps": None}, STEPS_RULE + "null)"),
        ({"steps": {"n": 1}}, STEPS_RULE + "a mapping)"),
        ({"algorithm": "team"}, "invalid header (algorithm \"team\", its tables are sequential's)"),
        ({"version": True}, "format version true, this PushLab reads version 1"),
        ({"version": 1.0}, "format version 1.0, this PushLab reads version 1"),
        ({"comment": "hi"}, "invalid header (its keys must be format, version, fingerprint, meaning, algorithm, tau, steps, and may be provenance)"),
        ({"provenance": "pushlab train"}, "invalid header (provenance must be a mapping, got \"pushlab train\")"),
    ],
    ids=[
        "tau-negative", "tau-zero", "tau-nan", "tau-inf", "tau-1e308", "tau-string", "tau-bool", "tau-list",
        "steps-negative", "steps-float", "steps-1e30", "steps-above-2^53", "steps-huge", "steps-bool", "steps-null", "steps-mapping",
        "other-algorithm", "version-bool", "version-float", "unknown-key", "provenance-not-a-mapping",
    ],
)  # fmt: skip
def test_every_header_field_is_checked(saved, tmp_path, changes, reason):
    _, good = saved
    path = tmp_path / "header.npz"
    np.savez(path, **with_header(npz_arrays(good), **changes))
    assert assert_refused(path, trained("sequential", script_seed=4), TINY.state) == f"{path}: {reason}"


@pytest.mark.parametrize("tau, steps", [(1e6, 2**53), (1, 0)], ids=["largest", "whole-tau"])
def test_counters_within_their_ranges_load(saved, tmp_path, tau, steps):
    _, good = saved
    path = tmp_path / "header.npz"
    np.savez(path, **with_header(npz_arrays(good), tau=tau, steps=steps))
    learner = new_learner("sequential")
    load_knowledge(path, learner, TINY.state)
    assert (learner.tau, learner.steps) == (tau, steps) and type(learner.tau) is float


def test_a_knowledge_base_carries_its_provenance(tmp_path):
    learner = trained("sequential", script_seed=4)
    made = {"command": "pushlab train --scenario paper-8b --rounds 3", "git_commit": "abc"}
    path = tmp_path / "made.npz"
    write_atomically({path: knowledge_content(learner, TINY.state, made)})
    assert load_knowledge(path, new_learner("sequential"), TINY.state) == made
    save_knowledge(tmp_path / "plain.npz", learner, TINY.state)
    assert load_knowledge(tmp_path / "plain.npz", new_learner("sequential"), TINY.state) is None


def test_shipped_knowledge_bases_are_found_by_name():
    names = known_knowledge_bases()
    assert {"paper-8b-sequential", "paper-8b-single"} <= set(names)
    assert knowledge_path("paper-8b-single") == SHIPPED / "paper-8b-single.npz" and knowledge_path("paper-8b-single").is_file()
    assert knowledge_path("runs/x/knowledge.npz") == Path("runs/x/knowledge.npz")  # a path stays a path
    assert knowledge_path("no-such-demo") == Path("no-such-demo")  # and is refused as a file later


def test_a_missing_header_field_is_refused(saved, tmp_path):
    _, good = saved
    header = header_of(npz_arrays(good))
    del header["steps"]
    path = tmp_path / "header.npz"
    np.savez(path, **{**npz_arrays(good), "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)})
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "invalid header (its keys must be ")


def test_a_setup_that_does_not_match_its_fingerprint_is_refused(saved, tmp_path):
    _, good = saved
    described = header_of(npz_arrays(good))["meaning"]
    path = tmp_path / "header.npz"
    np.savez(path, **with_header(npz_arrays(good), meaning={**described, "algorithm": "single"}))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state,
                   'learned under another setup (algorithm: file has "single", this setup has "sequential")')


@pytest.mark.parametrize("meaning", [5, [1, 2], "sequential", None], ids=["int", "list", "str", "null"])
def test_header_whose_setup_is_not_a_mapping_is_refused(saved, tmp_path, meaning):
    _, good = saved
    path = tmp_path / "meaning.npz"
    np.savez(path, **with_header(npz_arrays(good), meaning=meaning, fingerprint="0" * 16))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state)


class _Trap:
    """Unpickling this runs a shell command that leaves a marker file."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("key", ["header", "table0_states", "table1_values"])
def test_object_arrays_are_never_unpickled(saved, tmp_path, key):
    _, good = saved
    marker = tmp_path / "unpickled"
    arrays = npz_arrays(good)
    trap = np.empty(1, dtype=object)
    trap[0] = _Trap(marker)
    arrays[key] = trap
    path = tmp_path / "pickle.npz"
    np.savez(path, **arrays)
    with zipfile.ZipFile(path) as archive:  # the trap really is in the file
        assert b"system" in archive.read(f"{key}.npy")
    assert_refused(path, trained("sequential", script_seed=4), TINY.state)
    assert not marker.exists()


# --- files that declare more than the setup can hold ----------------------------------------


def npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def write_bomb(path: Path, good: Path, name: str, shape: tuple[int, ...], dtype) -> None:
    """``good``'s members, with ``name`` replaced by a deflated member whose .npy header declares
    ``shape`` and ``dtype``: 64 MiB of zeros, a file of a few hundred kB."""
    with zipfile.ZipFile(path, "w") as archive:
        for key, array in npz_arrays(good).items():
            if f"{key}.npy" != name:
                archive.writestr(f"{key}.npy", npy_bytes(array))
        info = zipfile.ZipInfo(name)
        info.compress_type = zipfile.ZIP_DEFLATED
        with archive.open(info, "w", force_zip64=True) as member:
            header = {"descr": np.lib.format.dtype_to_descr(np.dtype(dtype)), "fortran_order": False, "shape": shape}
            np.lib.format.write_array_header_1_0(member, header)
            for _ in range(64):
                member.write(bytes(1 << 20))
    assert path.stat().st_size < 1 << 20


def refused_within_memory(path, *fragments, limit=16 << 20) -> str:
    """``assert_refused``, allocating less than ``limit`` bytes on the way."""
    learner = trained("sequential", script_seed=4)
    tracemalloc.start()
    try:
        text = assert_refused(path, learner, TINY.state, *fragments)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < limit, f"{peak} bytes allocated"
    return text


@pytest.mark.parametrize(
    "name, shape, dtype, reason",
    [
        ("table0_states.npy", (2**28,), np.int64, f"table 0 is damaged (more states than the state encoding has ({TINY.state.n_states}))"),
        ("table1_values.npy", (2**22, 8, 8), np.float64, "table 1 is damaged (shape (4194304, 8, 8), expected ("),
        ("table2_values.npy", (2**28,), np.float64, "table 2 is damaged (shape (268435456,), expected ("),
        ("table0_states.npy", (2**28,), np.float64, "table 0 is damaged (wrong data types)"),
        ("header.npy", (2**31,), np.uint8, "not a PushLab knowledge base"),
    ],
    ids=["2GiB-of-states", "1GiB-of-values", "2GiB-flat-values", "wrong-dtype", "2GiB-header"],
)
def test_a_zip_bomb_is_refused_before_memory_is_used(saved, tmp_path, name, shape, dtype, reason):
    _, good = saved
    path = tmp_path / "bomb.npz"
    write_bomb(path, good, name, shape, dtype)
    started = time.process_time()  # CPU time: the work done, whatever else the machine runs
    refused_within_memory(path, reason)
    assert time.process_time() - started < 1


def test_a_huge_sparse_file_is_refused_by_its_size(tmp_path):
    path = tmp_path / "sparse.npz"
    with open(path, "wb") as f:
        f.write(b"PK\x03\x04")
        f.truncate(3 << 30)
    text = refused_within_memory(path, "3221225472 bytes, larger than a knowledge base of this setup can be (")
    assert text.endswith(" bytes)")


def zip_with_a_directory_of(path: Path, size: int) -> Path:
    """A sparse file whose zip end record says its directory is ``size`` bytes."""
    with open(path, "wb") as f:
        f.write(b"PK\x03\x04")
        f.truncate(size)
        f.seek(size)
        f.write(struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 1, 1, size, 0, 0))
    return path


def test_a_large_zip_directory_is_refused_unread(tmp_path):
    """zipfile would read a directory of 200 MB into memory before listing it."""
    refused_within_memory(zip_with_a_directory_of(tmp_path / "directory.npz", 200 << 20), "not a PushLab knowledge base")


@pytest.mark.parametrize(
    "text",
    [
        "[" * 30_000 + "]" * 30_000,
        '{"format": "pushlab-knowledge", "version": 1, "meaning": ' + "[" * 30_000 + "]" * 30_000 + "}",
        '{"format": "pushlab-knowledge", "version": 1, "steps": 1' + "0" * 5000 + "}",
        " " * 70_000 + "{}",
    ],
    ids=["deep-list", "deep-meaning", "5000-digit-number", "over-64kB"],
)
def test_a_header_too_deep_or_too_large_is_refused(saved, tmp_path, text):
    _, good = saved
    path = tmp_path / "header.npz"
    np.savez(path, **{**npz_arrays(good), "header": np.frombuffer(text.encode(), dtype=np.uint8)})
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "not a PushLab knowledge base")


def test_a_setup_nested_deep_is_refused_in_one_line(saved, tmp_path):
    _, good = saved
    path = tmp_path / "header.npz"
    deep = json.loads("[" * 900 + "]" * 900)
    np.savez(path, **with_header(npz_arrays(good), meaning={"state": deep}))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state)


def test_an_unknown_member_is_refused(saved, tmp_path):
    _, good = saved
    path = tmp_path / "extra.npz"
    np.savez(path, **npz_arrays(good), notes=np.zeros(3))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "not a PushLab knowledge base")


def test_more_tables_than_the_learner_has_are_refused(saved, tmp_path):
    _, good = saved
    arrays = npz_arrays(good)
    path = tmp_path / "four.npz"
    np.savez(path, **arrays, table3_states=arrays["table0_states"], table3_values=arrays["table0_values"])
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "holds 4 tables, expected 3")


def test_data_after_an_array_is_refused(saved, tmp_path):
    _, good = saved
    path = tmp_path / "trailing.npz"
    with zipfile.ZipFile(path, "w") as archive:
        for key, array in npz_arrays(good).items():
            archive.writestr(f"{key}.npy", npy_bytes(array) + (b"\0" * 64 if key == "table1_values" else b""))
    assert_refused(path, trained("sequential", script_seed=4), TINY.state, "corrupt or truncated knowledge base")


# --- saving --------------------------------------------------------------------------------


def test_save_into_a_missing_folder_fails_clearly(tmp_path):
    path = tmp_path / "no" / "such" / "kb.npz"
    text = one_line_error(lambda: save_knowledge(path, trained("sequential"), TINY.state))
    assert text == f"{path}: the folder {path.parent} does not exist"
    assert not (tmp_path / "no").exists()


def test_save_over_a_folder_fails_clearly_and_leaves_no_temp(tmp_path):
    target = tmp_path / "kb.npz"
    target.mkdir()
    text = one_line_error(lambda: save_knowledge(target, trained("sequential"), TINY.state))
    assert text == f"{target}: is a folder, not a file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kb.npz"]


def test_save_replaces_the_old_version_and_removes_stale_temps(tmp_path):
    path = tmp_path / "kb.npz"
    first, second = trained("sequential", script_seed=1), trained("sequential", script_seed=2, steps=350)
    save_knowledge(path, first, TINY.state)
    stale = [tmp_path / ".kb.npz.abc123.tmp", tmp_path / ".kb.npz.zzz.tmp"]
    for p in stale:
        p.write_bytes(b"half a save")
    unrelated = [tmp_path / ".other.npz.abc.tmp", tmp_path / "kb.npz.tmp", tmp_path / "notes.txt"]
    for p in unrelated:
        p.write_bytes(b"keep me")
    save_knowledge(path, second, TINY.state)
    assert temp_files(tmp_path, "kb.npz") == []
    assert all(p.exists() for p in unrelated)
    reloaded = new_learner("sequential")
    load_knowledge(path, reloaded, TINY.state)
    assert snapshot(reloaded) == snapshot(second)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600)])
def test_a_saved_knowledge_base_follows_the_umask(tmp_path, mask, mode):
    path = tmp_path / "kb.npz"
    previous = os.umask(mask)
    try:
        save_knowledge(path, trained("sequential"), TINY.state)
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == mode


def test_a_full_disk_keeps_the_old_version(tmp_path, monkeypatch):
    path = tmp_path / "kb.npz"
    old = trained("sequential", script_seed=1)
    save_knowledge(path, old, TINY.state)

    def no_space(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("pushlab.core.files.os.fsync", no_space)
    assert one_line_error(lambda: save_knowledge(path, trained("sequential", script_seed=2), TINY.state)) == f"{path}: no space left on device"
    monkeypatch.undo()
    assert temp_files(tmp_path, "kb.npz") == []
    reloaded = new_learner("sequential")
    load_knowledge(path, reloaded, TINY.state)
    assert snapshot(reloaded) == snapshot(old)


def test_stale_temps_of_a_name_with_glob_characters_are_removed(tmp_path):
    path = tmp_path / "kb[1].npz"
    stale = tmp_path / ".kb[1].npz.abc123.tmp"
    stale.write_bytes(b"half a save")
    other = tmp_path / ".kb1.npz.abc123.tmp"  # belongs to kb1.npz, not to kb[1].npz
    other.write_bytes(b"keep me")
    save_knowledge(path, trained("sequential"), TINY.state)
    assert not stale.exists()
    assert other.exists()


@pytest.mark.parametrize("exit_exception", [SystemExit(143), KeyboardInterrupt()], ids=["SystemExit", "KeyboardInterrupt"])
def test_exit_while_writing_a_table_propagates_and_leaves_no_temp(tmp_path, monkeypatch, exit_exception):
    """What a SIGTERM handler calling sys.exit (or Ctrl-C) does when it fires while a table is written."""
    path = tmp_path / "kb.npz"
    old = trained("sequential", script_seed=1)
    save_knowledge(path, old, TINY.state)
    real_write = np.lib.format.write_array
    calls = []

    def write_then_exit(fp, array, *args, **kwargs):
        calls.append(array.shape)
        if len(calls) == 3:
            fp.write(b"\0" * 1000)  # part of the table is in the temp file
            raise exit_exception
        return real_write(fp, array, *args, **kwargs)

    monkeypatch.setattr(np.lib.format, "write_array", write_then_exit)
    with pytest.raises(type(exit_exception)):
        save_knowledge(path, trained("sequential", script_seed=2), TINY.state)
    assert len(calls) == 3
    monkeypatch.undo()
    assert temp_files(tmp_path, "kb.npz") == []
    reloaded = new_learner("sequential")
    load_knowledge(path, reloaded, TINY.state)
    assert snapshot(reloaded) == snapshot(old)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the abandoned ZipFile
def test_a_signal_during_a_save_takes_effect_after_it(tmp_path, monkeypatch):
    """SIGTERM (handler: sys.exit(143), as in the CLI) sent in the middle of writing the archive
    is held back until the new file is in place: then the program exits cleanly, no temp left."""
    path = tmp_path / "kb.npz"
    save_knowledge(path, trained("sequential", script_seed=1), TINY.state)
    newer = trained("sequential", script_seed=2)
    real_savez = np.savez_compressed

    def savez_with_signal(file, **arrays):
        os.kill(os.getpid(), signal.SIGTERM)  # arrives while the archive is being written
        real_savez(file, **arrays)

    previous = signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(143))
    monkeypatch.setattr("pushlab.core.knowledge.np.savez_compressed", savez_with_signal)
    try:
        with pytest.raises(SystemExit) as exit_info:
            save_knowledge(path, newer, TINY.state)
    finally:
        signal.signal(signal.SIGTERM, previous)
        monkeypatch.undo()
    assert exit_info.value.code == 143
    assert temp_files(tmp_path, "kb.npz") == []
    reloaded = new_learner("sequential")
    load_knowledge(path, reloaded, TINY.state)
    assert snapshot(reloaded) == snapshot(newer)


# --- atomic saves under SIGKILL and SIGTERM -------------------------------------------------

CHILD = textwrap.dedent(
    """
    import itertools, signal, sys
    from pathlib import Path

    import numpy as np

    from pushlab.core.actions import ActionSet
    from pushlab.core.config import load_config
    from pushlab.core.knowledge import load_knowledge, save_knowledge
    from pushlab.core.qlearning import make_learner
    from pushlab.core.team import RobotSpec

    mode, config_path, target, ready, a_path, b_path, at_signal = sys.argv[1:]
    target = Path(target)
    if mode == "term":
        def on_term(signum, frame):
            # Evidence for the test: was a save still in progress when the handler ran?
            Path(at_signal).write_text(str(len(list(target.parent.glob("." + target.name + ".*.tmp")))))
            sys.exit(143)
        signal.signal(signal.SIGTERM, on_term)
    config = load_config(config_path)
    robots = (RobotSpec("r1", "mobile", True), RobotSpec("r2", "arm", False))
    learners = []
    for source in (a_path, b_path):
        learner = make_learner(config.learning, ActionSet(config.actions, 120, 80), robots, np.random.default_rng(0))
        load_knowledge(source, learner, config.state)
        learners.append(learner)
    save_knowledge(target, learners[0], config.state)
    Path(ready).write_text("ready")
    for learner in itertools.cycle(learners[::-1]):
        save_knowledge(target, learner, config.state)
    """
)

KILL_ROBOTS = ROBOTS[:2]


def big_learner(n_states: int, reward: float, steps: int):
    """A sequential learner that has visited ``n_states`` states (a save takes several ms)."""
    learner = new_learner("sequential", robots=KILL_ROBOTS)
    states = np.random.default_rng(11).choice(TINY.state.n_states, size=n_states, replace=False).tolist()
    joints = make_script("sequential", steps=50, robots=KILL_ROBOTS)
    for k in range(steps):
        joint = joints[k % len(joints)][1]
        learner.update(states[k % n_states], joint, reward + 0.001 * k, states[(k + 1) % n_states], False)
        learner.end_step()
    return learner


@pytest.fixture(scope="module")
def two_versions(tmp_path_factory):
    folder = tmp_path_factory.mktemp("versions")
    config = folder / "tiny-core.yaml"
    config.write_text(TINY_TEXT, encoding="utf-8")
    a, b = big_learner(4000, 1.0, 4000), big_learner(4000, -2.0, 4321)
    paths = folder / "a.npz", folder / "b.npz"
    save_knowledge(paths[0], a, TINY.state)
    started = time.perf_counter()
    save_knowledge(paths[1], b, TINY.state)
    save_s = time.perf_counter() - started  # how long the child's saves take, about
    with zipfile.ZipFile(paths[0]) as archive:  # deflated on disk; deflating 3 MB takes a save some ms
        assert sum(info.file_size for info in archive.infolist()) > 3_000_000
    return {"config": config, "paths": paths, "snapshots": {a.steps: snapshot(a), b.steps: snapshot(b)}, "save_s": save_s}


def start_child(tmp_path, mode, target, versions, iteration):
    script = tmp_path / "child.py"
    if not script.exists():
        script.write_text(CHILD)
    ready, at_signal = tmp_path / f"ready{iteration}", tmp_path / f"signal{iteration}"
    log = open(tmp_path / f"child{iteration}.log", "wb")
    args = [sys.executable, str(script), mode, str(versions["config"]), str(target), str(ready), *map(str, versions["paths"]), str(at_signal)]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    log.close()
    deadline = time.monotonic() + 30
    while not ready.exists():
        if proc.poll() is not None:
            pytest.fail(f"child exited with {proc.returncode}: {(tmp_path / f'child{iteration}.log').read_text()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("child never reported ready")
        time.sleep(0.005)
    return proc, at_signal


def version_on_disk(target, versions) -> int:
    """The steps of the version in ``target``, after checking it equals that version exactly."""
    learner = new_learner("sequential", robots=KILL_ROBOTS)
    load_knowledge(target, learner, TINY.state)
    assert learner.steps in versions["snapshots"], learner.steps
    assert snapshot(learner) == versions["snapshots"][learner.steps]
    return learner.steps


@pytest.mark.slow
def test_sigkill_mid_save_leaves_a_complete_old_or_new_version(tmp_path, two_versions):
    target = tmp_path / "kb.npz"
    delays = random.Random(20240607)
    seen, kills_mid_save, left_behind = set(), 0, []
    for iteration in range(32):
        proc, _ = start_child(tmp_path, "loop", target, two_versions, iteration)
        # The previous child's leftovers are gone once this child has saved once.
        assert not any(p.exists() for p in left_behind)
        # A random moment within the child's first few saves to kill at, not a wait for state.
        time.sleep(delays.uniform(0.0, 4 * two_versions["save_s"]))
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
        seen.add(version_on_disk(target, two_versions))
        left_behind = temp_files(tmp_path, "kb.npz")
        kills_mid_save += bool(left_behind)
    assert seen == set(two_versions["snapshots"])
    assert kills_mid_save >= 8, f"only {kills_mid_save} of 32 kills hit a save in progress"

    survivor = new_learner("sequential", robots=KILL_ROBOTS)
    load_knowledge(two_versions["paths"][0], survivor, TINY.state)
    save_knowledge(target, survivor, TINY.state)
    assert temp_files(tmp_path, "kb.npz") == []
    assert version_on_disk(target, two_versions) == survivor.steps


@pytest.mark.slow
def test_sigterm_mid_save_leaves_no_temp_file(tmp_path, two_versions):
    target = tmp_path / "kb.npz"
    delays = random.Random(7)
    for iteration in range(12):
        proc, at_signal = start_child(tmp_path, "term", target, two_versions, iteration)
        deadline = time.monotonic() + 30
        while not temp_files(tmp_path, "kb.npz"):  # a save has begun
            assert time.monotonic() < deadline, "the child never started a save"
            time.sleep(0.0005)
        time.sleep(delays.uniform(0.0, 0.5 * two_versions["save_s"]))  # a random moment within the save, not a wait for state
        proc.send_signal(signal.SIGTERM)
        status = proc.wait(timeout=30)
        log = (tmp_path / f"child{iteration}.log").read_text()
        assert temp_files(tmp_path, "kb.npz") == []
        assert status == 143, f"SIGTERM did not end the child through sys.exit(143): status {status}, output:\n{log}"
        # The signal came while a save was writing; it was handled only once the save was done.
        assert int(at_signal.read_text()) == 0
        version_on_disk(target, two_versions)
