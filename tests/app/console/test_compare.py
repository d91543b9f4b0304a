"""Compare mode's pair of labs: two labs in lockstep, each as it would run alone, every command in both."""

from __future__ import annotations

import numpy as np
import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console.compare import PairedLabs, counterpart
from pushlab.app.console.live import LiveLab
from pushlab.core.knowledge import SHIPPED
from pushlab.robots.recording import load_recording
from pushlab.robots.scenario import load_scenario
from tests.robots.simtools import with_rounds

CAP = 30
SEED = 5


@pytest.fixture(scope="module")
def config(tiny_config):
    return with_rounds(tiny_config, step_cap=CAP)


def options(tmp_path, scenario="open"):
    return {"scenario_name": scenario, "scenarios": (scenario,), "seed": SEED, "knowledge_dir": tmp_path / "kb"}


def boxes(lab: LiveLab) -> tuple:
    return (lab.round, len(lab.lab.learning.records), tuple(np.round(lab.lab.plant.world.box_pose(), 9)))


def test_each_lab_runs_as_it_would_alone(config, tmp_path):
    pair = PairedLabs(config, load_scenario("open"), **options(tmp_path))
    alone = {a: LiveLab(config, load_scenario("open"), algorithm=a, **options(tmp_path)) for a in ("sequential", "single")}
    for _ in range(2 * CAP + 5):  # past the end of the first rounds
        pair.step()
        for runner in alone.values():
            runner.step()
    assert (pair.first.algorithm, pair.partner.algorithm) == ("sequential", "single")
    assert boxes(pair.first) == boxes(alone["sequential"]) and boxes(pair.partner) == boxes(alone["single"])
    assert pair.first.rounds.so_far == alone["sequential"].rounds.so_far and pair.partner.rounds.so_far == alone["single"].rounds.so_far
    first, second = (s.algorithm for s in pair.snapshots())
    assert (first, second) == ("sequential", "single")


def test_a_dropped_obstacle_is_in_both_labs_from_the_same_step(config, tmp_path):
    pair = PairedLabs(config, load_scenario("open"), **options(tmp_path))
    for _ in range(7):
        pair.step()
    pair.apply(cmd.AddObstacle(4, "removable", 700.0, 500.0, 20.0))
    assert pair.replies[-1].ok and len(pair.replies) == 1
    for lab in (pair.first, pair.partner):
        (block,) = lab.lab.plant.world.obstacles()
        assert (block.id, block.kind, round(block.x), round(block.y)) == (0, "removable", 700, 500)
    assert len(pair.first.lab.learning.records) == len(pair.partner.lab.learning.records) == 6  # the 7th ends when the 8th starts
    pair.apply(cmd.RemoveObstacle(4, 0))
    assert pair.first.lab.plant.world.obstacles() == () and pair.partner.lab.plant.world.obstacles() == ()
    (session,) = (tmp_path / "kb" / "sessions").iterdir()  # one record, a folder per lab
    assert session.name.endswith("-compare") and sorted(p.name for p in session.iterdir()) == ["sequential", "single"]
    for lab in ("sequential", "single"):
        lines = (session / lab / "injections.csv").read_text().splitlines()
        assert [line.split(",")[4] for line in lines[1:]] == ["add", "remove"]


def test_a_command_refused_by_the_first_lab_is_not_carried_out_in_the_second(config, tmp_path):
    pair = PairedLabs(config, load_scenario("open"), **options(tmp_path))
    bx, by, _ = pair.first.lab.plant.world.box_pose()
    pair.apply(cmd.AddObstacle(2, "fixed", bx, by, 10.0))
    assert [r.ok for r in pair.replies] == [False] and "overlap the box" in pair.replies[-1].text
    assert pair.partner.lab.plant.world.obstacles() == ()


def test_a_command_refused_by_the_second_lab_is_told(config, tmp_path):
    pair = PairedLabs(config, load_scenario("open"), **options(tmp_path))
    pair.partner.apply(cmd.AddObstacle(None, "fixed", 600.0, 300.0, 20.0))  # only the single lab has a post there
    pair.apply(cmd.AddObstacle(2, "fixed", 600.0, 300.0, 20.0))
    done, refused = pair.replies
    assert done.ok and not refused.ok and refused.client == 2
    assert refused.text.startswith("the single lab refused: it would overlap obstacle 0")


def test_the_algorithm_is_fixed_and_saves_are_one_file_per_lab(config, tmp_path):
    pair = PairedLabs(config, load_scenario("open"), **options(tmp_path))
    pair.apply(cmd.SetAlgorithm(1, "team"))
    assert not pair.replies[-1].ok and (pair.first.algorithm, pair.partner.algorithm) == ("sequential", "single")
    pair.step()
    pair.apply(cmd.SaveKnowledge(1, "class.npz"))
    assert sorted(p.name for p in (tmp_path / "kb").iterdir()) == ["class-sequential.npz", "class-single.npz"]
    pair.apply(cmd.LoadKnowledge(1, "class-sequential.npz"))  # a sequential file: the single lab refuses it
    assert pair.replies[-2].ok and pair.first.mode == cmd.EVALUATE and not pair.replies[-1].ok
    assert "the single lab refused" in pair.replies[-1].text and pair.partner.algorithm == "single"


def test_the_ready_trained_demos_load_in_pairs(paper_config, tmp_path):
    pair = PairedLabs(paper_config, load_scenario("paper-8b"), knowledge=SHIPPED / "paper-8b-sequential.npz", **options(tmp_path, "paper-8b"))
    assert (pair.first.mode, pair.partner.mode) == (cmd.EVALUATE, cmd.EVALUATE)
    assert (pair.first.knowledge.algorithm, pair.partner.knowledge.algorithm) == ("sequential", "single")
    assert counterpart("paper-8b-sequential", "sequential", "single") == "paper-8b-single"
    assert counterpart(SHIPPED / "paper-8b-sequential.npz", "sequential", "single") == str(SHIPPED / "paper-8b-single.npz")
    assert counterpart("mine-sequential.npz", "sequential", "single") == "mine-sequential.npz"  # not a demo: itself


def test_record_records_both_labs_each_in_its_folder_and_stopping_saves_both(config, tmp_path):
    pair = PairedLabs(config, load_scenario("open"), **options(tmp_path))
    pair.apply(cmd.SetRecording(1, True))
    for _ in range(6):
        pair.step()
    pair.close()
    (session,) = (tmp_path / "kb" / "sessions").iterdir()
    for lab in ("sequential", "single"):
        (recording,) = (session / lab).glob("recording-*.npz")
        header, arrays, _ = load_recording(recording)
        assert header["what_ran"]["algorithm"] == lab and len(arrays["step"]) == 5
