"""The closed-loop walk in real PyBullet: the conventional method reaches its goal."""

from __future__ import annotations

import itertools
import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from paperrepro.apps.walk import WalkOptions, walk_once
from paperrepro.config import compose
from paperrepro.experiments.pairs import random_pairs, start_goal
from paperrepro.robot.stance import Robot
from paperrepro.sim.walker import WalkStatus, WalkSummary

KEYS = {
    "status",
    "stop_rule",
    "D_m",
    "D_along_m",
    "D_across_m",
    "D_stance_m",
    "D_fresh_m",
    "cycles_fresh",
    "sim_time_fresh_s",
    "T_paced_fresh_s",
    "T_s",
    "sim_time_s",
    "cycles",
    "plan_ms_median",
    "roll_min",
    "roll_max",
    "pitch_min",
    "pitch_max",
    "cop_inside_fraction",
}


def walk(tmp_path: Path, overrides=(), start=(0.0, 0.0), goal=(0.0, -0.25), trial=0):
    options = WalkOptions("cm", start, goal, False, trial=trial)
    return walk_once(options, compose(list(overrides)), tmp_path)


def test_the_papers_walk_reaches_the_goal_upright(tmp_path: Path) -> None:
    result = walk(tmp_path)
    s = result.summary()
    assert s.status is WalkStatus.REACHED and s.D_m < 0.15 and s.stop_rule == "algorithm1"
    assert max(abs(v) for v in (s.roll_min, s.roll_max, s.pitch_min, s.pitch_max)) < 0.1
    assert s.cop_inside_fraction >= 0.99
    # Progress every cycle, and the planner's footholds where the feet really went.
    left = [np.hypot(*(c.start.base_pos[:2] - result.goal)) for c in result.cycles]
    assert all(b < a - 0.05 for a, b in itertools.pairwise(left))
    for record in result.cycles:
        assert not record.execution.fell and not record.execution.other_contact.any()
    assert s.sim_time_s == pytest.approx(4.0 * s.cycles)
    assert KEYS <= set(s.to_dict())
    # The summary's JSON reads back as the same summary, and its text is the plain values'.
    assert WalkSummary.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    assert json.loads(json.dumps(s.to_dict()))["status"] == "reached"


def test_walks_are_deterministic(tmp_path: Path) -> None:
    a = walk(tmp_path, start=(0.1, 0.2), goal=(0.5, 0.0))
    b = walk(tmp_path, start=(0.1, 0.2), goal=(0.5, 0.0))
    np.testing.assert_array_equal(a.concatenated("base_pose"), b.concatenated("base_pose"))
    np.testing.assert_array_equal(a.concatenated("commanded"), b.concatenated("commanded"))


@pytest.mark.parametrize("trial", [1, 2])
def test_algorithm1_walks_the_fresh_walk_and_one_cycle_more(tmp_path: Path, trial: int) -> None:
    fresh = walk(tmp_path, ["eval.stop_rule=fresh"], trial=trial)
    printed = walk(tmp_path, ["eval.stop_rule=algorithm1"], trial=trial)
    f, p = fresh.summary(), printed.summary()
    assert f.stop_rule == "fresh" and p.stop_rule == "algorithm1"
    assert f.status is p.status is WalkStatus.REACHED
    # The printed rule's walk passes through the fresh walk and reports where it stopped.
    assert (p.D_fresh_m, p.cycles_fresh, p.sim_time_fresh_s) == (f.D_m, f.cycles, f.sim_time_s)
    assert (f.D_fresh_m, f.cycles_fresh, f.sim_time_fresh_s) == (f.D_m, f.cycles, f.sim_time_s)
    assert p.cycles == f.cycles + 1
    n = f.cycles * fresh.cycles[0].execution.samples
    np.testing.assert_array_equal(
        printed.concatenated("base_pose")[:n], fresh.concatenated("base_pose")
    )
    # Its last cycle started within the stop distance (the S of step 2), the one before not.
    left = [np.hypot(*(c.start.base_pos[:2] - printed.goal)) for c in printed.cycles]
    assert left[-1] < 0.15 <= left[-2] and "start of cycle" in p.reason
    # T paced where the fresh rule stops: its simulated time and the compute of its cycles
    # (wall times of this walk, not of the fresh one).
    compute = sum(c.command.compute_s for c in printed.cycles[: f.cycles])
    assert p.T_paced_fresh_s == pytest.approx(f.sim_time_s + compute, abs=1e-4)


def test_a_start_within_the_stop_distance_walks_one_cycle_as_printed(tmp_path: Path) -> None:
    fresh = walk(tmp_path, ["eval.stop_rule=fresh"], start=(0.0, -0.2)).summary()
    printed = walk(tmp_path, start=(0.0, -0.2)).summary()
    assert (fresh.status, fresh.cycles, printed.status, printed.cycles) == (
        "reached",
        0,
        "reached",
        1,
    )
    assert printed.cycles_fresh == 0 and printed.D_fresh_m == fresh.D_m
    assert fresh.sim_time_fresh_s == 0.0 and fresh.cop_inside_fraction is None


def test_d_is_resolved_along_and_across_the_start_goal_line(tmp_path: Path) -> None:
    # Unperturbed, the line is the -y axis; with free cycle ends the base rests sideways of the
    # stance centre, which the decomposition must show as an error across the line.
    result = walk(tmp_path, ["planner.gait.cycle_end=free", "planner.gait.leg_order=heading"])
    s = result.summary()
    assert len(result.cycles) >= 2
    assert np.hypot(s.D_along_m, s.D_across_m) == pytest.approx(s.D_m, abs=2e-5)
    # Walking -y, the base rests on the +x side (left of the direction of travel) and, after
    # its three cycles, past the goal (positive along).
    assert s.final[0] > 0.05 and s.D_across_m == pytest.approx(s.final[0], abs=1e-5)
    assert s.D_along_m == pytest.approx(s.goal[1] - s.final[1], abs=1e-5) and s.D_along_m > 0
    # The stance centre: the planner's reading of the measured feet, and where it put them.
    robot = Robot.from_config(compose().robot, compose().planner.gait)
    second = result.cycles[1]
    np.testing.assert_array_equal(
        robot.stance.centre(second.start.feet), second.command.plan.centre
    )
    planned = robot.stance.centre(result.cycles[-1].command.plan.feet[-1])
    assert np.hypot(*(result.final_stance - planned)) < 0.02  # the feet slip about 1 cm
    assert s.D_stance_m == pytest.approx(np.hypot(*(result.goal - result.final_stance)), abs=1e-5)
    assert s.D_stance_m < s.D_m - 0.03  # the base rests sideways of its stance


def test_time_limit_fall_and_failure_statuses(tmp_path: Path) -> None:
    timed = walk(tmp_path, ["eval.time_limit=5"], goal=(1.0, 0.0))
    assert timed.status == "time_limit" and len(timed.cycles) == 2
    # Femur and tibia motors of 0.05 N m cannot carry the body: it sinks in the first cycle.
    fell = walk(tmp_path, ["robot.joints.1.effort=0.05", "robot.joints.2.effort=0.05"])
    assert fell.status == "fell" and "base height" in fell.reason
    failed = walk(tmp_path, ["planner.qp.zmp_margin=0.2"])
    assert failed.status == "failed" and not failed.cycles
    assert failed.reason.startswith("cycle 1: no feasible cycle") and "\n" not in failed.reason


def test_pd_torque_actuator_walks_and_tilts_more(tmp_path: Path) -> None:
    stiff = walk(tmp_path).summary()
    soft = walk(tmp_path, ["sim.actuator=pd_torque", "sim.physics_hz=240"]).summary()
    assert soft.status == "reached"
    assert abs(soft.pitch_min) > abs(stiff.pitch_min)


def test_random_pairs_are_seeded_and_in_range() -> None:
    pairs = random_pairs(200, 7, 0.2, 1.0)
    np.testing.assert_array_equal(pairs, random_pairs(200, 7, 0.2, 1.0))
    distance = np.linalg.norm(pairs[:, 1] - pairs[:, 0], axis=1)
    assert distance.min() >= 0.2 and distance.max() <= 1.0
    heading = np.arctan2(*(pairs[:, 1] - pairs[:, 0]).T[::-1])
    assert np.histogram(heading, bins=4, range=(-np.pi, np.pi))[0].min() > 30  # all directions
    np.testing.assert_array_equal(start_goal(7, 150, 0.2, 1.0), pairs[150])  # index-seeded


def summary_dict(**changes) -> dict:
    """A walk summary's JSON object, as a record stores it."""
    figures = dict.fromkeys(f.name for f in fields(WalkSummary))
    figures.update(status="reached", reason="", start=[0.0, 0.0], goal=[0.0, -0.25])
    figures.update(final=[0.0, -0.2], cycles=3, stop_rule="algorithm1")
    return {**figures, **changes}


def test_summary_reads_back_its_json_and_refuses_other_keys() -> None:
    summary = WalkSummary.from_dict(summary_dict(D_m=0.05))
    assert summary.status is WalkStatus.REACHED
    assert summary.goal == (0.0, -0.25) and summary.D_m == 0.05
    assert list(summary.to_dict()) == [f.name for f in fields(WalkSummary)]
    assert WalkSummary.from_dict(summary.to_dict()) == summary
    with pytest.raises(ValueError, match=r"lacks \['D_m'\] and has unknown keys \['D_cm'\]"):
        data = summary_dict(D_cm=5.0)
        del data["D_m"]
        WalkSummary.from_dict(data)
    with pytest.raises(ValueError, match=r"^status='arrived': expected one of \['reached', "):
        WalkSummary.from_dict(summary_dict(status="arrived"))
    with pytest.raises(ValueError, match=r"^stop_rule='late': expected one of \['algorithm1', "):
        WalkSummary.from_dict(summary_dict(stop_rule="late"))
    assert [s.value for s in WalkStatus] == ["reached", "time_limit", "fell", "failed"]
