"""Shared fixtures: the default config, the robot model and a PyBullet client."""

from __future__ import annotations

from pathlib import Path

import pytest

from paperrepro.learning.backend import configure

# One Keras backend per process, fixed before anything imports Keras: the default's, JAX,
# with one thread per pool as the training rule runs it.
configure("jax", 1)

from paperrepro.config import Config, compose  # noqa: E402
from paperrepro.robot.model import RobotModel  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def cfg() -> Config:
    return compose()


@pytest.fixture(scope="session")
def model(cfg: Config) -> RobotModel:
    return RobotModel.from_config(cfg.robot)


@pytest.fixture
def bullet():
    """A headless PyBullet client, disconnected afterwards."""
    import pybullet

    client = pybullet.connect(pybullet.DIRECT)
    yield pybullet, client
    pybullet.disconnect(client)
