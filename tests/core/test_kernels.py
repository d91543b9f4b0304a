"""The compiled kernels: the same numbers as their plain-Python run, one signature each, the
first compile announced once and cached (beside the source, or in the user's cache where
that folder cannot be written), and a command line that starts without numba."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
import textwrap

import numba
import numpy as np
from numba.core.dispatcher import Dispatcher

from pushlab.core import ga_kernel, state_kernel
from pushlab.core.compiled import will_compile
from pushlab.core.ga import FitnessModel, GeneticSearch
from pushlab.core.state import StateEncoder
from pushlab.core.world import Box, Obstacle, WorldView

# Searches and encodings whose results both runs print: a search with obstacle and RL seed,
# one without obstacle, one where sweeping wins, one for three robots; two encodings.
WORKLOAD = """
import dataclasses, json, numpy as np
from pushlab.core.ga import FitnessModel, GeneticSearch
from pushlab.core.state import StateEncoder
from pushlab.core.world import Box, Obstacle, WorldView
from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config

config = load_lab_config(DEFAULT_CONFIG)
ga_config = dataclasses.replace(config.ga, max_generations=6)  # short: the plain-Python run is slow
rng = np.random.default_rng(11)
out = []
for n, obstacle, sweep, seed in ((2, 2.0, False, ((3.0, 0.1, 40.0), (-3.0, 0.0, 50.0))), (2, None, False, None), (2, 1.0, True, None), (3, -1.0, False, None)):
    r = GeneticSearch(ga_config, n, 120.0, 80.0).search(rng, goal_angle=0.4, obstacle_angle=obstacle, sweep_ok=sweep, seed_genes=seed)
    out.append([r.sweep, r.genes.tolist(), r.fitness, r.generations, r.history.tolist()])
encoder = StateEncoder(config.state)
obstacles = (Obstacle(0, "fixed", "circle", 520.0, 380.0, 12.0), Obstacle(7, "removable", "square", 330.0, 300.0, 20.0, 0.3))
for angle in (0.0, 2.5):
    o = encoder.encode(WorldView(950.0, 700.0, Box(400.0, 350.0, angle, 120.0, 80.0), 200.0, 300.0, obstacles))
    out.append([o.index, o.goal_angle, list(o.removable_ids), list(o.nearest_obstacle)])
print(json.dumps(out))
"""


def run_python(code: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True, timeout=120, check=False
    )


def test_compiled_kernels_give_the_numbers_of_their_python_run():
    plain = run_python(WORKLOAD, NUMBA_DISABLE_JIT="1")
    assert plain.returncode == 0, plain.stderr
    compiled = {}
    exec(compile(WORKLOAD, "workload", "exec"), {"print": lambda text: compiled.setdefault("out", text)})
    assert json.loads(plain.stdout) == json.loads(compiled["out"])  # bit for bit: sqrt and products, no pow or hypot


def test_each_kernel_has_one_compiled_signature(paper_config):
    ga = GeneticSearch(paper_config.ga, 2, 120.0, 80.0)
    ga.search(np.random.default_rng(1), goal_angle=0.2, obstacle_angle=None, sweep_ok=False, seed_genes=[(0.0, 0.0, 40.0)] * 2)
    ga.fitness.push_fitness(ga.fitness.strategy([(0.0, 0.0, 40.0)] * 2), 0.0, 1.0)
    ga.fitness.area(ga.fitness.strategy([(0.0, 0.0, 40.0)] * 2))
    ga_kernel.proportional_picks(np.array([0.2, 0.3]), np.array([0.5]))
    encoder = StateEncoder(paper_config.state)
    encoder.encode(WorldView(950.0, 700.0, Box(400.0, 350.0, 0.0, 120.0, 80.0), 800.0, 350.0, ()))
    encoder.encode(WorldView(950.0, 700.0, Box(400.0, 350.0, 0.0, 120.0, 80.0), 800.0, 350.0, (Obstacle(3, "removable", "square", 420.0, 420.0, 20.0),)))
    kernels = {f"{m.__name__}.{name}": f for m in (ga_kernel, state_kernel) for name, f in vars(m).items() if isinstance(f, Dispatcher)}
    assert {"pushlab.core.ga_kernel.search", "pushlab.core.state_kernel.scan", "pushlab.core.ga_kernel.contact_point"} <= set(kernels)
    # A kernel loaded from the cache compiles none of the kernels it calls: those have none.
    assert {name: len(f.signatures) for name, f in kernels.items()} == {name: min(1, len(f.signatures)) for name, f in kernels.items()}
    assert len(ga_kernel.search.signatures) == len(state_kernel.scan.signatures) == 1


def test_contact_point_is_the_one_of_the_action_set():
    from pushlab.core.actions import contact_point

    for alpha in np.linspace(-math.pi, math.pi, 37):
        assert ga_kernel.contact_point(alpha, 120.0, 80.0) == contact_point(alpha, 120.0, 80.0)


TINY_KERNEL = """
from pushlab.core.compiled import Announced, kernel

@kernel
def add(a, b):
    return a + b

ADD = Announced(add, "the adder", 1)
"""


def load_fresh(path, name):
    """The module at ``path`` loaded anew: new dispatchers, which look at the cache afresh."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_first_compile_is_announced_once_and_cached_beside_the_source(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", "")  # not a cache the environment names
    (tmp_path / "tiny.py").write_text(textwrap.dedent(TINY_KERNEL))
    first = load_fresh(tmp_path / "tiny.py", "tiny_first")
    assert will_compile(first.add)
    assert first.ADD(2.0, 3.0) == 5.0 and first.ADD(1.0, 1.0) == 2.0
    assert capsys.readouterr().err == "compiling the adder (once, about 1 s)\n"
    assert any(p.suffix == ".nbi" for p in (tmp_path / "__pycache__").iterdir())

    again = load_fresh(tmp_path / "tiny.py", "tiny_again")  # as a new process would
    assert not will_compile(again.add)
    assert again.ADD(2.0, 3.0) == 5.0
    assert capsys.readouterr().err == ""
    assert again.add.stats.cache_hits and not again.add.stats.cache_misses


def test_where_the_source_folder_cannot_take_a_cache_the_users_cache_does(tmp_path, monkeypatch, capsys):
    # Root writes through a read-only mode, so __pycache__ is made a file: no folder can be made there.
    (tmp_path / "package").mkdir()
    (tmp_path / "package" / "tiny.py").write_text(textwrap.dedent(TINY_KERNEL))
    (tmp_path / "package" / "__pycache__").write_text("not a folder")
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user-cache"))
    module = load_fresh(tmp_path / "package" / "tiny.py", "tiny_readonly")
    assert module.ADD(1.0, 2.0) == 3.0
    assert "compiling the adder" in capsys.readouterr().err
    assert any(p.suffix == ".nbi" for p in (tmp_path / "user-cache" / "numba").rglob("*"))
    assert not will_compile(load_fresh(tmp_path / "package" / "tiny.py", "tiny_readonly_again").add)


def test_help_and_version_do_not_load_numba():
    probe = """
import sys
from pushlab.app.cli import main
for flag in ("--help", "--version"):
    try:
        main([flag])
    except SystemExit:
        pass
print("numba loaded" if "numba" in sys.modules else "numba not loaded", file=sys.stderr)
"""
    done = run_python(probe)
    assert done.stderr.strip().endswith("numba not loaded"), done.stderr
    assert "usage: pushlab" in done.stdout and "pushlab " in done.stdout.strip().splitlines()[-1]


def test_fitness_differs_from_hypot_and_pow_arithmetic_in_the_last_bit_at_most(paper_config):
    # Where results may differ from the search before the kernels: it took |F| as math.hypot
    # and squares as pow(x, 2); the kernel takes sqrt(fx * fx + fy * fy) and products, the same
    # compiled and in plain Python. Fitness moves by a rounding step at most, the choices not.
    model = FitnessModel(paper_config.ga, 2, 120.0, 80.0)
    rng = np.random.default_rng(5)
    k1, k2, k3, k4, k5 = model.k
    differ = 0
    for _ in range(300):
        strategy = model.strategy([(rng.uniform(-math.pi, math.pi), rng.uniform(-0.5, 0.5), rng.uniform(30, 60)) for _ in range(2)])
        goal, obstacle = rng.uniform(-3, 3), rng.uniform(-3, 3)
        fx, fy = strategy[:, ga_kernel.FX].sum(), strategy[:, ga_kernel.FY].sum()
        torque = sum(r[ga_kernel.PX] * r[ga_kernel.FY] - r[ga_kernel.PY] * r[ga_kernel.FX] for r in strategy)
        net = math.hypot(fx, fy)
        d = (1.0 + (fx * math.cos(obstacle) + fy * math.sin(obstacle)) / net) ** 2
        g = abs(torque) / model.torque_max
        before = (
            k1 * net / model.force_scale + k2 * (1.0 + (fx * math.cos(goal) + fy * math.sin(goal)) / net) ** 2 / 4.0
            + k3 * (1.0 if g <= model.config.torque_floor else model.config.torque_floor / g)
            + k4 * model.area(strategy) / model.area_max + k5 * (1.0 if d <= 1.0 else 1.0 / d)
        )  # fmt: skip
        now = model.push_fitness(strategy, goal, obstacle)
        assert abs(now - before) <= 4.5e-16
        differ += now != before
    assert differ < 300
