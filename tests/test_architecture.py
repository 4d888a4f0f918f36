"""The package's floors: a module imports only from its own floor's package or lower ones.

    ground   io, jobs, kernels, paper, config
    1        robot        (Sec. 2)
    2        planning     (Sec. 3)      learning (Sec. 5): neither imports the other
    3        sim          (world, the walk loop, the CM and PM policies)
    4        experiments  (Sec. 4 data generation and cleaning, Sec. 6 evaluations)
    5        report
    6        apps         (the command lines; ``paperrepro.walk`` and ``paperrepro.cost`` are
                          their ``python -m`` aliases)

and no import of another of the package's parts is deferred into a function (a lazy import
hides a cycle instead of removing it).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "paperrepro"

FLOORS = {
    "__init__": 0,
    "io": 0,
    "jobs": 0,
    "kernels": 0,
    "paper": 0,
    "config": 0,
    "robot": 1,
    "planning": 2,
    "learning": 2,
    "sim": 3,
    "experiments": 4,
    "report": 5,
    "apps": 6,
}
ALIASES = {"walk": "apps", "cost": "apps"}  # ``python -m paperrepro.walk`` and ``.cost``
SUBPACKAGES = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file())


def part_of(module: str) -> str:
    """``paperrepro.planning.com_qp`` -> ``planning``; ``paperrepro`` -> ``__init__``."""
    parts = module.split(".")
    part = parts[1] if len(parts) > 1 else "__init__"
    return ALIASES.get(part, part)


def imported_modules(tree: ast.AST, module: str) -> list[tuple[str, int, bool]]:
    """(imported paperrepro module, line, whether inside a function) for every import."""
    found: list[tuple[str, int, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.split(".")[0] == "paperrepro":
                        found.append((alias.name, child.lineno, in_function))
            elif isinstance(child, ast.ImportFrom):
                if child.level:  # relative: resolve against this module's package
                    base = module.split(".")[: -child.level]
                    target = ".".join([*base, child.module] if child.module else base)
                else:
                    target = child.module or ""
                if target.split(".")[0] == "paperrepro":
                    if target == "paperrepro":  # from paperrepro import paper
                        found.extend(
                            (f"paperrepro.{a.name}", child.lineno, in_function) for a in child.names
                        )
                    else:
                        found.append((target, child.lineno, in_function))
            visit(child, nested)

    visit(tree, False)
    return found


def violations(source: str, module: str) -> list[str]:
    """What in ``source`` (the text of ``module``) breaks the floors, one line each."""
    tree = ast.parse(source)
    own = part_of(module)
    problems = []
    for target, line, lazy in imported_modules(tree, module):
        other = part_of(target)
        if other == own:
            continue
        if FLOORS[other] > FLOORS[own]:
            problems.append(f"{module}:{line} imports {target}: a floor above {own}")
        elif FLOORS[other] == FLOORS[own] and FLOORS[own] > 0:
            problems.append(f"{module}:{line} imports {target}: {own} and {other} share a floor")
        elif lazy:
            problems.append(f"{module}:{line} imports {target} inside a function (lazily)")
    return problems


def package_modules() -> list[tuple[str, Path]]:
    modules = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules.append((".".join(parts), path))
    return modules


def test_every_part_of_the_package_has_a_floor():
    parts = {part_of(module) for module, _ in package_modules()}
    assert parts <= set(FLOORS), f"no floor for {sorted(parts - set(FLOORS))}"
    assert len(package_modules()) > 30  # the walk found the package


def test_no_import_runs_back_up_the_floors():
    problems = [p for m, path in package_modules() for p in violations(path.read_text(), m)]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("paperrepro.learning.x", "from paperrepro.sim.world import World", "a floor above"),
        ("paperrepro.planning.x", "import paperrepro.learning.model", "share a floor"),
        ("paperrepro.sim.x", "def f():\n    from paperrepro.robot import urdf", "lazily"),
        ("paperrepro.config", "from paperrepro import robot", "a floor above"),
        ("paperrepro.robot.x", "from ..sim import world", "a floor above"),
    ],
)
def test_the_check_catches_each_kind_of_violation(module, source, expected):
    (problem,) = violations(source, module)
    assert expected in problem


def test_the_check_allows_imports_down_and_within_a_part():
    source = (
        "from paperrepro.io import write_text\n"
        "from paperrepro.planning import zmp\n"
        "def f():\n    from paperrepro.sim import world\n"
    )
    assert violations(source, "paperrepro.sim.walker") == []


@pytest.mark.parametrize("subpackage", SUBPACKAGES)
def test_each_subpackage_imports_alone(subpackage):
    """In a fresh process, each sub-package and every module in it imports by itself."""
    names = sorted(m for m, _ in package_modules() if part_of(m) == subpackage)
    code = f"import importlib\nfor name in {names!r}:\n    importlib.import_module(name)\n"
    env = {**os.environ, "KERAS_BACKEND": os.environ.get("KERAS_BACKEND", "jax")}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr.strip().splitlines()[-1]
