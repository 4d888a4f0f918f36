"""Shared fixtures: the default config, the robot model and a PyBullet client."""

from __future__ import annotations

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


@pytest.fixture(scope="session")
def tiny_results(tmp_path_factory) -> Path:
    """``snakemake -c2 all`` on the tiny profile, once per session: ``results/tiny``."""
    workdir = tmp_path_factory.mktemp("tiny")
    run = run_snakemake(workdir, "-c2", "all", "--config", "profile=tiny")
    assert run.returncode == 0, run.stderr[-4000:]
    return workdir / "results" / "tiny"
