"""The footstep MIQP of recorded cycles, solved twice: exact enumeration and SCIP.

:func:`record_cycles` walks data-generation runs in PyBullet with the conventional method and
keeps every cycle's MIQP as the planner decided on it (built from the state
``planner.miqp.decide_from`` names). :func:`cross_check`
solves each with the planner's enumeration and with SCIP
(:mod:`paperrepro.planning.miqp_scip`) and reports both optima, assignments and times. The
test (``tests/experiments/test_miqp_check.py``) and ``benchmarks/miqp_scip.py`` use both.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
from dataclasses import dataclass

from paperrepro.config import DatagenConfig, WalkSetup
from paperrepro.experiments.datagen import run_start_goal
from paperrepro.planning import miqp_scip
from paperrepro.planning.cycle_miqp import CycleMiqp
from paperrepro.planning.planner import CrawlPlanner
from paperrepro.robot.stance import Robot
from paperrepro.sim.policies import PlannerPolicy
from paperrepro.sim.walker import walk
from paperrepro.sim.world import World

__all__ = ["Check", "cross_check", "record_cycles"]


def record_cycles(
    setup: WalkSetup,
    datagen: DatagenConfig,
    runs: Iterable[int],
    urdf_path: str | os.PathLike[str],
) -> list[CycleMiqp]:
    """The MIQP of every cycle that the conventional method planned in data-generation runs
    ``runs`` (walked as :func:`~paperrepro.experiments.datagen.generate_run` walks them)."""
    robot = Robot.from_config(setup.robot, setup.planner.gait)
    rate = setup.planner.gait.control_rate_hz
    problems: list[CycleMiqp] = []
    for run in runs:
        start, goal = run_start_goal(setup, datagen, run)
        policy = PlannerPolicy(CrawlPlanner(setup.planner, robot, setup.sim.gravity))
        with World(setup.sim, robot, urdf_path, rate) as world:
            result = walk(world, policy, setup.eval, start, goal, robot.stance.angles)
        problems.extend(cycle.command.plan.problem for cycle in result.cycles)
    return problems


@dataclass(frozen=True)
class Check:
    """One cycle solved both ways: objectives (m^2/s^3), assignment labels, seconds."""

    enumeration_objective: float
    scip_objective: float
    enumeration_label: str
    scip_label: str
    enumeration_s: float
    scip_s: float
    scip_nodes: int

    @property
    def relative_gap(self) -> float:
        """|SCIP - enumeration| over the enumeration's objective."""
        e = self.enumeration_objective
        return abs(self.scip_objective - e) / max(abs(e), 1e-12)


def cross_check(planner: CrawlPlanner, problem: CycleMiqp) -> Check:
    """Solve ``problem`` by the planner's enumeration and by SCIP."""
    t0 = time.perf_counter()
    a, _, certificate, _ = planner.solve_by_enumeration(problem)
    t1 = time.perf_counter()
    b, _, scip = miqp_scip.solve(problem)
    t2 = time.perf_counter()
    return Check(
        certificate.best_objective,
        scip.best_objective,
        problem.describe(a),
        problem.describe(b),
        t1 - t0,
        t2 - t1,
        scip.solved,
    )
