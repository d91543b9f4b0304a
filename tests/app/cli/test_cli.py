"""The `pushlab` command line, run as a user runs it: in a subprocess, reading exit status and output."""

from __future__ import annotations

import copy
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "assets" / "configs" / "paper.yaml"
TINY = ROOT / "assets" / "configs" / "tiny.yaml"
PUSHLAB = Path(sys.executable).parent / "pushlab"


def run(*args: str, command: tuple[str, ...] = (sys.executable, "-m", "pushlab")) -> subprocess.CompletedProcess:
    return subprocess.run([*command, *args], cwd=ROOT, capture_output=True, text=True, timeout=60)


def assert_usage_error(result: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit 2, nothing on stdout, exactly one line on stderr starting with 'error:', no traceback."""
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stdout + result.stderr
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and result.stderr.endswith("\n"), result.stderr
    line = lines[0]
    assert line.startswith("error: "), line
    for fragment in fragments:
        assert fragment in line, f"{fragment!r} not in {line!r}"
    return line


@pytest.fixture
def bad_config(tmp_path) -> Path:
    data = copy.deepcopy(yaml.safe_load(PAPER.read_text(encoding="utf-8")))
    data["learning"]["epsilon"] = 1.7
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


@pytest.mark.parametrize("config", [PAPER, TINY], ids=["paper", "tiny"])
def test_check_config_of_a_good_file_prints_ok(config):
    result = run("check-config", str(config.relative_to(ROOT)))
    assert (result.returncode, result.stdout, result.stderr) == (0, "ok\n", "")


def test_check_config_of_a_bad_value(bad_config):
    line = assert_usage_error(run("check-config", str(bad_config)))
    assert line == f"error: {bad_config}: learning.epsilon: must be in (0, 1), got 1.7"


def test_check_config_of_an_unknown_nested_key(tmp_path):
    data = yaml.safe_load(PAPER.read_text(encoding="utf-8"))
    data["ga"]["populaton"] = 10
    path = tmp_path / "typo.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    assert_usage_error(run("check-config", str(path)), f"{path}: ga.populaton: unknown key")


def test_check_config_of_a_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    assert assert_usage_error(run("check-config", str(path))) == f"error: {path}: no such file"


def test_check_config_of_a_python_tag_does_not_run_it(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "tag.yaml"
    path.write_text(f'learning: !!python/object/apply:os.system ["touch {marker}"]\n', encoding="utf-8")
    assert_usage_error(run("check-config", str(path)), f"{path}: not valid YAML at line 1, column 11", "python/object/apply:os.system")
    assert not marker.exists()


def test_check_config_of_an_empty_file(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("", encoding="utf-8")
    assert assert_usage_error(run("check-config", str(path))) == f"error: {path}: the file is empty"


def test_check_config_of_a_folder(tmp_path):
    assert assert_usage_error(run("check-config", str(tmp_path))) == f"error: {tmp_path}: is a folder, not a file"


def test_check_config_of_non_utf8_bytes(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"# caf\xe9\n" + PAPER.read_bytes())
    assert assert_usage_error(run("check-config", str(path))) == f"error: {path}: not UTF-8 text"


@pytest.mark.parametrize("where", ["after", "before"])
def test_serve_with_a_bad_config_option(bad_config, where):
    args = ("serve", "--config", str(bad_config)) if where == "after" else ("--config", str(bad_config), "serve")
    line = assert_usage_error(run(*args))
    assert line == f"error: {bad_config}: learning.epsilon: must be in (0, 1), got 1.7"


@pytest.mark.parametrize("where", ["after", "before"])
def test_serve_with_a_missing_config_option(tmp_path, where):
    path = tmp_path / "nope.yaml"
    args = ("serve", "--config", str(path)) if where == "after" else ("--config", str(path), "serve")
    assert assert_usage_error(run(*args)) == f"error: {path}: no such file"


def serve_until_ready(*args: str) -> tuple[int, str, str]:
    """Start `pushlab serve` on a free port, wait for its address line, stop it with Ctrl-C."""
    process = subprocess.Popen(
        [sys.executable, "-m", "pushlab", *args, "--port", "0"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        seen = []
        for line in process.stdout:
            seen.append(line)
            if line.startswith("PushLab console: http://"):
                break
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    return process.returncode, "".join(seen) + out, err


def test_config_option_after_the_command_wins_over_one_before(bad_config):
    # The default must not overwrite a value given before the command, nor the other way round.
    assert_usage_error(run("--config", str(PAPER), "serve", "--config", str(bad_config)), "learning.epsilon")
    code, out, err = serve_until_ready("--config", str(bad_config), "serve", "--config", str(TINY))
    assert code == 0, err


def test_serve_with_the_default_config():
    code, out, err = serve_until_ready("serve")
    assert code == 0, err
    assert "paper-8b, sequential, train, seed 0" in out
    assert "Traceback" not in out + err


def test_serve_with_a_good_config_option():
    code, out, err = serve_until_ready("serve", "--config", str(TINY), "--scenario", "open")
    assert code == 0, err
    assert "(open, sequential, train, seed 0" in out


def test_unknown_command():
    assert_usage_error(run("frobnicate"), "frobnicate", "check-config", "serve")


@pytest.mark.parametrize(
    "args, fragment",
    [
        ((), "the following arguments are required: COMMAND"),
        (("check-config",), "the following arguments are required: FILE"),
        (("check-config", str(PAPER), "extra"), "unrecognized arguments: extra"),
        (("serve", "--no-such-option"), "unrecognized arguments: --no-such-option"),
        (("serve", "--config"), "argument --config: expected one argument"),
    ],
    ids=["no-command", "no-file", "extra-argument", "unknown-option", "config-without-value"],
)
def test_bad_command_lines(args, fragment):
    assert_usage_error(run(*args), fragment)


def test_help_exits_0():
    result = run("--help")
    assert result.returncode == 0 and result.stderr == ""
    assert "check-config" in result.stdout and "serve" in result.stdout and "--config" in result.stdout


def test_console_script_behaves_the_same(bad_config):
    assert PUSHLAB.is_file(), f"{PUSHLAB} is missing: run scripts/setup"
    ok = run("check-config", str(PAPER), command=(str(PUSHLAB),))
    assert (ok.returncode, ok.stdout, ok.stderr) == (0, "ok\n", "")
    bad = run("check-config", str(bad_config), command=(str(PUSHLAB),))
    assert assert_usage_error(bad) == f"error: {bad_config}: learning.epsilon: must be in (0, 1), got 1.7"
    assert assert_usage_error(run("serve", "--config", str(bad_config), command=(str(PUSHLAB),))) == assert_usage_error(
        run("serve", "--config", str(bad_config))
    )


@pytest.mark.parametrize(
    "args",
    [("scenarios",), ("--help",), ("--version",), ("run", "--scenario", "open", "--rounds", "1", "--out", "{tmp}/run")],
    ids=["scenarios", "help", "version", "run"],
)
def test_a_reader_that_goes_away_ends_the_command_quietly(tmp_path, args):
    """`pushlab scenarios | head -3`: the pipe's reader is gone before the command writes (it
    is closed at once here, so that the write surely finds it closed): exit 0, nothing said."""
    command = [sys.executable, "-m", "pushlab", "--config", str(TINY), *(a.replace("{tmp}", str(tmp_path)) for a in args)]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        process.stdout.close()
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 0, err
    assert "Error" not in err and "Traceback" not in err and "Exception" not in err, err
    if args[0] == "run":
        assert (tmp_path / "run" / "summary.json").is_file()  # the results were written before the line about them


@pytest.mark.parametrize("gif", [False, True], ids=["console", "gif"])
def test_replay_of_a_file_that_is_not_a_recording_says_how_to_make_one(tmp_path, gif):
    notes = tmp_path / "notes.txt"
    notes.write_text("not a recording\n")
    options = ("--gif", str(tmp_path / "out.gif")) if gif else ("--port", "0")
    line = assert_usage_error(run("replay", str(notes), *options))
    assert line == f"error: {notes} is not a PushLab recording: make one with pushlab run --record FILE or the console's Record button"
    assert not (tmp_path / "out.gif").exists()
