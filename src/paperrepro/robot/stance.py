"""The robot as the walk uses it: its parameters, its model and its nominal stance (Sec. 2-3).

The nominal stance puts each foot ``L1 + foot_reach`` from its hip along the mounting
direction, on the ground, with the hips ``hip_height`` up (``planner.gait``); a crawl cycle
moves every foot by the cycle's stride, so each cycle ends in the nominal stance around the
new stance centre. :class:`Robot` is built once at the edge (an app or a workflow script) and
handed to the planner, the world and the policies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paperrepro.config import GaitConfig, RobotConfig
from paperrepro.robot import kinematics
from paperrepro.robot.model import N_LEGS, RobotModel


@dataclass(frozen=True, eq=False)
class Stance:
    """The nominal stance of a level body at yaw 0.

    ``offsets (4, 3)``: foot centres relative to the body origin (m), so a foot's world
    position is ``body_xy + offsets[:, :2]`` at height ``foot_radius``; ``angles (12,)``:
    its joint angles (rad); ``centre_offset (2,)``: mean of the horizontal offsets, zero for a
    symmetric mounting (the stance centre is ``mean(feet_xy) - centre_offset``).
    """

    offsets: np.ndarray
    angles: np.ndarray
    centre_offset: np.ndarray
    body_height: float
    foot_height: float

    def centre(self, feet: np.ndarray) -> np.ndarray:
        """The stance centre ``(2,)`` (m): where the body origin would be were the feet
        ``(4, 3)`` (m) nominal."""
        return np.asarray(feet)[:, :2].mean(axis=0) - self.centre_offset


def nominal_stance(robot: RobotConfig, model: RobotModel, gait: GaitConfig) -> Stance:
    """The nominal stance of the robot at the gait's hip height and reach (limits checked)."""
    reach = model.link_lengths[0] + gait.foot_reach
    direction = np.column_stack(
        [np.cos(model.mount_angles), np.sin(model.mount_angles), np.zeros(N_LEGS)]
    )
    offsets = model.hips + reach * direction
    offsets[:, 2] = robot.foot_radius - gait.hip_height
    pose = np.array([0.0, 0.0, gait.hip_height, 0.0, 0.0, 0.0])
    angles = kinematics.inverse(model, offsets + pose[:3], pose, check_limits=True)
    for a in (offsets, angles):
        a.setflags(write=False)
    centre = offsets[:, :2].mean(axis=0)
    centre.setflags(write=False)
    return Stance(offsets, angles, centre, gait.hip_height, robot.foot_radius)


@dataclass(frozen=True, eq=False)
class Robot:
    """The configured robot: ``config`` (Tables 1-2 and the physical values), its kinematic
    ``model`` and its nominal ``stance`` for the gait."""

    config: RobotConfig
    model: RobotModel
    stance: Stance

    @classmethod
    def from_config(cls, robot: RobotConfig, gait: GaitConfig) -> Robot:
        model = RobotModel.from_config(robot)
        return cls(robot, model, nominal_stance(robot, model, gait))
