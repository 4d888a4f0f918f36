"""The conventional method's cycle plan: MIQP, COM spline, swing and IK together."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from paperrepro.config import Config, ConfigError, compose
from paperrepro.planning import com_checks, com_qp, gait
from paperrepro.planning.com_solve import solve_com
from paperrepro.planning.cycle_miqp import swing_effort
from paperrepro.planning.planner import CrawlPlanner, PlanningError
from paperrepro.planning.quintic import evaluate
from paperrepro.planning.zmp import support_polygon
from paperrepro.robot import kinematics as K
from paperrepro.robot.kinematics import UnreachableError
from paperrepro.robot.stance import Robot


def planner_for(cfg: Config, **options) -> CrawlPlanner:
    robot = Robot.from_config(cfg.robot, cfg.planner.gait)
    return CrawlPlanner(cfg.planner, robot, cfg.sim.gravity, **options)


@pytest.fixture(scope="module")
def planner(cfg: Config) -> CrawlPlanner:
    return planner_for(cfg)


def at_rest(planner: CrawlPlanner, xy=(0.0, 0.0)):
    pose = np.array([*xy, planner.cfg.gait.hip_height, 0.0, 0.0, 0.0])
    return pose, planner.stance.angles, np.zeros(3), planner.stance.offsets + pose[:3]


def test_cycle_plan_reproduces_feet_com_and_footholds(planner: CrawlPlanner) -> None:
    goal = np.array([0.0, -0.25])
    plan = planner.plan_cycle(*at_rest(planner), goal)
    assert plan.joint_targets.shape == (240, 12) and plan.feet.shape == (240, 4, 3)
    pose = np.column_stack([plan.base, np.zeros((240, 3))])
    # IK of the planned feet, back through FK, and the whole robot's COM on the spline.
    np.testing.assert_allclose(
        K.forward(planner.model, plan.joint_targets, pose), plan.feet, atol=1e-9
    )
    com = K.centre_of_mass(planner.model, plan.joint_targets, pose)
    np.testing.assert_allclose(com[:, :2], plan.com[:, :2], atol=1e-5)
    # One swing per leg, lasting what its step's shift leaves of the 60-sample step; the
    # last leg's swing also leaves the closing shift.
    closing = planner.cfg.gait.closing_samples
    swings = (~plan.stance).sum(axis=0)[list(plan.order)].tolist()
    expected = [60 - s for s in plan.candidate.shifts]
    assert swings == [*expected[:3], expected[3] - closing]
    assert plan.stance[-closing:].all()
    assert (plan.stance.sum(axis=1) >= 3).all()
    # Every foot ends on its foothold: nominal around the new stance centre.
    centre = plan.centre + plan.candidate.stride * plan.direction
    np.testing.assert_allclose(plan.feet[-1, :, :2], centre + planner.stance.offsets[:, :2])
    assert plan.candidate.stride == pytest.approx(0.10)
    np.testing.assert_allclose(plan.direction, [0.0, -1.0])


@pytest.mark.parametrize("cycle_end", ["canonical", "free"])
def test_planned_zmp_holds_between_samples(cycle_end: str) -> None:
    planner = planner_for(compose([f"planner.gait.cycle_end={cycle_end}"]))
    plan = planner.plan_cycle(*at_rest(planner), np.array([0.7, 0.4]))
    sol = plan.com_solution
    assert sol.continuity_residual <= 1e-8
    # Rebuild each segment's polygon from the plan itself: before its step's lift-off the
    # four feet, after it the three others, and the four new feet in the closing shift.
    before, feet = [], plan.feet[0].copy()
    for leg in plan.order:
        before.append(feet.copy())
        feet[leg] = plan.feet[-1, leg]
    halfplanes = []
    for seg in planner.segments:
        if seg.closing:
            halfplanes.append(support_polygon(feet[:, :2]).halfplanes)
            continue
        now, leg = before[seg.step], plan.order[seg.step]
        if seg.four_legged(plan.candidate.shifts[seg.step]):
            halfplanes.append(support_polygon(now[:, :2]).halfplanes)
        else:
            halfplanes.append(support_polygon(np.delete(now, leg, axis=0)[:, :2]).halfplanes)
    assert len(halfplanes) == sol.coeffs.shape[0]
    dense = 10 * planner.cfg.qp.zmp_samples_per_segment
    margin = planner.cfg.qp.zmp_margin
    # 21 check samples a segment leave a few um between samples (com_structure's note).
    assert com_checks.max_zmp_violation(sol, halfplanes, margin, dense) <= 1e-5


@pytest.mark.parametrize("goal", [(0.0, -0.25), (0.8, 0.3), (-0.4, 0.9), (0.05, 0.13)])
def test_pruned_miqp_equals_brute_force(planner: CrawlPlanner, goal) -> None:
    state = at_rest(planner, (0.02, -0.01))
    fast = planner.plan_cycle(*state, np.array(goal))
    slow = planner.plan_cycle(*state, np.array(goal), prune=False)
    assert fast.candidate == slow.candidate
    assert fast.certificate.best_objective == pytest.approx(slow.certificate.best_objective)
    problem = planner.cycle_miqp(*miqp_inputs(planner, state, goal))
    assignments = len(problem.assignments())
    assert assignments == 4 * 3  # leg orders x shared timings (one stride)
    assert slow.certificate.solved + slow.certificate.infeasible == assignments
    assert fast.certificate.solved <= slow.certificate.solved
    assert fast.qp_count < slow.qp_count
    np.testing.assert_array_equal(fast.joint_targets, slow.joint_targets)


def miqp_inputs(planner: CrawlPlanner, state, goal):
    """What :meth:`CrawlPlanner.cycle_miqp` takes, from a state as :func:`at_rest` gives."""
    pose, joints, vel, feet = state
    com = K.centre_of_mass(planner.model, joints, pose)
    start = np.column_stack([com[:2], vel[:2], np.zeros(2)])
    centre = planner.stance_centre(feet)
    return start, np.array(feet, dtype=float), centre, np.asarray(goal) - centre


def continue_from(plan):
    """The state a cycle's plan ends in: base pose, joints, at rest, feet."""
    pose = np.r_[plan.base[-1], np.zeros(3)]
    return pose, plan.joint_targets[-1], np.zeros(3), plan.feet[-1]


def test_canonical_cycles_end_at_rest_at_the_stance_centre(planner: CrawlPlanner) -> None:
    plan = planner.plan_cycle(*at_rest(planner, (0.02, -0.01)), np.array([0.8, 0.3]))
    centre = plan.centre + plan.candidate.stride * plan.direction
    np.testing.assert_allclose(plan.com[-1, :2], centre + planner.com_offset, atol=1e-9)
    np.testing.assert_allclose(plan.base[-1, :2], centre, atol=1e-5)
    sol = plan.com_solution
    for derivative in (1, 2):
        end = evaluate(sol.coeffs, sol.durations, np.array([np.sum(sol.durations)]), derivative)
        np.testing.assert_allclose(end, 0.0, atol=1e-8)
    # The pose the cycle ends in is the nominal stance about its centre.
    np.testing.assert_allclose(plan.joint_targets[-1], planner.stance.angles, atol=1e-4)


@pytest.mark.parametrize("goal", [(0.8, 0.3), (-0.4, 0.9)])
def test_a_canonical_cycle_after_a_cycle_plans_as_from_the_nominal_stance(goal) -> None:
    """(S, G) determine the targets: the second cycle equals a first cycle from the same
    stance centre; under the free end it does not (the base rests in the last triangle)."""
    differences = {}
    for cycle_end in ("canonical", "free"):
        # The free end rests the base off centre, where the MIQP's cheapest order can leave a
        # foot out of reach (IK limits are not in the MIQP): the free planner keeps its order.
        order = "miqp" if cycle_end == "canonical" else "heading"
        over = [f"planner.gait.cycle_end={cycle_end}", f"planner.gait.leg_order={order}"]
        planner = planner_for(compose(over))
        first = planner.plan_cycle(*at_rest(planner), np.array(goal))
        second = planner.plan_cycle(*continue_from(first), np.array(goal))
        centre = planner.stance_centre(first.feet[-1])
        fresh = planner.plan_cycle(*at_rest(planner, centre), np.array(goal))
        if cycle_end == "canonical":  # under free the start differs, and so may the choice
            assert second.candidate == fresh.candidate
        differences[cycle_end] = np.abs(second.joint_targets - fresh.joint_targets).max()
    assert differences["canonical"] < 1e-3
    assert differences["free"] > 0.05


def test_closing_shift_must_leave_the_last_leg_a_swing() -> None:
    with pytest.raises(ConfigError, match=r"^planner\.gait\.closing_samples=35: expected"):
        compose(["planner.gait.closing_samples=35"])
    compose(["planner.gait.closing_samples=35", "planner.gait.cycle_end=free"])


def test_plans_are_deterministic(planner: CrawlPlanner) -> None:
    a = planner.plan_cycle(*at_rest(planner), np.array([0.3, 0.3]))
    b = planner_for(compose()).plan_cycle(*at_rest(planner), np.array([0.3, 0.3]))
    np.testing.assert_array_equal(a.joint_targets, b.joint_targets)


def test_the_planner_solves_each_candidate_with_the_function_it_is_given(planner) -> None:
    problems = []

    def recording(qp: com_qp.ComQp) -> com_qp.ComSolution:
        problems.append(qp)
        return solve_com(qp)

    state, goal = at_rest(planner, (0.01, 0.0)), np.array([0.6, -0.2])
    plan = planner_for(compose(), solve=recording).plan_cycle(*state, goal)
    np.testing.assert_array_equal(
        plan.joint_targets, planner.plan_cycle(*state, goal).joint_targets
    )
    assert len(problems) == plan.qp_count
    assert all(qp.structure is planner.structure for qp in problems)  # one knot grid
    assert problems[0].labels[0] == "iteration 1 samples 0-15"
    # A solve function that demands a margin no polygon leaves: no cycle, and the reason is
    # the diagnosis of the real solve.
    strict = planner_for(compose(), solve=lambda qp: solve_com(replace(qp, margin=0.2)))
    with pytest.raises(PlanningError, match=r"ZMP support polygon.*margin 0\.2 m"):
        strict.plan_cycle(*state, goal)


def test_infeasible_request_is_one_line_naming_iteration_and_family() -> None:
    tight = planner_for(compose(["planner.qp.zmp_margin=0.2"]))
    with pytest.raises(PlanningError) as info:
        tight.plan_cycle(*at_rest(tight), np.array([0.0, -0.5]))
    message = str(info.value)
    assert "\n" not in message
    assert "all 12 discrete assignments are infeasible" in message
    assert "iteration 1" in message and "ZMP support polygon" in message


def test_unreachable_stance_is_one_line_naming_the_leg() -> None:
    with pytest.raises(UnreachableError, match=r"^leg 1: foot 0\.\d+ m out of reach"):
        planner_for(compose(["planner.gait.foot_reach=0.45"]))


def test_a_fixed_leg_order_swings_the_same_legs_at_every_heading() -> None:
    fixed = planner_for(compose(["planner.gait.leg_order=fixed"]))
    by_heading = planner_for(compose(["planner.gait.leg_order=heading"]))
    orders, heading_orders = set(), set()
    for angle in np.radians([0.0, 80.0, 170.0, 260.0]):
        goal = 0.5 * np.array([np.cos(angle), np.sin(angle)])
        orders.add(fixed.plan_cycle(*at_rest(fixed), goal).order)
        heading_orders.add(by_heading.plan_cycle(*at_rest(by_heading), goal).order)
    assert orders == {fixed.fixed_order} and len(heading_orders) == 4


def test_the_miqp_chooses_the_leg_order_by_cost() -> None:
    """Under leg_order=miqp the order varies with the heading, and each chosen order costs
    no more than the fixed order's plan (the fixed order is one of the MIQP's candidates)."""
    chooser = planner_for(compose())
    fixed = planner_for(compose(["planner.gait.leg_order=fixed"]))
    orders = set()
    for angle in np.radians(np.arange(0.0, 360.0, 45.0)):
        goal = 0.5 * np.array([np.cos(angle), np.sin(angle)])
        plan = chooser.plan_cycle(*at_rest(chooser), goal)
        alone = fixed.plan_cycle(*at_rest(fixed), goal)
        assert plan.certificate.best_objective <= alone.certificate.best_objective + 1e-9
        orders.add(plan.order)
    assert len(orders) == 4 and chooser.fixed_order in orders


def test_per_step_timing_lets_each_step_lift_off_on_its_own() -> None:
    """Each step's lift-off is its own choice: the optimum is no worse than the best shared
    timing's, and the swings last what each step's shift leaves."""
    over = ["planner.gait.leg_order=fixed", "planner.miqp.stride_fractions=[1.0]"]
    per_step = planner_for(compose([*over, "planner.miqp.switch_timing=per_step"]))
    shared = planner_for(compose(over))
    goal = np.array([0.3, -0.4])
    a = per_step.plan_cycle(*at_rest(per_step), goal)
    b = shared.plan_cycle(*at_rest(shared), goal)
    assert len(set(b.candidate.shifts)) == 1
    assert a.certificate.best_objective <= b.certificate.best_objective + 1e-9
    assert a.certificate.candidates == 3**4 and b.certificate.candidates == 3
    swings = (~a.stance).sum(axis=0)[list(a.order)]
    assert swings[0] == 60 - a.candidate.shifts[0]


def test_the_swing_cost_is_the_sampled_paths_squared_acceleration() -> None:
    """SWING_A, SWING_B: the closed form against finite differences of the swing path."""
    samples, seconds, height = 20000, 0.6, 0.04
    lift, land = np.array([0.0, 0.0, 0.0]), np.array([0.06, 0.08, 0.0])
    path = gait.swing_trajectory(lift, land, samples, height)
    path = np.vstack([lift, path])
    dt = seconds / samples
    acc = np.diff(path, n=2, axis=0) / dt**2
    numeric = float(np.sum(acc**2) * dt)
    closed = float(swing_effort(np.hypot(0.06, 0.08), height, seconds))
    assert numeric == pytest.approx(closed, rel=1e-3)


def heading_goal(degrees: float, distance: float = 0.5) -> np.ndarray:
    angle = np.radians(degrees)
    return distance * np.array([np.cos(angle), np.sin(angle)])


@pytest.mark.parametrize("degrees", [-99.2, -99.8])
def test_a_nominal_decision_ignores_the_measured_state_near_a_tie(degrees) -> None:
    """Near -99.5 deg two leg orders cost about the same from rest: a COM velocity of 1 cm/s
    decides between them when the measured state decides, and decides nothing under
    decide_from=nominal, whose choice is the one from rest at the same stance centre."""
    measured = planner_for(compose(["planner.miqp.decide_from=measured"]))
    nominal = planner_for(compose(["planner.miqp.decide_from=nominal"]))
    pose, joints, _, feet = at_rest(measured)
    goal = heading_goal(degrees)
    from_rest = measured.plan_cycle(pose, joints, np.zeros(3), feet, goal)
    # From rest the measured state is the nominal one: the same cycle bit for bit.
    nominal_rest = nominal.plan_cycle(pose, joints, np.zeros(3), feet, goal)
    np.testing.assert_array_equal(nominal_rest.joint_targets, from_rest.joint_targets)
    flips = 0
    for velocity in ([0.01, 0.0, 0.0], [-0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, -0.01, 0.0]):
        moving = np.array(velocity)
        a = measured.plan_cycle(pose, joints, moving, feet, goal)
        b = nominal.plan_cycle(pose, joints, moving, feet, goal)
        flips += a.order != from_rest.order
        assert a.decided_from == "measured" and b.decided_from == "nominal"
        assert b.candidate == from_rest.candidate
        # The nominal MIQP's certificate, the measured state's QP for the chosen assignment.
        assert b.certificate.best_objective == pytest.approx(
            from_rest.certificate.best_objective, rel=1e-9
        )
        np.testing.assert_allclose(b.com_solution.coeffs[0, :, 4], velocity[:2], atol=1e-9)
    assert flips >= 1


def test_a_nominal_decision_without_a_solution_from_the_measured_state_falls_back() -> None:
    """Where the nominal choice's QP fails from the measured state, the measured state's
    MIQP decides, and the plan says so."""
    cfg = compose(["planner.miqp.decide_from=nominal"])
    seen = {"measured": 0}

    def refuse_first_measured(qp: com_qp.ComQp) -> com_qp.ComSolution:
        if np.any(qp.start[:, 1] != 0.0):  # the nominal start is at rest
            seen["measured"] += 1
            if seen["measured"] == 1:
                raise com_qp.ComQpSolverError("refused for the test")
        return solve_com(qp)

    planner = planner_for(cfg, solve=refuse_first_measured)
    pose, joints, _, feet = at_rest(planner)
    plan = planner.plan_cycle(pose, joints, np.array([0.01, 0.0, 0.0]), feet, heading_goal(-60))
    assert plan.decided_from == "measured"
    assert seen["measured"] > 1
    alone = planner_for(compose(["planner.miqp.decide_from=measured"])).plan_cycle(
        pose, joints, np.array([0.01, 0.0, 0.0]), feet, heading_goal(-60)
    )
    assert plan.candidate == alone.candidate
    np.testing.assert_array_equal(plan.joint_targets, alone.joint_targets)
