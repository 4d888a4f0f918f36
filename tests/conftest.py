"""Shared fixtures: the default config, the robot model and a PyBullet client."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from paperrepro.learning.backend import configure

# One Keras backend per process, fixed before anything imports Keras: the default's, JAX,
# with one thread per pool as the training rule runs it.
configure("jax", 1)

from paperrepro.config import Config, compose  # noqa: E402
from paperrepro.robot.model import RobotModel  # noqa: E402
from paperrepro.robot.stance import Robot  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

# The longest files first: pytest-xdist (``--dist loadfile``, pyproject.toml) hands the files
# to its two workers in the collected order, so these start at once, one a worker, and the
# short files fill in beside them instead of leaving one long file to run alone at the end.
FIRST = ("test_cluster.py", "test_workflow.py")


def pytest_collection_modifyitems(config, items) -> None:
    items.sort(key=lambda item: FIRST.index(item.path.name) if item.path.name in FIRST else 2)


@pytest.fixture(scope="session")
def cfg() -> Config:
    return compose()


@pytest.fixture(scope="session")
def model(cfg: Config) -> RobotModel:
    return RobotModel.from_config(cfg.robot)


@pytest.fixture(scope="session")
def robot(cfg: Config) -> Robot:
    """The default robot with its nominal stance."""
    return Robot.from_config(cfg.robot, cfg.planner.gait)


@pytest.fixture
def bullet():
    """A headless PyBullet client, disconnected afterwards."""
    import pybullet

    client = pybullet.connect(pybullet.DIRECT)
    yield pybullet, client
    pybullet.disconnect(client)


SNAKEMAKE = shutil.which("snakemake", path=str(Path(sys.executable).parent)) or "snakemake"


def run_snakemake(workdir: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """The real ``snakemake`` command on this repository's Snakefile, in ``workdir``."""
    return subprocess.run(
        [SNAKEMAKE, "-s", str(REPO / "Snakefile"), "-d", str(workdir), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="session")
def snakemake_cli():
    """:func:`run_snakemake`, for tests that drive the workflow themselves."""
    return run_snakemake


# The fused kernel's first moment, once rounded (one FMA), as Keras' XLA program computes it.
FIRST_MOMENT = "mi = V::fmadd(V::fmsub(ai, d, m0), c1, m0);"  # eight or sixteen at a time


@pytest.fixture
def moved_kernel(tmp_path: Path) -> Path:
    """A copy of the fused kernel's source whose first moment is rounded twice (a multiply,
    then an add): code that builds and runs but no longer gives Keras' bits."""
    text = (REPO / "src" / "paperrepro" / "learning" / "mlp_epoch.cc").read_text()
    assert FIRST_MOMENT in text, "the kernel's first moment is no longer one FMA"
    moved = tmp_path / "moved.cc"
    moved.write_text(
        text.replace(FIRST_MOMENT, "mi = V::add(V::mul(V::fmsub(ai, d, m0), c1), m0);")
    )
    return moved


# What the workflow runs from: a checkout of its own, without tests, results or caches.
WORKFLOW_SOURCES = ("Snakefile", "workflow", "config", "src", "docs/decisions.md")


def copy_checkout(dest: Path) -> Path:
    """Copy this repository's :data:`WORKFLOW_SOURCES` into ``dest`` (mtimes kept)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in WORKFLOW_SOURCES:
        source, target = REPO / name, dest / name
        if source.is_dir():
            shutil.copytree(source, target, ignore=ignore)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    return dest


@pytest.fixture(scope="session")
def checkout_copier():
    """:func:`copy_checkout`, for test modules (``from conftest import`` may find another
    directory's conftest when the whole suite is collected)."""
    return copy_checkout


def run_checkout(checkout: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """The real ``snakemake`` in a copied checkout: its Snakefile, the checkout as working
    directory, and its own ``src`` first on PYTHONPATH (so its package code is what runs)."""
    return subprocess.run(
        [SNAKEMAKE, "-s", str(checkout / "Snakefile"), "-d", str(checkout), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": str(checkout / "src")},
    )


@pytest.fixture(scope="session")
def checkout_cli():
    """:func:`run_checkout`, for tests that drive a copied checkout."""
    return run_checkout


@pytest.fixture(scope="session")
def tiny_checkout(tmp_path_factory) -> Path:
    """A copied checkout after ``snakemake -c2 all`` on the tiny profile, once per session.

    Tests read it, or copy it (``shutil.copytree``) to change code or delete outputs.
    """
    checkout = copy_checkout(tmp_path_factory.mktemp("tiny"))
    run = run_checkout(checkout, "-c2", "all", "--config", "profile=tiny", timeout=3000)
    assert run.returncode == 0, run.stderr[-4000:]
    return checkout


@pytest.fixture(scope="session")
def tiny_results(tiny_checkout: Path) -> Path:
    """The tiny run's outputs: ``results/tiny`` of :func:`tiny_checkout`."""
    return tiny_checkout / "results" / "tiny"
