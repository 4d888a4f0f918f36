"""The nominal stance: feet at L1 + foot_reach along each mounting direction, on the ground."""

from __future__ import annotations

import numpy as np

from paperrepro.config import Config
from paperrepro.robot import kinematics as K
from paperrepro.robot.model import RobotModel
from paperrepro.robot.stance import nominal_stance


def test_nominal_stance_geometry(cfg: Config, model: RobotModel) -> None:
    stance = nominal_stance(cfg.robot, model, cfg.planner.gait)
    pose = np.array([0.0, 0.0, cfg.planner.gait.hip_height, 0, 0, 0])
    np.testing.assert_allclose(K.forward(model, stance.angles, pose), stance.offsets + pose[:3])
    reach = np.hypot(*(stance.offsets[:, :2] - model.hips[:, :2]).T)
    np.testing.assert_allclose(reach, model.link_lengths[0] + cfg.planner.gait.foot_reach)
    np.testing.assert_allclose(stance.offsets[:, 2] + pose[2], cfg.robot.foot_radius)
    np.testing.assert_allclose(stance.centre_offset, 0.0, atol=1e-12)  # radial: symmetric
