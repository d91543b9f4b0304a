"""`pushlab run` and `pushlab bench` in a subprocess: files written (also with --inject and --record), same seed same files, bad input."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import stat
import resource
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from pushlab.robots.recording import load_recording
from tests.app.cli.test_cli import TINY, assert_usage_error, run

# Short rounds keep these end-to-end runs quick: the tiny config with a small step cap.
CAP = 60


@pytest.fixture(scope="module")
def quick_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("config") / "quick.yaml"
    path.write_text(TINY.read_text().replace("step_cap: 5000", f"step_cap: {CAP}"))
    return path


def run_rounds(config, out, *extra):
    return run("--config", str(config), "run", "--scenario", "open", "--rounds", "2", "--seed", "5", "--out", str(out), *extra)


def test_run_writes_rounds_and_summary(quick_config, tmp_path):
    result = run_rounds(quick_config, tmp_path / "a")
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(open(tmp_path / "a" / "rounds.csv")))
    assert [r["round"] for r in rows] == ["0", "1"]
    assert all(1 <= int(r["steps"]) <= CAP and r["success"] in ("0", "1") for r in rows)
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["rounds"] == 2
    steps = [int(r["steps"]) for r in rows]
    assert summary["steps"]["mean"] == pytest.approx(sum(steps) / 2)
    assert summary["reward"]["mean"] == pytest.approx(sum(float(r["total_reward"]) for r in rows) / 2, abs=1e-5)
    assert summary["success_rate"] == sum(r["success"] == "1" for r in rows) / 2
    assert "2/2 rounds" in result.stderr and "Traceback" not in result.stderr


def test_same_seed_same_files(quick_config, tmp_path):
    for name in ("a", "b"):
        assert run_rounds(quick_config, tmp_path / name).returncode == 0
    assert (tmp_path / "a" / "rounds.csv").read_bytes() == (tmp_path / "b" / "rounds.csv").read_bytes()
    summaries = [json.loads((tmp_path / name / "summary.json").read_text()) for name in ("a", "b")]
    commands = [summary["provenance"].pop("command") for summary in summaries]
    assert summaries[0] == summaries[1] and commands[0].replace(" --out " + str(tmp_path / "a"), " --out " + str(tmp_path / "b")) == commands[1]
    assert run("--config", str(quick_config), "run", "--scenario", "open", "--rounds", "2", "--seed", "6",
               "--out", str(tmp_path / "c")).returncode == 0
    assert (tmp_path / "c" / "rounds.csv").read_bytes() != (tmp_path / "a" / "rounds.csv").read_bytes()


def test_run_refuses_to_overwrite_without_force(quick_config, tmp_path):
    assert run_rounds(quick_config, tmp_path).returncode == 0
    before = (tmp_path / "rounds.csv").read_bytes()
    assert_usage_error(run_rounds(quick_config, tmp_path), "already holds results", "--force")
    assert (tmp_path / "rounds.csv").read_bytes() == before
    assert run_rounds(quick_config, tmp_path, "--force").returncode == 0


def test_train_and_experiments_refuse_a_folder_holding_a_runs_results_without_force(quick_config, tmp_path):
    assert run_rounds(quick_config, tmp_path).returncode == 0
    before = contents(tmp_path)
    refusal = f"error: --out {tmp_path}: already holds results (rounds.csv, summary.json); use --force to overwrite"
    assert assert_usage_error(train(quick_config, tmp_path)) == refusal + ", or --resume to continue an unfinished run"
    inject = run("--config", str(quick_config), "experiment", "inject", "--schedule", "passage-narrowed", "--out", str(tmp_path))
    assert assert_usage_error(inject) == refusal  # experiments have no --resume
    assert contents(tmp_path) == before
    assert train(quick_config, tmp_path, "--force").returncode == 0
    assert (tmp_path / "knowledge.npz").is_file() and contents(tmp_path)["rounds.csv"] != before["rounds.csv"]


def test_run_refuses_a_folder_holding_what_train_left_without_force(quick_config, tmp_path):
    assert train(quick_config, tmp_path).returncode == 0
    line = assert_usage_error(run_rounds(quick_config, tmp_path))
    assert line == f"error: --out {tmp_path}: already holds a knowledge base and results (knowledge.npz, rounds.csv, summary.json); use --force to overwrite, or --resume to continue an unfinished run"


def test_run_takes_the_algorithm_from_the_knowledge_base_as_serve_does(tmp_path):
    """paper.yaml's algorithm is sequential; the shipped paper-8b-single holds single's tables."""
    out = tmp_path / "d"
    result = run("run", "--scenario", "paper-8b", "--kb", "paper-8b-single", "--rounds", "1", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("1 round on paper-8b, single (the knowledge base's): success ")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["algorithm"] == "single" and summary["provenance"]["knowledge"]["path"].endswith("paper-8b-single.npz")

    named = run("run", "--scenario", "paper-8b", "--kb", "paper-8b-single", "--algorithm", "single", "--rounds", "1", "--out", str(tmp_path / "e"))
    assert named.returncode == 0, named.stderr
    assert named.stdout.startswith("1 round on paper-8b, single: success ")
    assert (tmp_path / "e" / "rounds.csv").read_bytes() == (out / "rounds.csv").read_bytes()

    other = run("run", "--scenario", "paper-8b", "--kb", "paper-8b-single", "--algorithm", "sequential", "--out", str(tmp_path / "f"))
    line = assert_usage_error(other, "--algorithm sequential: ", "paper-8b-single.npz holds single's tables")
    assert line.endswith("; give --algorithm single, or leave it out") and not (tmp_path / "f").exists()


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--scenario", "nowhere", "--out", "x"], "unknown scenario 'nowhere'"),
        (["--scenario", "open", "--rounds", "0", "--out", "x"], "--rounds: must be at least 1, got 0"),
        (["--scenario", "open", "--rounds", "-3", "--out", "x"], "--rounds"),
        (["--scenario", "open", "--seed", "abc", "--out", "x"], "--seed: must be a whole number"),
        (["--scenario", "open", "--algorithm", "genetic", "--out", "x"], "--algorithm"),
        (["--scenario", "open", "--kb", "missing.npz", "--out", "x"], "--kb missing.npz: no such file"),
        (["--scenario", "open"], "--out"),
    ],
)
def test_run_bad_input(tmp_path, args, fragment):
    result = run("run", *[a if a != "x" else str(tmp_path / "out") for a in args])
    assert_usage_error(result, fragment)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind, reason", [("folder", "is a folder, not a file"), ("pipe", "is a named pipe, not a file")])
def test_run_refuses_a_knowledge_base_that_is_not_a_file(tmp_path, kind, reason):
    kb = tmp_path / "kb.npz"
    kb.mkdir() if kind == "folder" else os.mkfifo(kb)
    for command in ("run", "serve"):
        args = ["--scenario", "open", "--kb", str(kb)] + (["--out", str(tmp_path / "out")] if command == "run" else [])
        assert_usage_error(run(command, *args), f"--kb {kb}: {reason}")
    assert not (tmp_path / "out").exists()


def test_run_with_a_foreign_knowledge_base(tmp_path):
    foreign = tmp_path / "kb.npz"
    foreign.write_bytes(b"not a knowledge base")
    result = run("run", "--scenario", "open", "--kb", str(foreign), "--out", str(tmp_path / "out"))
    assert_usage_error(result, "kb.npz")


def test_bench_prints_the_figures_as_json():
    result = run("bench", "--json", "--seconds", "0.5")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert figures["scenario"] == "paper-8b"
    assert figures["decision_steps_per_s"] > 0 and figures["physics_frames_per_s"] > 0
    assert figures["physics_frames_per_step"] >= 18  # at least one push period (paper.yaml: 18 frames) per step
    # What a step costs against its bare physics, and where the time goes.
    assert figures["us_per_step"] == pytest.approx(1e6 / figures["decision_steps_per_s"])
    bare = figures["bare_physics_us_per_step"]
    assert bare == pytest.approx(1e6 / figures["physics_frames_per_s"] * figures["physics_frames_per_step"])
    assert figures["step_cost_over_bare_physics"] == pytest.approx(figures["us_per_step"] / bare)
    parts = figures["breakdown_us_per_step"]
    assert list(parts) == ["physics", "control", "encode", "decide", "ga", "bus", "other"]
    assert all(v >= 0 for v in parts.values()) and parts["physics"] > 0.5 * bare
    # The quasi-static floor's checks, as paper.yaml documents them.
    checks = figures["physics_checks"]
    assert list(checks) == ["rest_over_continuing", "dt_error", "force_error", "first_push_force_error", "lateral_force", "torque_error", "report_error"]
    assert checks["rest_over_continuing"] >= 0.9 and checks["report_error"] <= 0.02
    assert all(checks[key] <= 0.05 for key in list(checks)[1:])
    assert figures["physics_checks_within_aims"] is True and set(figures["physics_checks_worst_push"]) == set(checks)


# --- --inject and --record: what run writes besides its results -----------------------------------


def write_schedule(tmp_path, events, name="schedule.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"events": events}))
    return path


def test_the_cli_writes_injections_csv_and_refuses_a_bad_schedule_before_any_output(tmp_path):
    good = write_schedule(tmp_path, [{"round": 0, "step": 2, "action": "add", "kind": "removable", "shape": "square", "x": 600, "y": 400, "size": 20}])
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        done = run("run", "--config", str(TINY), "--set", "rounds.step_cap=30", "--scenario", "paper-8b", "--rounds", "2", "--inject", str(good), "--out", str(out))
        assert done.returncode == 0, done.stderr
        runs.append(out)
    logged = list(csv.DictReader((runs[0] / "injections.csv").open()))
    assert [(r["round"], r["step"], r["source"], r["accepted"]) for r in logged] == [("0", "2", "schedule", "1")]
    for name in ("rounds.csv", "injections.csv"):  # same seed, same schedule: same files
        assert (runs[0] / name).read_bytes() == (runs[1] / name).read_bytes()
    bad = write_schedule(tmp_path, [{"round": 5, "step": 2, "action": "remove", "id": 0}], "bad.yaml")
    line = assert_usage_error(run("run", "--config", str(TINY), "--scenario", "paper-8b", "--rounds", "2", "--inject", str(bad), "--out", str(tmp_path / "never")))
    assert line == f"error: {bad}: events[0].round: round 5 never comes: the run has rounds 0-1"
    assert not (tmp_path / "never").exists()


def test_the_cli_records_and_checks_where_before_the_run(tmp_path):
    out, path = tmp_path / "out", tmp_path / "run.npz"
    done = run("run", "--config", str(TINY), "--set", "rounds.step_cap=30", "--scenario", "open", "--rounds", "2", "--record", str(path), "--out", str(out))
    assert done.returncode == 0, done.stderr
    header, steps, _ = load_recording(path)
    assert header["what_ran"]["provenance"]["command"].endswith(f"--record {path} --out {out}")
    assert header["scenario"]["name"] == "open" and header["config"]["rounds"]["step_cap"] == 30 and len(steps["step"]) > 0
    line = assert_usage_error(run("run", "--config", str(TINY), "--scenario", "open", "--record", str(tmp_path / "no" / "r.npz"), "--out", str(tmp_path / "never")))
    assert "--record" in line and "does not exist" in line and not (tmp_path / "never").exists()


# --- bad input files: one `error:` line, exit 2, refused unread ------------------------------


def fifo(folder: Path) -> Path:
    path = folder / "pipe.yaml"
    os.mkfifo(path)
    return path


def cpu_seconds(*args: str) -> tuple[subprocess.CompletedProcess, float]:
    """The command's result and the CPU time it took (user + system): unlike the wall clock,
    not stretched by other work on the machine."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = run(*args)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return result, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


@pytest.mark.parametrize(
    "make, reason",
    [(fifo, "is a named pipe, not a file"), (lambda d: Path("/dev/zero"), "is a device, not a file")],
    ids=["fifo", "dev-zero"],
)
def test_check_config_refuses_what_is_not_a_regular_file_at_once(tmp_path, make, reason):
    path = make(tmp_path)
    assert assert_usage_error(run("check-config", str(path))) == f"error: {path}: {reason}"


@pytest.mark.parametrize(
    "make, reason",
    [(fifo, "is a named pipe, not a file"), (lambda d: Path("/dev/zero"), "is a device, not a file")],
    ids=["fifo", "dev-zero"],
)
def test_run_refuses_a_scenario_that_is_not_a_regular_file(tmp_path, make, reason):
    path = make(tmp_path)
    result = run("run", "--scenario", str(path), "--out", str(tmp_path / "out"))
    assert assert_usage_error(result) == f"error: {path}: {reason}"
    assert not (tmp_path / "out").exists()


def test_check_config_of_sixty_thousand_keys_is_refused_fast(tmp_path):
    path = tmp_path / "keys.yaml"
    path.write_text("".join(f"k{i}: {i}\n" for i in range(60_000)), encoding="utf-8")
    good, baseline = cpu_seconds("check-config", str(TINY))
    assert good.returncode == 0
    result, seconds = cpu_seconds("check-config", str(path))
    assert assert_usage_error(result) == f"error: {path}: not a config file: more than 10000 keys, values and list entries"
    # The start of Python and numpy aside, under 2 s of CPU (composing all 60,000 keys took 15 s).
    assert seconds < baseline + 2, (seconds, baseline)


def test_check_config_of_a_5000_digit_integer(tmp_path):
    path = tmp_path / "digits.yaml"
    path.write_text(TINY.read_text().replace("tau0: 0.99", "tau0: " + "9" * 5000), encoding="utf-8")
    assert "9" * 5000 in path.read_text()
    line = assert_usage_error(run("check-config", str(path)))
    assert line.startswith(f"error: {path}: not valid YAML at line ") and line.endswith(": an integer of more than 1000 characters")


@pytest.fixture(scope="module")
def trained_folder(quick_config, tmp_path_factory):
    """The folder of a two-round `train` on the quick config."""
    out = tmp_path_factory.mktemp("trained") / "out"
    result = run("--config", str(quick_config), "train", "--scenario", "open", "--rounds", "2", "--out", str(out))
    assert result.returncode == 0, result.stderr
    return out


def kb_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def with_header_text(arrays: dict, text: str) -> dict:
    return {**arrays, "header": np.frombuffer(text.encode(), dtype=np.uint8)}


def header_changed(arrays: dict, **changes) -> dict:
    header = {**json.loads(arrays["header"].tobytes().decode()), **changes}
    return with_header_text(arrays, json.dumps(header))


@pytest.mark.parametrize(
    "change, reason",
    [
        (lambda a: header_changed(a, steps=1e30), "invalid header (steps must be a whole number in [0, 2^53], got 1e+30)"),
        (lambda a: header_changed(a, steps=True), "invalid header (steps must be a whole number in [0, 2^53], got true)"),
        (lambda a: header_changed(a, tau=1e308), "invalid header (tau must be a number in (0, 1e+06], got 1e+308)"),
        (lambda a: with_header_text(a, "[" * 30_000 + "]" * 30_000), "not a PushLab knowledge base"),
        (lambda a: with_header_text(a, '{"steps": 1' + "0" * 5000 + "}"), "not a PushLab knowledge base"),
    ],
    ids=["steps-1e30", "steps-true", "tau-1e308", "deep-json", "5000-digit-json"],
)
def test_run_refuses_a_knowledge_base_with_a_bad_header(quick_config, trained_folder, tmp_path, change, reason):
    kb = tmp_path / "kb.npz"
    np.savez(kb, **change(kb_arrays(trained_folder / "knowledge.npz")))
    result = run("--config", str(quick_config), "run", "--scenario", "open", "--kb", str(kb), "--out", str(tmp_path / "out"))
    assert assert_usage_error(result) == f"error: {kb}: {reason}"
    assert not (tmp_path / "out").exists()


def test_run_refuses_a_zip_bomb_before_memory_is_used(quick_config, trained_folder, tmp_path):
    """A deflated member of a few hundred kB declaring 8 GiB of states; the child may not grow past 4 GiB."""
    kb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(kb, "w") as archive:
        for key, array in kb_arrays(trained_folder / "knowledge.npz").items():
            if key != "table0_states":
                archive.writestr(f"{key}.npy", npy_bytes(array))
        info = zipfile.ZipInfo("table0_states.npy")
        info.compress_type = zipfile.ZIP_DEFLATED
        with archive.open(info, "w", force_zip64=True) as member:
            np.lib.format.write_array_header_1_0(member, {"descr": "<i8", "fortran_order": False, "shape": (2**30,)})
            for _ in range(64):
                member.write(bytes(1 << 20))
    assert kb.stat().st_size < 1 << 20
    limited = f"import resource, sys; resource.setrlimit(resource.RLIMIT_AS, ({4 << 30}, {4 << 30})); from pushlab.app.cli import main; sys.exit(main())"
    result = run(
        "--config", str(quick_config), "run", "--scenario", "open", "--kb", str(kb), "--out", str(tmp_path / "out"),
        command=(sys.executable, "-c", limited),
    )  # fmt: skip
    assert_usage_error(result, f"{kb}: table 0 is damaged (more states than the state encoding has (")


def test_run_refuses_a_huge_sparse_knowledge_base(quick_config, tmp_path):
    kb = tmp_path / "sparse.npz"
    with open(kb, "wb") as f:
        f.truncate(3 << 30)
    result = run("--config", str(quick_config), "run", "--scenario", "open", "--kb", str(kb), "--out", str(tmp_path / "out"))
    assert_usage_error(result, f"{kb}: 3221225472 bytes, larger than a knowledge base of this setup can be (")


def npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


# --- outputs: written together, atomically, with the user's umask ---------------------------

OUTPUTS = ("injections.csv", "knowledge.npz", "rounds.csv", "summary.json")


def train(config, out: Path, *extra: str, command=(sys.executable, "-m", "pushlab")) -> subprocess.CompletedProcess:
    args = ("--config", str(config), "train", "--scenario", "open", "--rounds", "2", "--out", str(out), *extra)
    return run(*args, command=command)


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def assert_no_space(result: subprocess.CompletedProcess, path: Path) -> None:
    """Exit 2, the progress lines and then one error line naming ``path``."""
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert result.stdout == "" and "Traceback" not in result.stderr
    assert result.stderr.splitlines()[-1] == f"error: {path}: no space left on device"


# Runs the CLI with every fsync of a regular file failing as on a full disk.
FULL_DISK = """
import errno, os, stat, sys
real_fsync = os.fsync
def fsync(fd):
    if stat.S_ISREG(os.fstat(fd).st_mode):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    real_fsync(fd)
os.fsync = fsync
from pushlab.app.cli import main
sys.exit(main())
"""


def test_train_on_a_full_disk_keeps_the_previous_run(quick_config, tmp_path):
    out = tmp_path / "out"
    assert train(quick_config, out).returncode == 0
    previous = contents(out)
    assert sorted(previous) == sorted(OUTPUTS)
    assert_no_space(train(quick_config, out, "--seed", "3", "--force", command=(sys.executable, "-c", FULL_DISK)), out / "rounds.csv")
    assert contents(out) == previous  # no temporary file left either


def test_train_on_a_full_disk_leaves_nothing_partial(quick_config, tmp_path):
    out = tmp_path / "out"
    assert_no_space(train(quick_config, out, command=(sys.executable, "-c", FULL_DISK)), out / "rounds.csv")
    assert contents(out) == {}


@pytest.fixture
def small_disk(tmp_path):
    """A 256 kB tmpfs (needs root); skipped where it cannot be mounted."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def fill(disk: Path) -> None:
    """Write a file until the disk is full."""
    with open(disk / "filler", "wb", buffering=0) as f, contextlib.suppress(OSError):
        while True:
            f.write(bytes(4096))


def test_train_on_a_really_full_disk(quick_config, small_disk):
    out, fresh = small_disk / "out", small_disk / "fresh"
    assert train(quick_config, out).returncode == 0
    fresh.mkdir()
    previous = contents(out)
    fill(small_disk)
    assert_no_space(train(quick_config, out, "--seed", "3", "--force"), out / "rounds.csv")
    assert contents(out) == previous
    assert_no_space(train(quick_config, fresh), fresh / "rounds.csv")
    assert contents(fresh) == {}


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o027, 0o640)])
def test_train_outputs_follow_the_umask(quick_config, tmp_path, mask, mode):
    previous = os.umask(mask)
    try:
        assert train(quick_config, tmp_path / "out").returncode == 0
    finally:
        os.umask(previous)
    assert {name: stat.S_IMODE((tmp_path / "out" / name).stat().st_mode) for name in OUTPUTS} == dict.fromkeys(OUTPUTS, mode)


# --- kill -9 while train writes its results ------------------------------------------------------

# Runs the CLI on a slow disk: every fsync of a regular file takes 0.2 s, so writing the three
# outputs takes about 0.6 s instead of a few ms and a kill can land in the middle of it.
SLOW_DISK = """
import os, stat, sys, time
real_fsync = os.fsync
def fsync(fd):
    if stat.S_ISREG(os.fstat(fd).st_mode):
        time.sleep(0.2)
    real_fsync(fd)
os.fsync = fsync
from pushlab.app.cli import main
sys.exit(main())
"""
KILL_TRIES = 20


def one_run(config: Path, out: Path) -> dict:
    """The run ``out`` holds, checked for being one whole run: the three outputs (and maybe the
    hidden temporary file of a killed write, which the next write removes), the round file and
    the summary agree, and the knowledge base loads and learned those rounds."""
    from pushlab.robots.config import load_lab_config
    from pushlab.robots.lab import Lab, round_seed
    from pushlab.robots.scenario import load_scenario

    names = [p.name for p in out.iterdir()]
    assert sorted(name for name in names if not name.startswith(".")) == sorted(OUTPUTS)
    assert all(name.endswith(".tmp") for name in names if name.startswith(".")), names
    summary = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader(io.StringIO((out / "rounds.csv").read_text())))
    steps = [int(row["steps"]) for row in rows]
    assert len(rows) == summary["rounds"] and summary["steps"]["mean"] == pytest.approx(np.mean(steps))
    lab = Lab(load_lab_config(config), load_scenario("open"), round_seed(0, 0), knowledge=out / "knowledge.npz")
    assert lab.maker.learner.steps == sum(steps)  # the tables learned exactly these rounds
    return summary


@pytest.mark.slow
@pytest.mark.alone  # a kill between two of the moves, which another test's load can stretch, mixes two runs
def test_kill_9_while_train_writes_leaves_one_whole_run(quick_config, tmp_path):
    """20 runs, each killed at a random moment of its last half second or so: after the last
    round, while the outputs are written (the only time the folder changes; a kill earlier
    leaves it as it was, as the before-writing tries show too). Each time the folder holds the
    previous run or the new one, whole."""
    out, rng = tmp_path / "out", np.random.default_rng(0)
    assert train(quick_config, out).returncode == 0
    seeds = [one_run(quick_config, out)["seed"]]
    outcomes = {"previous run": 0, "new run": 0}
    for seed in range(1, KILL_TRIES + 1):
        previous = visible(out)
        process = subprocess.Popen(
            [sys.executable, "-c", SLOW_DISK, "--config", str(quick_config), "train", "--scenario", "open", "--rounds", "2",
             "--seed", str(seed), "--out", str(out), "--force"],
            cwd=Path(__file__).resolve().parents[3], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        for line in process.stderr:  # the progress line of the last round: the writing begins
            if " 2/2 rounds" in line:
                break
        time.sleep(rng.uniform(0.0, 1.0))
        process.kill()
        process.wait(timeout=60)
        process.stderr.close()
        summary = one_run(quick_config, out)
        if visible(out) == previous:
            outcomes["previous run"] += 1
        else:
            assert summary["seed"] == seed and summary["seed"] not in seeds
            outcomes["new run"] += 1
        seeds.append(summary["seed"])
    print(f"{KILL_TRIES} kills while train wrote its results: {outcomes}")
    assert outcomes["previous run"] >= 1 and outcomes["new run"] >= 1, outcomes  # the kills landed on both sides of the moves
    assert train(quick_config, out, "--force").returncode == 0
    assert sorted(contents(out)) == sorted(OUTPUTS)  # the killed writes' temporary files are gone


def visible(folder: Path) -> dict[str, bytes]:
    return {name: data for name, data in contents(folder).items() if not name.startswith(".")}
