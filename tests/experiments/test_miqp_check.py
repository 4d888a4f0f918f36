"""The footstep MIQP of recorded cycles: the exact enumeration and SCIP find the same optimum.

Cycles are recorded from real PyBullet walks of data-generation runs. SCIP takes tens of
seconds on the default MIQP (12 assignments; benchmarks/miqp_scip.py measures it), so the
twenty-cycle check runs on a smaller MIQP of the same formulation (one leg order, two strides:
six assignments), and one recorded cycle is checked on the default MIQP itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from paperrepro.config import compose, eval_setup, walk_setup
from paperrepro.experiments.evaluation import run_walks
from paperrepro.experiments.miqp_check import cross_check, record_cycles
from paperrepro.planning.planner import CrawlPlanner
from paperrepro.robot.stance import Robot
from paperrepro.robot.urdf import write_urdf

SMALL = ["planner.gait.leg_order=fixed", "planner.miqp.stride_fractions=[1.0,0.5]"]
RTOL = 1e-6  # the tolerance on the objective


def recorded(overrides, runs, tmp_path):
    cfg = compose(overrides)
    urdf = tmp_path / "robot.urdf"
    write_urdf(cfg.robot, urdf)
    setup = walk_setup(cfg)
    robot = Robot.from_config(cfg.robot, cfg.planner.gait)
    planner = CrawlPlanner(cfg.planner, robot, cfg.sim.gravity)
    return planner, record_cycles(setup, cfg.datagen, runs, urdf)


def test_scip_finds_the_enumerations_optimum_on_twenty_recorded_cycles(tmp_path) -> None:
    planner, problems = recorded(SMALL, range(1, 5), tmp_path)
    assert len(problems) >= 20
    for problem in problems[:20]:
        check = cross_check(planner, problem)
        assert check.relative_gap <= RTOL, check
        assert check.scip_label == check.enumeration_label, check
    assert len(problems[0].assignments()) == 6


def test_scip_finds_the_optimum_of_a_recorded_default_miqp(tmp_path) -> None:
    planner, problems = recorded([], [0], tmp_path)
    problem = problems[-1]  # the paper's walk: its last cycle stops near the goal
    assert len(problem.assignments()) == 12
    check = cross_check(planner, problem)
    assert check.relative_gap <= RTOL, check
    assert check.scip_label == check.enumeration_label, check


@pytest.mark.parametrize("decide_from", ["measured", "nominal"])
def test_a_scip_planned_cycle_walks_like_the_enumerations(decide_from: str) -> None:
    """planner.miqp.solver=scip plans the same cycle: same assignment, targets within 1e-5.
    Under decide_from=nominal SCIP decides and piqp solves the chosen QP from the measured
    state; under measured SCIP's solution is the plan's."""
    over = [
        *SMALL,
        "planner.miqp.stride_fractions=[1.0]",
        f"planner.miqp.decide_from={decide_from}",
    ]
    plans = []
    for solver in ("enumerate", "scip"):
        cfg = compose([*over, f"planner.miqp.solver={solver}"])
        robot = Robot.from_config(cfg.robot, cfg.planner.gait)
        planner = CrawlPlanner(cfg.planner, robot, cfg.sim.gravity)
        pose = np.array([0.0, 0.0, cfg.planner.gait.hip_height, 0.0, 0.0, 0.0])
        feet = planner.stance.offsets + pose[:3]
        plans.append(
            planner.plan_cycle(
                pose, planner.stance.angles, np.zeros(3), feet, np.array([0.0, -0.25])
            )
        )
    enum, scip = plans
    assert scip.candidate == enum.candidate
    assert scip.decided_from == enum.decided_from == decide_from
    # SCIP solved the MIQP (no QP of piqp's), piqp then only the chosen QP under nominal.
    assert scip.qp_count == (1 if decide_from == "nominal" else 0) < enum.qp_count
    if decide_from == "measured":
        assert scip.com_solution.status.startswith("SCIP_")
        assert scip.com_solution.primal_residual <= 1e-7
    else:
        assert scip.com_solution.status == enum.com_solution.status == "PIQP_SOLVED"
    np.testing.assert_allclose(scip.joint_targets, enum.joint_targets, atol=1e-5)
    assert scip.certificate.best_objective == pytest.approx(
        enum.certificate.best_objective, rel=RTOL
    )


def test_cms_trials_walk_under_scip_as_the_workflow_runs_them(tmp_path) -> None:
    """The walk rule's setup: eval.scip_trials trials, the planner's MIQP solver SCIP."""
    cfg = compose(["eval.scip_trials=1", "eval.time_limit=4.0", *SMALL], profile="tiny")
    urdf = tmp_path / "robot.urdf"
    write_urdf(cfg.robot, urdf)
    setup = eval_setup(cfg, miqp_solver="scip", trials=cfg.eval.scip_trials)
    (summary,) = run_walks(setup, "cm", "trials", urdf, [tmp_path / "trial1.npz"])
    assert summary.cycles >= 1 and summary.method == "cm"
    assert summary.plan_ms_median > 100.0  # a SCIP solve, not the enumeration's milliseconds
