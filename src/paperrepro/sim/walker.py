"""The closed-loop walk of Algorithm 1: read S from the simulator, plan a cycle, execute it.

A policy (:mod:`paperrepro.sim.policies`: CM, the planner online; PM, the joint models) maps
the measured state and the goal to one cycle of joint targets. The walk ends ``reached`` by
its stop rule (``eval.stop_rule``): ``algorithm1``, as Algorithm 1 prints it, tests after each
cycle |G - S| of the S read at that cycle's start (step 2, tested at step 5), so the walk ends
after executing the first cycle that started within ``eval.stop_distance``; ``fresh`` tests
the S measured before each cycle and stops one cycle earlier (and walks no cycle from a start
already within the distance). It ends ``time_limit`` when the simulated time reaches
``eval.time_limit``, ``fell`` when the body tilts or sinks past the fall limits, and
``failed`` when the policy cannot produce a cycle (with the planner's or the IK's one-line
reason). Each cycle logs one progress line at INFO.

Up to the point where the fresh rule stops, an ``algorithm1`` walk is the ``fresh`` walk (a
fresh world and seeded noise make every walk deterministic), so each walk also reports the
fresh rule's end (:attr:`WalkResult.fresh_cycles`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from enum import StrEnum
from typing import Any, Protocol, Self, get_args

import numpy as np

from paperrepro.config import StopRule, WalkLimits
from paperrepro.planning.planner import CyclePlan, PlanningError
from paperrepro.robot.kinematics import JointLimitError, UnreachableError
from paperrepro.sim.world import Execution, Measurement, World

log = logging.getLogger(__name__)


STOP_RULES: tuple[str, ...] = get_args(StopRule)


class WalkStatus(StrEnum):
    """How a walk ended; the value is the text its records hold."""

    REACHED = "reached"
    TIME_LIMIT = "time_limit"
    FELL = "fell"
    FAILED = "failed"


@dataclass(frozen=True, eq=False)
class CycleCommand:
    """One cycle of targets from a policy: ``targets (n, 12)`` rad, ``stance (n, 4)`` bool."""

    targets: np.ndarray
    stance: np.ndarray
    compute_s: float  # wall time the policy took (planning or inference)
    plan: CyclePlan | None = None  # the planner's full plan, for CM


class Policy(Protocol):
    def __call__(self, state: Measurement, goal: np.ndarray) -> CycleCommand: ...


@dataclass(frozen=True, eq=False)
class CycleRecord:
    """What one cycle did: the state it started from and what was executed."""

    start: Measurement
    command: CycleCommand
    execution: Execution


@dataclass(frozen=True)
class WalkSummary:
    """A walk's figures (:meth:`WalkResult.summary`): distances in m, times in s, angles in rad.

    ``start``, ``goal`` and ``final`` are (x, y) m; ``stop_rule`` the rule the walk stopped by;
    ``D_m`` is D, the final base position's distance to the goal, resolved along the unit
    vector u from start to goal as ``D_along_m`` (signed: negative short of the goal, positive
    past it) and across it as ``D_across_m`` (signed: positive to the left of the direction of
    travel, i.e. u turned +90 deg about z), both None when start and goal coincide;
    ``D_stance_m`` is the final stance centre's distance to the goal. ``D_fresh_m``,
    ``cycles_fresh``, ``sim_time_fresh_s`` and ``T_paced_fresh_s`` are D, the cycles, the
    simulated time and T paced where the ``fresh`` rule ends the same walk (the walk's own
    under ``fresh``). ``T_s`` the wall time of the
    walk loop, of which ``compute_s`` planning or inference, ``physics_s`` physics and
    ``other_s`` the rest; ``T_paced_s`` the simulated time plus the compute; ``cycles`` the
    cycles executed and ``plan_ms_median`` their median compute (ms). The roll and pitch
    extremes are absolute and, ``*_rel_*``, relative to the start orientation;
    ``cop_inside_fraction`` is the share of supported samples whose centre of pressure lay
    inside the support polygon. The extremes, the median and the fraction are None for a walk
    without cycles (or without support). Rounded as the JSON of the records holds them.
    """

    status: WalkStatus
    reason: str
    start: tuple[float, ...]
    goal: tuple[float, ...]
    final: tuple[float, ...]
    stop_rule: str
    D_m: float
    D_along_m: float | None
    D_across_m: float | None
    D_stance_m: float
    D_fresh_m: float
    cycles_fresh: int
    sim_time_fresh_s: float
    T_paced_fresh_s: float
    T_s: float
    compute_s: float
    physics_s: float
    other_s: float
    sim_time_s: float
    T_paced_s: float
    cycles: int
    plan_ms_median: float | None
    roll_min: float | None
    roll_max: float | None
    pitch_min: float | None
    pitch_max: float | None
    roll_rel_min: float | None
    roll_rel_max: float | None
    pitch_rel_min: float | None
    pitch_rel_max: float | None
    cop_inside_fraction: float | None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the summary, keys in field order."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["status"] = self.status.value
        for name in _POINTS:
            out[name] = list(out[name])
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        """The summary of :meth:`to_dict`'s JSON object, or ValueError naming the missing or
        unknown keys or the bad status."""
        names = [f.name for f in fields(cls)]
        missing = [k for k in names if k not in data]
        extra = sorted(set(data) - set(names))
        problems = [f"lacks {missing}"] if missing else []
        problems += [f"has unknown keys {extra}"] if extra else []
        if problems:
            raise ValueError(f"summary {' and '.join(problems)}")
        values = dict(data)
        if values["status"] not in set(WalkStatus):
            raise ValueError(
                f"status={values['status']!r}: expected one of {[s.value for s in WalkStatus]}"
            )
        values["status"] = WalkStatus(values["status"])
        if values["stop_rule"] not in STOP_RULES:
            raise ValueError(
                f"stop_rule={values['stop_rule']!r}: expected one of {list(STOP_RULES)}"
            )
        for name in _POINTS:
            values[name] = tuple(values[name])
        return cls(**values)


_POINTS = ("start", "goal", "final")  # (x, y) m: tuples here, lists in JSON


@dataclass(frozen=True, eq=False)
class WalkResult:
    status: WalkStatus
    reason: str
    start: np.ndarray  # (2,) m
    goal: np.ndarray  # (2,) m
    final: np.ndarray  # (2,) base position at the end (m)
    wall_s: float  # T: wall time of the walk loop
    compute_s: float  # of which planning or inference
    physics_s: float  # of which physics
    sim_time_s: float  # simulated time of the walk (settling excluded)
    cycles: list[CycleRecord] = field(repr=False)
    stop_rule: StopRule  # the rule this walk stopped by
    final_stance: np.ndarray  # (2,) stance centre at the end (m)
    # Cycles the fresh rule would have walked (all of them when it does not stop the walk).
    fresh_cycles: int

    @property
    def distance_m(self) -> float:
        """D: distance from the final base position to the goal (m)."""
        return float(np.hypot(*(self.goal - self.final)))

    def along_across_m(self) -> tuple[float, float] | None:
        """The final error ``final - goal`` (m) along and across the start-goal line (signs as
        in :class:`WalkSummary`), or None when start and goal coincide."""
        line = self.goal - self.start
        length = float(np.hypot(*line))
        if length == 0.0:
            return None
        u = line / length
        error = self.final - self.goal
        return float(u @ error), float(u[0] * error[1] - u[1] * error[0])

    @property
    def fresh_end(self) -> tuple[np.ndarray, float, float]:
        """Where the fresh rule ends this walk: the base position (2,) m, the simulated time
        and the compute (s) of its first :attr:`fresh_cycles` cycles."""
        k = self.fresh_cycles
        compute = sum(c.command.compute_s for c in self.cycles[:k])
        if k == len(self.cycles):
            return self.final, self.sim_time_s, compute
        begin = self.cycles[0].start.sim_time_s
        return self.cycles[k].start.base_pos[:2], self.cycles[k].start.sim_time_s - begin, compute

    @property
    def paced_s(self) -> float:
        """T paced at real time: the simulated time plus the time the robot waits for its plans.

        A robot that executes in real time and computes each cycle before moving takes this
        long. We read the paper's T as this (a Gazebo walk timed at real time); the paper
        does not say how it measured T (docs/decisions.md).
        """
        return self.sim_time_s + self.compute_s

    @property
    def start_rpy(self) -> np.ndarray:
        """The nominal orientation: roll, pitch, yaw (rad) of the settled stance the walk
        started from (zeros for a walk without cycles). Table 6's tilt is relative to it."""
        return self.cycles[0].start.base_rpy.copy() if self.cycles else np.zeros(3)

    def concatenated(self, name: str) -> np.ndarray:
        """One execution array over the whole walk, e.g. ``base_pose`` ``(n, 6)``."""
        parts = [getattr(c.execution, name) for c in self.cycles]
        return np.concatenate(parts) if parts else np.zeros((0,))

    def summary(self) -> WalkSummary:
        """The walk's figures, rounded as its records hold them."""
        pose = self.concatenated("base_pose")
        if self.cycles:
            stance = np.concatenate([c.command.stance[: c.execution.samples] for c in self.cycles])
        else:
            stance = np.zeros((0, 4), dtype=bool)
        supported = stance.sum(axis=1) >= 3 if stance.size else np.zeros(0, dtype=bool)
        inside = self.concatenated("cop_inside")
        plan_ms = [1e3 * c.command.compute_s for c in self.cycles]

        rpy0 = self.start_rpy
        along_across = self.along_across_m()
        fresh_final, fresh_sim_s, fresh_compute_s = self.fresh_end

        def extreme(fn, column: int, relative: bool = False) -> float | None:
            if not len(pose):
                return None
            return round(float(fn(pose[:, column] - (rpy0[column - 3] if relative else 0.0))), 5)

        return WalkSummary(
            status=self.status,
            reason=self.reason,
            start=tuple(self.start.tolist()),
            goal=tuple(self.goal.tolist()),
            final=tuple(round(float(v), 5) for v in self.final),
            stop_rule=self.stop_rule,
            D_m=round(self.distance_m, 5),
            D_along_m=None if along_across is None else round(along_across[0], 5),
            D_across_m=None if along_across is None else round(along_across[1], 5),
            D_stance_m=round(float(np.hypot(*(self.goal - self.final_stance))), 5),
            D_fresh_m=round(float(np.hypot(*(self.goal - fresh_final))), 5),
            cycles_fresh=self.fresh_cycles,
            sim_time_fresh_s=round(fresh_sim_s, 4),
            T_paced_fresh_s=round(fresh_sim_s + fresh_compute_s, 4),
            T_s=round(self.wall_s, 4),
            compute_s=round(self.compute_s, 4),
            physics_s=round(self.physics_s, 4),
            other_s=round(self.wall_s - self.compute_s - self.physics_s, 4),
            sim_time_s=round(self.sim_time_s, 4),
            T_paced_s=round(self.paced_s, 4),
            cycles=len(self.cycles),
            plan_ms_median=round(float(np.median(plan_ms)), 3) if plan_ms else None,
            roll_min=extreme(np.min, 3),
            roll_max=extreme(np.max, 3),
            pitch_min=extreme(np.min, 4),
            pitch_max=extreme(np.max, 4),
            roll_rel_min=extreme(np.min, 3, True),
            roll_rel_max=extreme(np.max, 3, True),
            pitch_rel_min=extreme(np.min, 4, True),
            pitch_rel_max=extreme(np.max, 4, True),
            cop_inside_fraction=(
                round(float(inside[supported].mean()), 5) if supported.any() else None
            ),
        )


def walk(
    world: World,
    policy: Policy,
    limits: WalkLimits,
    start: np.ndarray,
    goal: np.ndarray,
    initial_angles: np.ndarray,
) -> WalkResult:
    """Walk from ``start`` to ``goal`` (m, (x, y)) in ``world`` under ``policy``, within
    Algorithm 1's ``limits`` (stop distance, time limit, fall limits), stopping by
    ``limits.stop_rule`` (see the module docstring): the dataset's runs and the evaluations
    alike."""
    stop_rule = limits.stop_rule
    if stop_rule not in STOP_RULES:
        raise ValueError(f"stop_rule={stop_rule!r}: expected one of {list(STOP_RULES)}")
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    ev = limits
    state = world.reset(start, 0.0, initial_angles)
    t_begin, sim_begin = time.perf_counter(), state.sim_time_s
    cycles: list[CycleRecord] = []
    fresh_cycles: int | None = None
    status = WalkStatus.TIME_LIMIT
    reason = f"simulated time reached eval.time_limit={ev.time_limit:g} s"
    while state.sim_time_s - sim_begin < ev.time_limit:
        left = float(np.hypot(*(goal - state.base_pos[:2])))
        if left < ev.stop_distance and fresh_cycles is None:
            fresh_cycles = len(cycles)
            if stop_rule == "fresh":
                status = WalkStatus.REACHED
                reason = f"|G - S| = {left:.4f} m < {ev.stop_distance:g} m"
                break
        try:
            command = policy(state, goal)
        except (PlanningError, UnreachableError, JointLimitError) as exc:
            status, reason = WalkStatus.FAILED, f"cycle {len(cycles) + 1}: {exc}"
            break
        execution = world.execute(command.targets, command.stance, ev.fall_angle, ev.fall_height)
        cycles.append(CycleRecord(state, command, execution))
        state = world.measure()
        log.info(
            "cycle %d: S = (%+.3f, %+.3f) m, |G - S| = %.3f m, compute %.1f ms, sim %.0f s",
            len(cycles),
            state.base_pos[0],
            state.base_pos[1],
            np.hypot(*(goal - state.base_pos[:2])),
            1e3 * command.compute_s,
            state.sim_time_s - sim_begin,
        )
        if execution.fell:
            status, reason = WalkStatus.FELL, f"cycle {len(cycles)}: {execution.fall_reason}"
            break
        # Algorithm 1, step 5: the S of step 2, read before the cycle just walked.
        if stop_rule == "algorithm1" and left < ev.stop_distance:
            status = WalkStatus.REACHED
            reason = (
                f"|G - S| = {left:.4f} m < {ev.stop_distance:g} m at the start of cycle "
                f"{len(cycles)} (Algorithm 1, step 5)"
            )
            break
    wall = time.perf_counter() - t_begin
    return WalkResult(
        status=status,
        reason=reason,
        start=start,
        goal=goal,
        final=state.base_pos[:2].copy(),
        wall_s=wall,
        compute_s=sum(c.command.compute_s for c in cycles),
        physics_s=sum(c.execution.physics_wall_s for c in cycles),
        sim_time_s=state.sim_time_s - sim_begin,
        cycles=cycles,
        stop_rule=stop_rule,
        final_stance=world.robot_spec.stance.centre(state.feet),
        fresh_cycles=len(cycles) if fresh_cycles is None else fresh_cycles,
    )
