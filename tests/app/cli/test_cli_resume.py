"""Checkpoints and --resume of `pushlab run` and `pushlab train`: a run killed with SIGKILL
keeps its checkpointed rounds and, resumed, ends with an uninterrupted run's rounds.csv; what
--resume refuses; an output that cannot be written does not cost the others."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pushlab.app.cli import main
from pushlab.app.cli.checkpoints import CheckpointClock
from pushlab.robots import rounds as rounds_module
from pushlab.robots.recording import Recorder
from tests.app.cli.test_cli import ROOT, TINY, assert_usage_error, run

CAP = 60  # steps a round at most: a round takes a tenth of a second or so
ROUNDS = 6

# The CLI with every round followed by 0.3 s of sleep, which changes nothing the round
# computes: the test kills it after its first checkpoint with seconds of rounds still to come.
SLOW_ROUNDS = """
import sys, time
from pushlab.robots import lab
finished = lab.Lab.run
def run(self):
    result = finished(self)
    time.sleep(0.3)
    return result
lab.Lab.run = run
from pushlab.app.cli import main
sys.exit(main())
"""


@pytest.fixture(scope="module")
def quick_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("config") / "quick.yaml"
    path.write_text(TINY.read_text().replace("step_cap: 5000", f"step_cap: {CAP}"))
    return path


def rounds_args(command: str, config: Path, out: Path, *extra: str) -> list[str]:
    return ["--config", str(config), command, "--scenario", "open", "--rounds", str(ROUNDS), "--seed", "5", "--out", str(out), *extra]


@pytest.fixture(scope="module")
def uninterrupted(quick_config, tmp_path_factory):
    """command -> the folder of an uninterrupted run of it."""
    folders = {}
    for command in ("train", "run"):
        out = tmp_path_factory.mktemp("uninterrupted") / command
        result = run(*rounds_args(command, quick_config, out))
        assert result.returncode == 0, result.stderr
        folders[command] = out
    return folders


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def tables(out: Path) -> dict[str, np.ndarray]:
    with np.load(out / "knowledge.npz") as archive:
        return {name: archive[name] for name in archive.files if name != "header"}


def header(out: Path) -> dict:
    with np.load(out / "knowledge.npz") as archive:
        return json.loads(bytes(archive["header"]))


def kill_after_checkpoint(args: list[str], out: Path, rounds: int) -> None:
    """Run the CLI (rounds slowed down) and SIGKILL it once its checkpoint shows ``rounds`` rounds."""
    process = subprocess.Popen([sys.executable, "-c", SLOW_ROUNDS, *args], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process.poll() is None:
            try:
                if summary(out)["rounds"] >= rounds:
                    break
            except (FileNotFoundError, ValueError):  # not written yet (a write is atomic: never half a file)
                pass
            time.sleep(0.02)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL, "the run ended before it could be killed"


@pytest.mark.parametrize("command", ["train", "run"])
def test_a_run_killed_after_a_checkpoint_and_resumed_ends_as_an_uninterrupted_one(command, quick_config, uninterrupted, tmp_path):
    out = tmp_path / "killed"
    kill_after_checkpoint(rounds_args(command, quick_config, out, "--checkpoint-every", "2"), out, 2)
    kept = summary(out)
    assert kept["complete"] is False and kept["rounds"] in (2, 4) and kept["rounds_planned"] == ROUNDS
    assert (out / "rounds.csv").read_text().splitlines()[1:] == (uninterrupted[command] / "rounds.csv").read_text().splitlines()[1 : kept["rounds"] + 1]
    if command == "train":  # the checkpoint's tables learned exactly its rounds
        assert header(out)["steps"] == sum(int(line.split(",")[1]) for line in (out / "rounds.csv").read_text().splitlines()[1:])
    result = run(command, "--out", str(out), "--resume")  # no --config, --scenario, --seed, --rounds: the run's own
    assert result.returncode == 0, result.stderr
    assert (out / "rounds.csv").read_bytes() == (uninterrupted[command] / "rounds.csv").read_bytes()
    assert (out / "injections.csv").read_bytes() == (uninterrupted[command] / "injections.csv").read_bytes()
    resumed, whole = summary(out), summary(uninterrupted[command])
    assert resumed.pop("resumed") == [kept["rounds"]]
    began, _ = resumed["provenance"].pop("command"), whole["provenance"].pop("command")
    assert began.endswith(f"--out {out} --checkpoint-every 2")  # the command that began the run, not the resume
    assert resumed == whole and resumed["complete"] is True and "resume" not in resumed
    if command == "train":
        assert {k: v.tobytes() for k, v in tables(out).items()} == {k: v.tobytes() for k, v in tables(uninterrupted[command]).items()}
        assert {k: header(out)[k] for k in ("tau", "steps")} == {k: header(uninterrupted[command])[k] for k in ("tau", "steps")}


def interrupted_after(monkeypatch, finished: int) -> None:
    """Make the next rounds stop with Ctrl-C (KeyboardInterrupt) after ``finished`` rounds."""
    play = rounds_module.play_rounds

    def play_until(plan, *, continuous):
        for i, item in enumerate(play(plan, continuous=continuous)):
            if i == finished:
                raise KeyboardInterrupt
            yield item

    monkeypatch.setattr(rounds_module, "play_rounds", play_until)


def test_ctrl_c_keeps_the_finished_rounds_and_they_resume_to_the_uninterrupted_run(quick_config, uninterrupted, tmp_path, monkeypatch):
    out = tmp_path / "stopped"
    with monkeypatch.context() as patch:
        interrupted_after(patch, 3)
        assert main(rounds_args("train", quick_config, out)) == 130
    assert summary(out)["rounds"] == 3 and summary(out)["complete"] is False
    assert header(out)["steps"] == 3 * CAP  # the tables of the finished rounds, not of the one cut short
    assert main(["train", "--out", str(out), "--resume", "--checkpoint-every", "1"]) == 0
    assert (out / "rounds.csv").read_bytes() == (uninterrupted["train"] / "rounds.csv").read_bytes()
    assert summary(out)["reward"] == summary(uninterrupted["train"])["reward"]  # unrounded: the rewards kept in full


@pytest.fixture
def stopped(quick_config, tmp_path, monkeypatch):
    """A train folder interrupted after 2 of its rounds."""
    out = tmp_path / "stopped"
    with monkeypatch.context() as patch:
        interrupted_after(patch, 2)
        assert main(rounds_args("train", quick_config, out)) == 130
    return out


def one_line(capsys, code: int, *fragments: str) -> str:
    assert code == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.splitlines()) == 1, captured
    line = captured.err.strip()
    assert line.startswith("error: ") and all(fragment in line for fragment in fragments), line
    return line


@pytest.mark.parametrize(
    "extra, fragments",
    [
        (["--seed", "6"], ["--seed 6: the run in", "has 5; leave it out"]),
        (["--rounds", "7"], ["--rounds 7: the run in", f"has {ROUNDS}"]),
        (["--algorithm", "single"], ["--algorithm single:", "has sequential"]),
        (["--scenario", "paper-8b"], ["--scenario ", "is not the file the run in", "began with"]),
        (["--set", "learning.tau0=0.5"], ["--set learning.tau0=0.5: the run in", "was given no --set"]),
        (["--config", str(TINY)], ["--config ", "is not the file"]),
        (["--force"], ["--resume and --force"]),
        (["--record", "r.npz"], ["--record r.npz: not with --resume"]),
        (["--inject", "passage-narrowed"], ["--inject passage-narrowed: the run in", "began without --inject"]),
    ],
)  # fmt: skip
def test_resume_refuses_what_contradicts_the_run(stopped, capsys, extra, fragments):
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in stopped.iterdir()}
    one_line(capsys, main(["train", "--out", str(stopped), "--resume", *extra]), *fragments)
    assert {p.name: p.read_bytes() for p in stopped.iterdir()} == before


def test_resume_refuses_a_folder_without_a_run_to_continue(stopped, quick_config, tmp_path, capsys):
    capsys.readouterr()
    one_line(capsys, main(["train", "--out", str(tmp_path / "empty"), "--resume"]), "holds no run to continue (no summary.json)")
    one_line(capsys, main(["run", "--out", str(stopped), "--resume"]), "holds a `pushlab train` run; continue it with pushlab train --resume")
    (stopped / "knowledge.npz").unlink()
    one_line(capsys, main(["train", "--out", str(stopped), "--resume"]), "holds no knowledge.npz")
    whole = tmp_path / "whole"
    assert main(rounds_args("run", quick_config, whole, "--rounds", "1")) == 0
    capsys.readouterr()
    one_line(capsys, main(["run", "--out", str(whole), "--resume"]), "is complete (1 of 1 rounds); nothing to continue")
    one_line(capsys, main(["run", "--out", str(tmp_path / "new")]), "--scenario is required (unless --resume")


def test_resume_refuses_a_config_changed_since_the_run_began(quick_config, tmp_path, monkeypatch, capsys):
    config, out = tmp_path / "mine.yaml", tmp_path / "stopped"
    config.write_bytes(quick_config.read_bytes())
    with monkeypatch.context() as patch:
        interrupted_after(patch, 1)
        assert main(rounds_args("run", config, out)) == 130
    config.write_text(config.read_text().replace(f"step_cap: {CAP}", "step_cap: 61"))
    capsys.readouterr()
    one_line(capsys, main(["run", "--out", str(out), "--resume"]), f"--resume: {config} has changed since the run in", "SHA-256")
    rows = (out / "rounds.csv").read_text().splitlines()
    (out / "rounds.csv").write_text("\n".join(rows[:-1]) + "\n")  # a round lost: the files disagree
    config.write_bytes(quick_config.read_bytes())
    one_line(capsys, main(["run", "--out", str(out), "--resume"]), "rounds.csv does not match its summary.json")


def test_a_record_file_that_cannot_be_written_keeps_the_results(quick_config, tmp_path, monkeypatch, capsys):
    """The --record file's folder is gone when the run ends: the results and the knowledge
    base are written all the same, the recording's failure is one line, and the exit status 2."""
    folder, out = tmp_path / "recordings", tmp_path / "out"
    folder.mkdir()
    content = Recorder.content

    def folder_gone(self, *args):
        folder.rmdir()
        return content(self, *args)

    monkeypatch.setattr(Recorder, "content", folder_gone)
    code = main(["--config", str(quick_config), "train", "--scenario", "open", "--out", str(out), "--record", str(folder / "r.npz")])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.splitlines()[-1] == f"error: --record {folder / 'r.npz'}: the folder {folder} does not exist"
    assert sorted(p.name for p in out.iterdir()) == ["injections.csv", "knowledge.npz", "rounds.csv", "summary.json"]
    assert summary(out)["complete"] is True and f"knowledge base in {out / 'knowledge.npz'}" in captured.out


def test_the_checkpoint_clock():
    now = [0.0]
    clock = CheckpointClock(3, 60.0, clock=lambda: now[0])
    assert [clock.round_finished() for _ in range(7)] == [False, False, True, False, False, True, False]
    now[0] = 59.0
    assert clock.round_finished() is False  # the 2nd round since, 59 s after
    now[0] = 60.0
    assert clock.round_finished() is True  # 60 s after the last checkpoint
    now[0] = 200.0
    assert clock.round_finished() is True


def test_checkpoint_flags_are_checked(quick_config, tmp_path):
    assert_usage_error(run(*rounds_args("run", quick_config, tmp_path / "a", "--checkpoint-every", "0")), "--checkpoint-every", "at least 1")
    assert_usage_error(run(*rounds_args("run", quick_config, tmp_path / "a", "--checkpoint-seconds", "0.5")), "--checkpoint-seconds", "in [1, 86400]")
