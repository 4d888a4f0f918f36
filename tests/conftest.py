"""Shared fixtures: the default config, the robot model and a PyBullet client."""

from __future__ import annotations

from pathlib import Path

import pytest

from paperrepro.config import Config, compose
from paperrepro.robot.model import RobotModel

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
