"""`pushlab serve`'s bad input: one line, exit 2, before any server is left running; its address line."""

from __future__ import annotations

import ctypes
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from tests.app.cli.test_cli import ROOT, TINY, assert_usage_error, run, serve_until_ready


@pytest.fixture
def taken_port():
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        yield holder.getsockname()[1]


def test_a_taken_port_is_a_clear_error(taken_port):
    line = assert_usage_error(run("serve", "--config", str(TINY), "--port", str(taken_port)), f"port {taken_port}", "taken")
    assert "--port" in line


def test_bad_files_and_values(tmp_path):
    assert_usage_error(run("serve", "--scenario", "atlantis"), "unknown scenario 'atlantis'")
    assert_usage_error(run("serve", "--kb", str(tmp_path / "none.npz")), "no such file")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a knowledge base")
    assert_usage_error(run("serve", "--config", str(TINY), "--kb", str(junk)), str(junk))
    assert_usage_error(run("serve", "--port", "70000"), "--port", "70000")
    assert_usage_error(run("serve", "--port", "http"), "--port")
    assert_usage_error(run("serve", "--token", "abc"), "--token", "loopback")
    assert_usage_error(run("serve", "--seed", "-1"), "--seed")


def test_a_knowledge_base_of_another_setup_is_refused(tmp_path):
    out = tmp_path / "trained"
    result = run("train", "--config", str(TINY), "--scenario", "open", "--rounds", "1", "--out", str(out))
    assert result.returncode == 0, result.stderr
    line = assert_usage_error(run("serve", "--scenario", "open", "--kb", str(out / "knowledge.npz")))  # the shipped paper.yaml
    assert "learned under another setup" in line and "actions.contact_fractions" in line


def test_another_algorithms_knowledge_base_starts_under_its_algorithm(tmp_path):
    out = tmp_path / "trained"
    result = run("train", "--config", str(TINY), "--scenario", "open", "--rounds", "1", "--algorithm", "team", "--out", str(out))
    assert result.returncode == 0, result.stderr
    code, output, err = serve_until_ready("serve", "--config", str(TINY), "--scenario", "open", "--kb", str(out / "knowledge.npz"))
    assert code == 0, err
    assert "(open, team, evaluate, seed 0" in output


def test_compare_mode_starts_from_the_demo_pair():
    code, output, err = serve_until_ready("serve", "--compare", "--kb", "paper-8b-sequential")
    assert code == 0, err
    assert "(paper-8b, sequential and single side by side, evaluate, seed 0" in output
    line = assert_usage_error(run("serve", "--compare", "--algorithm", "team"))
    assert "--algorithm: compare mode runs sequential and single side by side" in line


def test_a_good_knowledge_base_starts_in_evaluate_mode(tmp_path):
    out = tmp_path / "trained"
    result = run("train", "--config", str(TINY), "--scenario", "open", "--rounds", "1", "--out", str(out))
    assert result.returncode == 0, result.stderr
    code, output, err = serve_until_ready("serve", "--config", str(TINY), "--scenario", "open", "--kb", str(out / "knowledge.npz"))
    assert code == 0, err
    assert "evaluate" in output


def test_a_lab_network_console_prints_its_token():
    code, output, err = serve_until_ready("serve", "--config", str(TINY), "--host", "0.0.0.0", "--token", "s3cret-of-the-lab")
    assert code == 0, err
    assert "operator token: s3cret-of-the-lab" in output


def test_a_short_token_is_refused():
    line = assert_usage_error(run("serve", "--config", str(TINY), "--host", "0.0.0.0", "--token", "s3cret"))
    assert line == "error: --token: must be at least 16 characters, got 6 (leave it out for a new random one)"


def test_bad_allowed_hosts_and_origins():
    for value in ("lab-pc:8080", "http://lab-pc", "a/b", ""):
        assert_usage_error(run("serve", "--allow-host", value), "--allow-host", "must be a host name or address")
    for value in ("lab-pc:8080", "ftp://lab-pc", "http://lab-pc/page", "http://lab-pc:99999", "http://a b"):
        assert_usage_error(run("serve", "--allow-origin", value), "--allow-origin", "must be an origin like http://lab-pc:8080")


def test_allowed_hosts_and_origins_are_accepted():
    code, output, err = serve_until_ready(
        "serve", "--config", str(TINY), "--allow-host", "lab-pc.local", "--allow-host", "192.168.1.20",
        "--allow-origin", "https://dashboard.lab:3000",
    )  # fmt: skip
    assert code == 0, err


def test_an_ipv6_address_is_bracketed_in_the_url():
    with socket.socket(socket.AF_INET6) as probe:
        try:
            probe.bind(("::1", 0))
        except OSError:
            pytest.skip("no IPv6 loopback here")
    code, output, err = serve_until_ready("serve", "--config", str(TINY), "--host", "::1")
    assert code == 0, err
    assert "PushLab console: http://[::1]:" in output


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="tgkill and /proc are Linux's")
def test_ctrl_c_that_lands_on_a_server_thread_stops_the_console():
    # The kernel hands a process's SIGINT to any of its threads; a main thread asleep on a lock
    # without a timeout never learns of one that landed elsewhere, and the console hung.
    process = subprocess.Popen(
        [sys.executable, "-m", "pushlab", "serve", "--config", str(TINY), "--port", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        for line in process.stdout:
            if line.startswith("PushLab console: http://"):
                break
        threads = sorted(int(tid) for tid in os.listdir(f"/proc/{process.pid}/task") if int(tid) != process.pid)
        assert threads, "the console runs server threads"
        assert ctypes.CDLL(None, use_errno=True).tgkill(process.pid, threads[-1], signal.SIGINT) == 0
        out, err = process.communicate(timeout=20)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert "console stopped" in err


def test_a_demo_console_starts_running_as_fast_as_it_can(tmp_path):
    from pushlab.app.cli.commands import _started
    from pushlab.app.cli.parser import build_parser
    from pushlab.app.console.runner import LabRunner
    from pushlab.robots.config import load_lab_config
    from pushlab.robots.scenario import load_scenario

    code, output, err = serve_until_ready("serve", "--config", str(TINY), "--scenario", "open", "--run", "--fast")
    assert code == 0, err
    assert "(open, sequential, train, seed 0, running as fast as possible; Ctrl-C stops)" in output
    code, output, err = serve_until_ready("serve", "--config", str(TINY), "--scenario", "open", "--compare", "--run")
    assert code == 0, err
    assert "side by side, train, seed 0, running at 10 steps a second;" in output

    args = build_parser().parse_args(["serve", "--run", "--fast"])
    runner = _started(args, LabRunner(load_lab_config(TINY), load_scenario("open"), scenario_name="open", scenarios=("open",), knowledge_dir=tmp_path))
    runner.start()
    try:
        deadline = time.monotonic() + 60
        while not (runner.snapshot().running and runner.snapshot().step >= 20) and time.monotonic() < deadline:
            time.sleep(0.05)
        snap = runner.snapshot()
        assert snap.running and snap.steps_per_s is None and snap.step >= 20
    finally:
        runner.stop()
    idle = _started(build_parser().parse_args(["serve"]), LabRunner(load_lab_config(TINY), load_scenario("open"), scenario_name="open", scenarios=("open",), knowledge_dir=tmp_path))
    assert not idle.snapshot().running and idle.snapshot().steps_per_s == 10.0 and idle._commands.empty()  # nothing asked of it
