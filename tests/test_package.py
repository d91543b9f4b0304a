"""The wheel, as a user installs it: built from this checkout, installed (not editable) into a
new virtual environment, and run from another directory."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.slow  # builds the wheel and installs it into a fresh environment

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(the wheel, the bin folder of a new environment holding it and nothing else of PushLab)."""
    where = tmp_path_factory.mktemp("wheel")
    # Built from a copy of the tracked files: setuptools writes its build/ folder into the source.
    tracked = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True).stdout.decode().split("\0")
    source = where / "source"
    for name in filter(None, tracked):
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--no-build-isolation", "-q", "-w", str(where)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (wheel,) = where.glob("pushlab-*.whl")
    env = where / "env"
    subprocess.run([sys.executable, "-m", "venv", str(env)], check=True, timeout=300)
    subprocess.run([env / "bin" / "python", "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True, timeout=300)
    # The dependencies (numpy, pymunk, ...) come from the test environment's site-packages as a
    # plain path entry: its .pth files, among them the editable install of this checkout, are not read.
    (site,) = (env / "lib").glob("python*/site-packages")
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return wheel, env / "bin"


def pushlab(bin: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([bin / "pushlab", *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_the_wheel_puts_one_name_into_site_packages(installed):
    wheel, _ = installed
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[0] for name in names}
    assert {t for t in top if not t.endswith(".dist-info")} == {"pushlab"}
    for shipped in (
        "pushlab/assets/configs/paper.yaml", "pushlab/assets/scenarios/paper-8b.yaml", "pushlab/assets/vision/default.yaml",
        "pushlab/assets/knowledge/paper-8b-sequential.npz", "pushlab/assets/knowledge/paper-8b-single.npz",
        "pushlab/assets/schedules/passage-narrowed.yaml", "pushlab/env/aec.py", "pushlab/env/parallel.py", "pushlab/env/team.py",
    ):  # fmt: skip
        assert shipped in names
    assert not any(name.startswith(("pushlab/tests/", "pushlab/bench/", "pushlab/scripts/")) for name in names)


def test_the_installed_package_is_the_wheel_not_the_checkout(installed, tmp_path):
    _, bin = installed
    done = subprocess.run(
        [bin / "python", "-c", "import pushlab, pushlab.core.config as c; print(pushlab.__file__); print(c.ASSETS)"],
        cwd=tmp_path, capture_output=True, text=True, check=True, timeout=60,
    )  # fmt: skip
    package, assets = done.stdout.splitlines()
    assert Path(package).is_relative_to(bin.parent) and Path(assets).is_relative_to(bin.parent)
    # The environments, registered by name for pettingzoo.make (the env extra's packages are in the test environment).
    made = subprocess.run(
        [bin / "python", "-c", "import pettingzoo, pushlab.env; e = pettingzoo.make('aec', 'pushlab/BoxPush-v0', scenario='open'); e.reset(seed=0); print(e.agents)"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert (made.returncode, made.stdout) == (0, "['robot_0', 'robot_1']\n"), made.stderr


def test_the_installed_cli_runs_from_another_folder(installed, tmp_path):
    _, bin = installed
    version = pushlab(bin, tmp_path, "--version")
    assert (version.returncode, version.stdout) == (0, "pushlab 0.1.0\n")
    listed = pushlab(bin, tmp_path, "scenarios")
    assert listed.returncode == 0 and [line.split()[0] for line in listed.stdout.split("\n\n")[0].splitlines()] == [
        "open", "paper-8a", "paper-8b", "random", "testbed",
    ]  # fmt: skip
    shipped = Path(subprocess.check_output([bin / "python", "-c", "import pushlab.robots.config as c; print(c.DEFAULT_CONFIG)"], text=True).strip())
    checked = pushlab(bin, tmp_path, "check-config", str(shipped))
    assert (checked.returncode, checked.stdout, checked.stderr) == (0, "ok\n", "")
    ran = pushlab(bin, tmp_path, "run", "--scenario", "open", "--rounds", "1", "--out", "first")
    assert ran.returncode == 0, ran.stderr
    # The first run compiles the kernels, says so, and caches them beside the installed source.
    assert "compiling the GA (once, about" in ran.stderr
    (core,) = (bin.parent / "lib").glob("python*/site-packages/pushlab/core")
    assert {"ga_kernel", "state_kernel"} <= {p.name.split(".")[0] for p in (core / "__pycache__").glob("*.nbi")}
    summary = json.loads((tmp_path / "first" / "summary.json").read_text())
    assert summary["rounds"] == 1 and summary["provenance"]["pushlab_version"] == "0.1.0"
    assert summary["provenance"]["git_commit"] is None  # not a checkout
    scenario = summary["provenance"]["scenario"]
    assert Path(scenario["path"]).is_relative_to(bin.parent) and yaml.safe_load(Path(scenario["path"]).read_text())["name"] == "open"
    demo = pushlab(bin, tmp_path, "run", "--scenario", "paper-8b", "--rounds", "1", "--kb", "paper-8b-sequential", "--out", "demo")
    assert demo.returncode == 0, demo.stderr
    assert "compiling" not in demo.stderr  # from the cache
    evaluated = json.loads((tmp_path / "demo" / "summary.json").read_text())["provenance"]["knowledge"]
    assert Path(evaluated["path"]).is_relative_to(bin.parent) and evaluated["path"].endswith("paper-8b-sequential.npz")
