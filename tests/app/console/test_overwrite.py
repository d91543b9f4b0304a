"""The console's saves write over no file unasked: a save whose file exists in the knowledge
folder is refused, saying how to replace it, and changes nothing; a second press of the same
name by the same browser, within 10 s, replaces it. Compare mode checks both its files first."""

from __future__ import annotations

import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console import overwrite
from pushlab.app.console.compare import PairedLabs
from pushlab.app.console.overwrite import SecondPress
from pushlab.robots.scenario import load_scenario
from tests.app.console.test_console_security import Client, make_console, wait_for
from tests.app.console.test_runner import make_runner
from tests.robots.simtools import with_rounds

USERS_OWN = b"# a user's own file, written by hand\n"


@pytest.fixture(scope="module")
def config(tiny_config):
    return with_rounds(tiny_config, step_cap=25)


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_a_second_press_of_the_same_name_within_the_window_replaces():
    clock = Clock()
    presses = SecondPress(clock)
    assert not presses.replaces("floor.yaml")  # the first press
    clock.now = 0.2
    assert not presses.replaces("floor.yaml")  # a double click: the same press
    clock.now = 3.0
    assert presses.replaces("floor.yaml")  # pressed again after reading the notice
    clock.now = 4.0
    assert not presses.replaces("floor.yaml")  # replaced: the next press is a first one again
    clock.now = 4.0 + overwrite.CONFIRM_S + 0.1
    assert not presses.replaces("floor.yaml")  # too late: a first press again
    clock.now += 1.0
    assert not presses.replaces("other.yaml")  # another name confirms nothing
    clock.now += 1.0
    assert presses.replaces("other.yaml")


@pytest.mark.parametrize("save, name", [(cmd.SaveFloor, "floor-3.yaml"), (cmd.SaveKnowledge, "knowledge.npz")])
def test_a_save_over_an_existing_file_is_refused_unless_confirmed(config, tmp_path, save, name):
    runner = make_runner(config, tmp_path)
    path = tmp_path / "kb" / name
    path.parent.mkdir()
    path.write_bytes(USERS_OWN)
    reply = runner.apply(save(4, name))
    assert (reply.client, reply.ok) == (4, False)
    assert reply.text == f"{name} exists in the knowledge folder: press Save again within 10 s to replace it"
    assert path.read_bytes() == USERS_OWN and sorted(p.name for p in path.parent.iterdir()) == [name]
    reply = runner.apply(save(4, name, replace=True))
    assert reply.ok and str(path) in reply.text and path.read_bytes() != USERS_OWN
    snap = runner.live.build_snapshot()  # listed in its menu, as every save
    assert str(path) in snap.scenarios if save is cmd.SaveFloor else name in snap.knowledge_bases
    fresh = runner.apply(save(4, "fresh" + path.suffix))  # a new name needs no confirming
    assert fresh.ok and (path.parent / ("fresh" + path.suffix)).is_file()
    with pytest.raises(cmd.BadCommand, match="replace must be on or off, got 'yes'"):
        save(4, name, replace="yes")


def test_compare_mode_checks_both_files_before_writing_either_and_names_both(config, tmp_path):
    kb = tmp_path / "kb"
    pair = PairedLabs(config, load_scenario("open"), scenario_name="open", scenarios=("open",), seed=5, knowledge_dir=kb)
    kb.mkdir()
    (kb / "class-single.npz").write_bytes(USERS_OWN)
    reply = pair.apply(cmd.SaveKnowledge(2, "class.npz"))
    assert not reply.ok and reply.text == "class-single.npz exists in the knowledge folder: press Save again within 10 s to replace it"
    assert sorted(p.name for p in kb.iterdir()) == ["class-single.npz"] and (kb / "class-single.npz").read_bytes() == USERS_OWN
    reply = pair.apply(cmd.SaveKnowledge(2, "class.npz", replace=True))
    assert reply.ok and reply.text == f"saved {kb / 'class-sequential.npz'} and {kb / 'class-single.npz'}"
    assert [r.ok for r in pair.replies] == [False, True]  # one reply a press: the lab's own "saved" is in the one naming both
    assert (kb / "class-single.npz").read_bytes() != USERS_OWN
    reply = pair.apply(cmd.SaveKnowledge(2, "class.npz"))
    assert reply.text == "class-sequential.npz and class-single.npz exist in the knowledge folder: press Save again within 10 s to replace them"


def test_a_browser_replaces_a_floor_by_pressing_save_twice(tmp_path, monkeypatch):
    monkeypatch.setattr(overwrite, "DOUBLE_PRESS_S", 0.0)  # the test presses at once
    console = make_console(tmp_path)
    try:
        path = console.runner.live.knowledge_dir / "floor.yaml"
        path.parent.mkdir()
        path.write_bytes(USERS_OWN)
        operator = Client(console)
        operator.set(operator.panel.save_floor, True)
        (refused,) = wait_for(lambda: [t for t in operator.told if t[1] == "Refused"], "the refusal")
        assert refused[2] == "floor.yaml exists in the knowledge folder: press Save again within 10 s to replace it"
        assert path.read_bytes() == USERS_OWN
        operator.set(operator.panel.save_floor, True)
        (done,) = wait_for(lambda: [t for t in operator.told if t[1] == "Done"], "the save")
        assert done[2].startswith(f"saved {path}") and load_scenario(str(path)).name == "floor"
    finally:
        console.stop()
