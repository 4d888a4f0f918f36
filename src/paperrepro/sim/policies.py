"""The two policies of Algorithm 1 behind one protocol: CM (the planner) and PM (the models).

A policy maps the measured state and the goal to one cycle of joint targets
(:class:`CycleCommand`). The conventional method (CM) is :class:`PlannerPolicy`, the crawl
planner run online; the proposed method (PM) is :class:`ModelPolicy`, the twelve joint models
of :mod:`paperrepro.learning.joint_models` evaluated at (S, G).

The stance of a PM cycle (which feet bear weight, used only for the centre-of-pressure check)
is read from the commanded feet themselves: a foot swings where its commanded height, from
the forward kinematics of the targets, is more than a quarter of ``planner.gait.swing_height``
above its median height in the cycle.
"""

from __future__ import annotations

import time

import numpy as np

from paperrepro.learning.joint_models import JointModels
from paperrepro.planning.planner import CrawlPlanner
from paperrepro.robot import kinematics
from paperrepro.robot.model import RobotModel
from paperrepro.robot.stance import Robot
from paperrepro.sim.walker import CycleCommand
from paperrepro.sim.world import Measurement

SWING_FRACTION = 0.25  # of swing_height: the commanded lift that marks a swing foot


class PlannerPolicy:
    """The conventional method: plan each cycle online with the crawl planner."""

    def __init__(self, planner: CrawlPlanner):
        self.planner = planner

    def __call__(self, state: Measurement, goal: np.ndarray) -> CycleCommand:
        pose = np.concatenate([state.base_pos, state.base_rpy])
        plan = self.planner.plan_cycle(pose, state.joints, state.base_lin_vel, state.feet, goal)
        return CycleCommand(plan.joint_targets, plan.stance, plan.plan_s, plan)


def commanded_stance(model: RobotModel, targets: np.ndarray, swing_height: float) -> np.ndarray:
    """``(n, 4)`` bool: the feet the targets ``(n, 12)`` keep down (see the module docstring)."""
    feet = kinematics.forward(model, targets, np.zeros(6))  # (n, 4, 3), body frame
    lift = feet[..., 2] - np.median(feet[..., 2], axis=0)
    return lift <= SWING_FRACTION * swing_height


class ModelPolicy:
    """The proposed method: each cycle's targets are the joint models' output for (S, G)."""

    def __init__(self, models: JointModels, robot: Robot, swing_height: float):
        """``swing_height`` (m): ``planner.gait.swing_height``, for reading the stance."""
        self.models = models
        self.robot = robot.model
        self.swing_height = swing_height

    def __call__(self, state: Measurement, goal: np.ndarray) -> CycleCommand:
        t0 = time.perf_counter()
        targets = self.models.cycle(state.base_pos[:2], np.asarray(goal, dtype=float))
        compute = time.perf_counter() - t0
        stance = commanded_stance(self.robot, targets, self.swing_height)
        return CycleCommand(targets, stance, compute)
