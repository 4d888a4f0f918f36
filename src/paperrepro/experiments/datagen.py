"""One data-generation run: a seeded start/goal pair walked by the conventional method.

A run's record holds, per iteration (one leg step, 60 control samples), the pose S at its
start as read from the simulator, the goal G, the joint targets, the measured joints, the
samples executed, and the planner's diagnostics; and per run its status and reason. Run 0
is the paper's evaluation walk (``eval.start`` to ``eval.goal``); run r > 0 is pair r of the
stream ``datagen.seed`` (:func:`paperrepro.experiments.pairs.start_goal`).
"""

from __future__ import annotations

import itertools
import os

import numpy as np

from paperrepro.config import DatagenConfig, WalkSetup
from paperrepro.experiments.pairs import start_goal
from paperrepro.paper import SAMPLES_PER_ITERATION
from paperrepro.planning.planner import ITERATIONS_PER_CYCLE, CrawlPlanner
from paperrepro.planning.zmp import signed_margin, support_polygon
from paperrepro.robot.stance import Robot
from paperrepro.sim.policies import PlannerPolicy
from paperrepro.sim.walker import WalkResult, walk
from paperrepro.sim.world import World

RUN_FORMAT = 1  # bump when the fields below change
TIMING_FIELDS = ("plan_s", "wall_s")  # wall-clock measurements: the only fields that vary


def run_start_goal(
    setup: WalkSetup, datagen: DatagenConfig, run: int
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal (m) of run ``run``."""
    if run == 0:
        return np.array(setup.eval.start), np.array(setup.eval.goal)
    return start_goal(datagen.seed, run, datagen.min_distance, datagen.max_distance)


def _zmp_margins(plan) -> np.ndarray:
    """Smallest planned-ZMP margin (m) to the stance polygon in each iteration of a plan."""
    per_step = len(plan.joint_targets) // ITERATIONS_PER_CYCLE
    # The stance changes only between phases: one polygon per run of equal stance rows.
    change = np.flatnonzero(np.any(plan.stance[1:] != plan.stance[:-1], axis=1)) + 1
    margins = np.empty(len(plan.joint_targets))
    for a, b in itertools.pairwise([0, *change.tolist(), len(margins)]):
        polygon = support_polygon(plan.feet[a][plan.stance[a], :2])
        margins[a:b] = signed_margin(plan.zmp[a:b], polygon)
    return margins.reshape(ITERATIONS_PER_CYCLE, per_step).min(axis=1)


def record(setup: WalkSetup, run: int, result: WalkResult) -> dict[str, np.ndarray]:
    """The arrays of a run's ``.npz`` (see the module docstring)."""
    per_step = SAMPLES_PER_ITERATION
    rows: dict[str, list] = {k: [] for k in (
        "cycle", "S", "G", "targets", "measured", "steps", "qp_solved", "qp_pruned",
        "qp_infeasible", "cost", "plan_s", "zmp_margin_min", "stride", "shift",
    )}  # fmt: skip
    for c, cycle in enumerate(result.cycles):
        plan, execution = cycle.command.plan, cycle.execution
        margins = _zmp_margins(plan)
        measured = np.full((len(plan.joint_targets), 12), np.nan)
        measured[: execution.samples] = execution.joints
        for k in range(ITERATIONS_PER_CYCLE):
            first = k * per_step
            done = int(np.clip(execution.samples - first, 0, per_step))
            if k == 0:
                pose = np.r_[cycle.start.base_pos[:2], cycle.start.base_rpy[2]]
            else:  # the previous iteration ran to its end
                pose = execution.base_pose[first - 1, [0, 1, 5]]
            rows["cycle"].append(c)
            rows["S"].append(pose)
            rows["G"].append(result.goal)
            rows["targets"].append(plan.joint_targets[first : first + per_step])
            rows["measured"].append(measured[first : first + per_step])
            rows["steps"].append(done)
            rows["qp_solved"].append(plan.certificate.solved)
            rows["qp_pruned"].append(plan.certificate.pruned)
            rows["qp_infeasible"].append(plan.certificate.infeasible)
            rows["cost"].append(plan.com_solution.cost)
            rows["plan_s"].append(plan.plan_s)
            rows["zmp_margin_min"].append(margins[k])
            rows["stride"].append(plan.candidate.stride)
            rows["shift"].append(plan.candidate.shift)
            if done < per_step:
                break  # the walk stopped inside this iteration
    shapes = {"S": (0, 3), "G": (0, 2), "targets": (0, per_step, 12), "measured": (0, per_step, 12)}
    arrays = {k: np.array(v) if v else np.zeros(shapes.get(k, (0,))) for k, v in rows.items()}
    return {
        **arrays,
        "format": np.array(RUN_FORMAT),
        "run": np.array(run),
        "start": result.start,
        "goal": result.goal,
        "status": np.array(result.status),
        "reason": np.array(result.reason),
        "D_m": np.array(result.distance_m),
        "sim_time_s": np.array(result.sim_time_s),
        "wall_s": np.array(result.wall_s),
    }


def generate_run(
    setup: WalkSetup, datagen: DatagenConfig, run: int, urdf_path: str | os.PathLike[str]
) -> dict:
    """Walk run ``run`` in a fresh world and return its record.

    A walk that falls, fails to plan or runs out of time is a record with that status and
    reason, not an exception.
    """
    start, goal = run_start_goal(setup, datagen, run)
    robot = Robot.from_config(setup.robot, setup.planner.gait)
    rate = setup.planner.gait.control_rate_hz
    with World(setup.sim, robot, urdf_path, rate) as world:
        policy = PlannerPolicy(CrawlPlanner(setup.planner, robot, setup.sim.gravity))
        result = walk(world, policy, setup.eval, start, goal, robot.stance.angles)
    return record(setup, run, result)
