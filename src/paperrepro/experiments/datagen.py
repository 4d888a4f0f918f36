"""One data-generation run: a seeded start/goal pair walked by the conventional method.

A run's record (:class:`RunRecord`, ``runs/{run}.npz``) holds, per iteration (one leg step,
60 control samples), the pose S at its start as read from the simulator, the goal G, the joint
targets, the measured joints, the samples executed, and the planner's diagnostics; and per run
its number, status and reason. Run 0
is the paper's evaluation walk (``eval.start`` to ``eval.goal``); run r > 0 is pair r of the
stream ``datagen.seed`` (:func:`paperrepro.experiments.pairs.start_goal`).
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paperrepro.config import DatagenConfig, WalkSetup
from paperrepro.experiments.pairs import start_goal
from paperrepro.io import load_npz, save_npz
from paperrepro.jobs import slices
from paperrepro.learning.dataset import DatasetError
from paperrepro.paper import SAMPLES_PER_ITERATION
from paperrepro.planning.planner import ITERATIONS_PER_CYCLE, CrawlPlanner
from paperrepro.planning.zmp import signed_margin, support_polygon
from paperrepro.robot.model import N_JOINTS
from paperrepro.robot.stance import Robot
from paperrepro.sim.policies import PlannerPolicy
from paperrepro.sim.walker import WalkResult, WalkStatus, walk
from paperrepro.sim.world import World

RUN_FORMAT = 3  # bump when RunRecord's fields change
TIMING_FIELDS = ("plan_s", "wall_s")  # wall-clock measurements: the only fields that vary
ITERATION_FIELDS = (
    "cycle",
    "S",
    "G",
    "targets",
    "measured",
    "steps",
    "qp_solved",
    "qp_pruned",
    "qp_infeasible",
    "cost",
    "plan_s",
    "zmp_margin_min",
    "stride",
    "shift",
    "order",
    "decided",
)
RUN_FIELDS = ("run", "start", "goal", "status", "reason", "D_m", "sim_time_s", "wall_s")


def run_start_goal(
    setup: WalkSetup, datagen: DatagenConfig, run: int
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal (m) of run ``run``."""
    if run == 0:
        return np.array(setup.eval.start), np.array(setup.eval.goal)
    return start_goal(
        datagen.seed,
        run,
        datagen.min_distance,
        datagen.max_distance,
        sector=heading_sector(setup.eval.start, setup.eval.goal, datagen),
    )


def heading_sector(
    start: Sequence[float], goal: Sequence[float], datagen: DatagenConfig
) -> tuple[float, float]:
    """The goal headings the runs are drawn in, ``(centre, half)`` (rad): centred on the
    evaluation walk's direction ``start -> goal``, ``datagen.heading_half_width_deg`` either
    side (180: the whole circle)."""
    centre = math.atan2(goal[1] - start[1], goal[0] - start[0])
    return centre, math.radians(datagen.heading_half_width_deg)


def run_chunks(runs: int, runs_per_job: int) -> list[range]:
    """The runs ``0..runs-1`` in consecutive slices of ``runs_per_job`` (the last one shorter):
    the runs one data-generation job walks in one process (:func:`paperrepro.jobs.slices`:
    more or fewer runs change the last slice only).
    """
    if runs < 0 or runs_per_job < 1:
        raise ValueError(
            f"runs={runs}, runs_per_job={runs_per_job}: expected runs >= 0 and runs_per_job >= 1"
        )
    return slices(runs, runs_per_job)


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


@dataclass(frozen=True, eq=False)
class RunRecord:
    """One data-generation run, ``runs/{run}.npz``: ``k`` iterations (leg steps) of
    ``SAMPLES_PER_ITERATION`` control samples each.

    Per iteration: ``cycle (k,)`` the cycle it belongs to, ``S (k, 3)`` the pose at its start
    read from the simulator (x, y in m, yaw in rad), ``G (k, 2)`` the goal (m), ``targets`` and
    ``measured (k, 60, 12)`` the joint targets and measured angles (rad; NaN past the samples
    executed), ``steps (k,)`` the samples executed, the planner's ``qp_solved`` (QPs solved,
    bounds included), ``qp_pruned`` and ``qp_infeasible (k,)`` (assignments) counts,
    ``cost (k,)`` its COM cost, ``plan_s (k,)`` its planning time (s), ``zmp_margin_min (k,)``
    the smallest planned-ZMP margin (m), and the MIQP's choice: the cycle's ``stride (k,)``
    (m), the iteration's own ``shift (k,)`` (samples before its lift-off) and the cycle's leg
    ``order (k, 4)`` (0-based, in swing order), and ``decided (k,)``, the state it was chosen
    from (``"measured"`` or ``"nominal"``, ``planner.miqp.decide_from``). Per run: ``run``,
    ``start`` and ``goal (2,)`` (m), ``status`` and ``reason``, ``D_m`` (m), ``sim_time_s`` and
    ``wall_s`` (s). Its ``format`` array is :data:`RUN_FORMAT`.
    """

    cycle: np.ndarray
    S: np.ndarray
    G: np.ndarray
    targets: np.ndarray
    measured: np.ndarray
    steps: np.ndarray
    qp_solved: np.ndarray
    qp_pruned: np.ndarray
    qp_infeasible: np.ndarray
    cost: np.ndarray
    plan_s: np.ndarray
    zmp_margin_min: np.ndarray
    stride: np.ndarray
    shift: np.ndarray
    order: np.ndarray
    decided: np.ndarray
    run: int
    start: np.ndarray
    goal: np.ndarray
    status: WalkStatus
    reason: str
    D_m: float
    sim_time_s: float
    wall_s: float

    @classmethod
    def of(cls, run: int, result: WalkResult) -> RunRecord:
        """The record of run ``run``, walked as ``result`` by the planner policy."""
        per_step = SAMPLES_PER_ITERATION
        rows: dict[str, list] = {k: [] for k in ITERATION_FIELDS}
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
                rows["qp_solved"].append(plan.qp_count)
                rows["qp_pruned"].append(plan.certificate.pruned)
                rows["qp_infeasible"].append(plan.certificate.infeasible)
                rows["cost"].append(plan.com_solution.cost)
                rows["plan_s"].append(plan.plan_s)
                rows["zmp_margin_min"].append(margins[k])
                rows["stride"].append(plan.candidate.stride)
                rows["shift"].append(plan.candidate.shifts[k])
                rows["order"].append(plan.order)
                rows["decided"].append(plan.decided_from)
                if done < per_step:
                    break  # the walk stopped inside this iteration
        shapes = {
            "S": (0, 3),
            "G": (0, 2),
            "targets": (0, per_step, 12),
            "measured": (0, per_step, 12),
            "order": (0, ITERATIONS_PER_CYCLE),
        }
        arrays = {k: np.array(v) if v else np.zeros(shapes.get(k, (0,))) for k, v in rows.items()}
        return cls(
            **arrays,
            run=run,
            start=result.start,
            goal=result.goal,
            status=result.status,
            reason=result.reason,
            D_m=result.distance_m,
            sim_time_s=result.sim_time_s,
            wall_s=result.wall_s,
        )

    def npz_arrays(self) -> dict[str, np.ndarray]:
        """The arrays of the run's ``.npz``, as :meth:`to_npz` writes them."""
        return {
            **{k: getattr(self, k) for k in ITERATION_FIELDS},
            "format": np.array(RUN_FORMAT),
            "run": np.array(self.run),
            "start": self.start,
            "goal": self.goal,
            "status": np.array(self.status.value),
            "reason": np.array(self.reason),
            "D_m": np.array(self.D_m),
            "sim_time_s": np.array(self.sim_time_s),
            "wall_s": np.array(self.wall_s),
        }

    def to_npz(self, path: str | os.PathLike[str]) -> None:
        """Write the record atomically to ``path``."""
        save_npz(path, **self.npz_arrays())

    @classmethod
    def from_npz(cls, path: str | os.PathLike[str]) -> RunRecord:
        """Read and check ``runs/{run}.npz``; :class:`DatasetError` in one line naming it."""
        path = Path(path)
        raw = load_npz(path, DatasetError, "run file", tag=RUN_FORMAT)
        missing = [k for k in (*ITERATION_FIELDS, *RUN_FIELDS) if k not in raw]
        if missing:
            raise DatasetError(f"{path}: run file lacks {missing}: expected a generate_run record")
        n = len(raw["cycle"])
        targets = raw["targets"]
        if targets.ndim != 3 or targets.shape[0] != n or targets.shape[2] != N_JOINTS:
            raise DatasetError(
                f"{path}: targets has shape {targets.shape}: expected ({n}, samples, {N_JOINTS})"
            )
        expected = {k: (n,) for k in ITERATION_FIELDS} | {
            "S": (n, 3),
            "G": (n, 2),
            "targets": targets.shape,
            "measured": targets.shape,
            "order": (n, ITERATIONS_PER_CYCLE),
        }
        for k, want in expected.items():
            if raw[k].shape != want:
                raise DatasetError(
                    f"{path}: {k} has shape {raw[k].shape}: expected {want}, one row per iteration"
                )
        status = str(raw["status"])
        if status not in set(WalkStatus):
            raise DatasetError(
                f"{path}: status={status!r}: expected one of {[s.value for s in WalkStatus]}"
            )
        return cls(
            **{k: raw[k] for k in ITERATION_FIELDS},
            run=int(raw["run"]),
            start=raw["start"],
            goal=raw["goal"],
            status=WalkStatus(status),
            reason=str(raw["reason"]),
            D_m=float(raw["D_m"]),
            sim_time_s=float(raw["sim_time_s"]),
            wall_s=float(raw["wall_s"]),
        )


def generate_run(
    setup: WalkSetup, datagen: DatagenConfig, run: int, urdf_path: str | os.PathLike[str]
) -> RunRecord:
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
    return RunRecord.of(run, result)
