"""The dependency rule, checked on the source: env -> app -> robots, vision -> core.

The folders are the subpackages of one import name (core/ is ``pushlab.core``, ...). Inside the
package, PushLab's modules import each other by explicit relative imports (``from ..core.state
import ...``): tools that read imports (import graphs, type checkers, editors) resolve them by
the file's location, where they cannot follow the ``pushlab`` name through the package-dir
mapping. Outside it (tests, benchmarks, scripts) they import it by its one name, ``pushlab.X``;
a bare ``import core`` would find a student's core.py, or nothing once installed. Then:

- core imports only the standard library, numpy, yaml, numba (for its compiled kernels) and
  core itself;
- nothing outside core imports numba: the kernels are core's, and the rest calls them;
- robots and vision may import core and third-party libraries, but not each other and not app;
- nothing outside app and env imports app;
- nothing outside env imports env (the environments sit on top of the lab and its console).

Every ``import`` and ``from ... import`` counts, relative ones and those inside functions too,
as do ``importlib.import_module("...")`` and ``__import__("...")`` with a literal name.
"""

from __future__ import annotations

import ast
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("core", "robots", "vision", "app", "env")
CORE_THIRD_PARTY = {"numpy", "yaml", "numba"}
STDLIB = set(sys.stdlib_module_names)


def module_name(root: Path, path: Path) -> tuple[str, bool]:
    """The dotted module name of ``path`` under ``root`` (the ``pushlab`` package), and whether
    it is a package's __init__."""
    parts = ["pushlab", *path.relative_to(root).with_suffix("").parts]
    is_package = parts[-1] == "__init__"
    if is_package:
        parts.pop()
    return ".".join(parts), is_package


def resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    """The absolute module a relative import refers to; raises ValueError beyond the top level."""
    if level == 0:
        return target or ""
    package = module.split(".") if is_package else module.split(".")[:-1]
    if level - 1 >= len(package):
        raise ValueError(f"relative import beyond the top-level package in {module}")
    base = package[: len(package) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def imports_of(root: Path, path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) for every import in the file, wherever it is in the file."""
    module, is_package = module_name(root, path)
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = resolve(module, is_package, node.level, node.module)
            found.append((node.lineno, base))
            if node.module is None:  # from . import x: x may itself be a module
                found.extend((node.lineno, f"{base}.{alias.name}") for alias in node.names)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                found.append((node.lineno, node.args[0].value))
    return found


def sources(root: Path, package: str) -> list[Path]:
    return sorted((root / package).rglob("*.py"))


def part_of(name: str) -> str:
    """Which of PushLab's folders module ``name`` is in ("core" for pushlab.core.state), or its
    top-level name if it is another library's."""
    parts = name.split(".")
    return parts[1] if parts[0] == "pushlab" and len(parts) > 1 else parts[0]


def violations(root: Path) -> list[str]:
    """Every import that breaks a rule, as 'file:line: imports X (why)'."""
    problems = []
    for package in PACKAGES:
        for path in sources(root, package):
            for line, name in imports_of(root, path):
                top = part_of(name)
                where = f"{path.relative_to(root)}:{line}: imports {name}"
                if name.split(".")[0] in PACKAGES:
                    problems.append(f"{where} (PushLab's modules are imported as pushlab.{name})")
                    continue
                if package == "core" and top not in STDLIB | CORE_THIRD_PARTY | {"core"}:
                    problems.append(f"{where} (core may import only the standard library, numpy, yaml, numba and core)")
                if package != "core" and top == "numba":
                    problems.append(f"{where} (only core's kernels import numba)")
                if package == "robots" and top == "vision" or package == "vision" and top == "robots":
                    problems.append(f"{where} (robots and vision do not import each other)")
                if package not in ("app", "env") and top == "app":
                    problems.append(f"{where} (only app and env import app)")
                if package != "env" and top == "env":
                    problems.append(f"{where} (only env imports env)")
    return problems


# --- the rules on PushLab's own source --------------------------------------------------------


def test_dependency_rules_hold():
    assert violations(ROOT) == []


def test_the_package_imports_itself_relatively():
    files = [ROOT / "__init__.py", ROOT / "__main__.py", *(path for package in PACKAGES for path in sources(ROOT, package))]
    absolute = [
        f"{path.relative_to(ROOT)}:{node.lineno}: from {node.module} import ..."
        for path in files
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "pushlab"
        or isinstance(node, ast.Import) and any(alias.name.split(".")[0] == "pushlab" for alias in node.names)
    ]  # fmt: skip
    assert absolute == []


def test_walker_sees_the_real_source():
    for package in PACKAGES:
        assert (ROOT / package / "__init__.py").is_file(), package
    core_files = {p.name for p in sources(ROOT, "core")}
    assert {"qlearning.py", "config.py", "knowledge.py", "state.py", "schema.py"} <= core_files
    qlearning = {name for _, name in imports_of(ROOT, ROOT / "core" / "qlearning.py")}
    assert {"numpy", "math", "pushlab.core.actions", "pushlab.core.schema", "pushlab.core.team"} <= qlearning
    config = {name for _, name in imports_of(ROOT, ROOT / "core" / "config.py")}
    assert {"pushlab.core.qlearning", "pushlab.core.state", "pushlab.core.schema"} <= config
    in_core = {part_of(name) for path in sources(ROOT, "core") for _, name in imports_of(ROOT, path)}
    assert {"numpy", "yaml", "numba", "core", "math"} <= in_core
    cli = {name for _, name in imports_of(ROOT, ROOT / "app" / "cli" / "commands.py")}
    assert "argparse" in cli and any(name.startswith("pushlab.core.") for name in cli)


def test_the_scripts_and_tests_import_pushlab_by_its_one_name():
    files = [ROOT / "__main__.py", *sorted((ROOT / "bench").rglob("*.py")), *sorted((ROOT / "tests").rglob("*.py"))]
    bare = [
        f"{path.relative_to(ROOT)}:{line}: imports {name}"
        for path in files for line, name in imports_of(ROOT, path) if name.split(".")[0] in PACKAGES
    ]  # fmt: skip
    assert bare == []


def test_stdlib_list_is_what_the_rule_needs():
    assert {"math", "json", "os", "dataclasses", "typing", "__future__", "collections"} <= STDLIB
    assert not {"numpy", "yaml", "pymunk", "cv2", "viser", "core", "app"} & STDLIB


# --- the walker and the rules on a made-up tree ----------------------------------------------


def write_tree(root: Path, files: dict[str, str]) -> None:
    for package in PACKAGES:
        (root / package).mkdir(parents=True, exist_ok=True)
        (root / package / "__init__.py").touch()
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")


def test_walker_finds_every_kind_of_import(tmp_path):
    write_tree(tmp_path, {
        "core/sub/__init__.py": "from . import helper\nfrom .. import schema\n",
        "core/sub/helper.py": """
            import os, json as j
            from .. import schema
            from ..schema import build
            from . import sibling
            from .sibling import thing

            def late():
                import numpy
                from collections import abc
                import importlib
                importlib.import_module("pymunk")
                return __import__("cv2")

            class Lazy:
                def method(self):
                    try:
                        import yaml
                    except ImportError:
                        pass
            """,
    })
    found = sorted({name for _, name in imports_of(tmp_path, tmp_path / "core" / "sub" / "helper.py")})
    assert found == sorted([
        "os", "json", "pushlab.core", "pushlab.core.schema", "pushlab.core.sub", "pushlab.core.sub.sibling", "numpy",
        "collections", "importlib", "pymunk", "cv2", "yaml",
    ])
    init = {name for _, name in imports_of(tmp_path, tmp_path / "core" / "sub" / "__init__.py")}
    assert init == {"pushlab.core.sub", "pushlab.core.sub.helper", "pushlab.core", "pushlab.core.schema"}


def test_relative_import_beyond_the_top_is_an_error(tmp_path):
    write_tree(tmp_path, {"core/bad.py": "from ... import app\n"})
    with pytest.raises(ValueError, match="beyond the top-level package"):
        imports_of(tmp_path, tmp_path / "core" / "bad.py")


def test_every_rule_reports_its_violations(tmp_path):
    write_tree(tmp_path, {
        "core/ok.py": "import math\nimport numpy as np\nimport yaml\nfrom numba import njit\nfrom pushlab.core.schema import build\nfrom . import state\n",
        "core/physics.py": "def f():\n    import pymunk\n",
        "core/console.py": "from pushlab.app import cli\n",
        "core/relative.py": "from .state import x\nfrom .sub import y\nfrom .. import robots\n",
        "core/bare.py": "from core.state import x\n",
        "robots/sim.py": "import pymunk\nfrom pushlab.core.state import StateConfig\nfrom pushlab.vision.camera import Camera\n",
        "robots/ui.py": "from pushlab.app.cli import main\n",
        "robots/fast.py": "import numba\n",
        "vision/camera.py": "import cv2\nimport pushlab.core\nfrom pushlab.robots import sim\n",
        "app/cli.py": "import viser\nimport pushlab.robots, pushlab.vision, pushlab.core\nfrom pushlab.app import web\n",
        "app/gym.py": "from pushlab.env import parallel_env\n",
        "env/aec.py": "import pettingzoo\nfrom pushlab.app.console import watched\nfrom pushlab.robots.lab import Lab\nfrom . import episode\n",
    })
    assert violations(tmp_path) == [
        "core/bare.py:1: imports core.state (PushLab's modules are imported as pushlab.core.state)",
        "core/console.py:1: imports pushlab.app (core may import only the standard library, numpy, yaml, numba and core)",
        "core/console.py:1: imports pushlab.app (only app and env import app)",
        "core/physics.py:2: imports pymunk (core may import only the standard library, numpy, yaml, numba and core)",
        "core/relative.py:3: imports pushlab (core may import only the standard library, numpy, yaml, numba and core)",
        "core/relative.py:3: imports pushlab.robots (core may import only the standard library, numpy, yaml, numba and core)",
        "robots/fast.py:1: imports numba (only core's kernels import numba)",
        "robots/sim.py:3: imports pushlab.vision.camera (robots and vision do not import each other)",
        "robots/ui.py:1: imports pushlab.app.cli (only app and env import app)",
        "vision/camera.py:3: imports pushlab.robots (robots and vision do not import each other)",
        "app/gym.py:1: imports pushlab.env (only env imports env)",
    ]
