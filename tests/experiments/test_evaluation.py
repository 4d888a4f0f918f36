"""Evaluation walks: seeded perturbations, held-out pairs, records, and PM in real PyBullet."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from paperrepro.config import ConfigError, compose
from paperrepro.experiments.evaluation import (
    NoisyTargets,
    heldout_pairs,
    make_policy,
    perturbation,
    perturbed_walk,
    run_walks,
)
from paperrepro.io import save_npz
from paperrepro.robot.stance import Robot
from paperrepro.robot.urdf import write_urdf
from paperrepro.sim.records import WalkRecord, WalkRecordError, load_summaries
from paperrepro.sim.walker import CycleCommand, WalkStatus


def test_trial_perturbations_are_seeded_shared_and_distinct(cfg) -> None:
    a, b = perturbation(cfg.eval, "trials", 0), perturbation(cfg.eval, "trials", 0)
    np.testing.assert_array_equal(a.start_offset, b.start_offset)
    np.testing.assert_array_equal(a.joint_offsets, b.joint_offsets)
    other = perturbation(cfg.eval, "trials", 1)
    assert not np.allclose(a.start_offset, other.start_offset)
    heldout = perturbation(cfg.eval, "heldout", 0)
    assert not np.allclose(a.joint_offsets, heldout.joint_offsets)
    # The configured spreads: 200 draws of the 12 joint offsets have sd near 0.01 rad.
    offsets = np.array([perturbation(cfg.eval, "trials", t).joint_offsets for t in range(200)])
    assert offsets.std() == pytest.approx(cfg.eval.jitter_joints, rel=0.1)
    still = compose(["eval.jitter_xy=0", "eval.jitter_joints=0"])
    assert not perturbation(still.eval, "trials", 3).start_offset.any()


def test_noisy_targets_add_the_configured_noise_and_keep_the_rest() -> None:
    targets = np.zeros((240, 12))
    stance = np.ones((240, 4), dtype=bool)

    def policy(state, goal):
        return CycleCommand(targets, stance, 0.25)

    noisy = NoisyTargets(policy, 0.002, (0, 0, 4))(None, np.zeros(2))
    assert noisy.targets.std() == pytest.approx(0.002, rel=0.05)
    assert noisy.stance is stance and noisy.compute_s == 0.25
    again = NoisyTargets(policy, 0.002, (0, 0, 4))(None, np.zeros(2))
    np.testing.assert_array_equal(noisy.targets, again.targets)
    assert NoisyTargets(policy, 0.0, (0, 0, 4))(None, None).targets is targets


def test_heldout_pairs_are_not_training_runs(cfg) -> None:
    pairs = heldout_pairs(cfg)
    assert pairs.shape == (cfg.eval.heldout_pairs, 2, 2)
    distance = np.hypot(*(pairs[:, 1] - pairs[:, 0]).T)
    assert np.all((distance >= cfg.datagen.min_distance) & (distance <= cfg.datagen.max_distance))
    with pytest.raises(ConfigError, match=r"^eval.heldout_seed=0: expected a seed other than"):
        compose(["eval.heldout_seed=0"])
    # Drawn as the training runs are: in their heading sector when they have one.
    sector = heldout_pairs(compose(["datagen.heading_half_width_deg=30"]))
    headings = np.degrees(np.arctan2(*(sector[:, 1] - sector[:, 0]).T[::-1]))
    assert np.all((headings >= -120.0) & (headings <= -60.0)), headings
    np.testing.assert_array_equal(sector[:, 0], pairs[:, 0])


def test_cm_trials_are_recorded_and_repeat_exactly(tmp_path: Path) -> None:
    cfg = compose(["eval.trials=2"])
    urdf = tmp_path / "robot.urdf"
    write_urdf(cfg.robot, urdf)
    paths = [tmp_path / "a1.npz", tmp_path / "a2.npz"]
    summaries = run_walks(cfg, "cm", "trials", urdf, paths)
    assert [s.status for s in summaries] == [WalkStatus.REACHED, WalkStatus.REACHED]
    assert [s.index for s in summaries] == [1, 2] and summaries[0].method == "cm"
    assert load_summaries(paths) == summaries  # the records hold what the walks returned
    record = WalkRecord.from_npz(paths[0])
    n = len(record.t_s)
    assert record.commanded.shape == record.measured.shape == (n, 12)
    assert record.base_pose.shape == (n, 6)
    assert record.cycle_start.tolist() == list(range(0, n, 240))  # whole cycles of 240
    assert np.abs(record.measured - record.commanded).max() < 0.05  # the motors track
    assert record.summary.T_paced_s == pytest.approx(
        record.summary.sim_time_s + record.summary.compute_s, abs=1e-3
    )
    # Two trials differ; the same trial again is identical (timings aside).
    first, second = WalkRecord.from_npz(paths[0]), WalkRecord.from_npz(paths[1])
    assert not np.allclose(first.base_pose[:, :2], second.base_pose[:, :2][: len(first.t_s)])
    again = run_walks(cfg, "cm", "trials", urdf, [tmp_path / "b1.npz", tmp_path / "b2.npz"])
    np.testing.assert_array_equal(WalkRecord.from_npz(tmp_path / "b1.npz").measured, first.measured)
    timing = {"T_s", "compute_s", "physics_s", "other_s", "plan_ms_median"}
    timing |= {"T_paced_s", "T_paced_fresh_s"}
    strip = [
        {k: v for k, v in s.to_dict().items() if k not in timing} for s in (summaries[0], again[0])
    ]
    assert strip[0] == strip[1]
    # The summary's JSON keeps the metadata first, then the walk's figures.
    assert list(summaries[0].to_dict())[:6] == [
        "method",
        "epochs",
        "set",
        "index",
        "perturbation",
        "status",
    ]


def test_a_damaged_walk_record_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "w.npz"
    bad.write_bytes(b"garbage")
    with pytest.raises(WalkRecordError, match=r"w.npz: not a readable walk record"):
        WalkRecord.from_npz(bad)
    with pytest.raises(WalkRecordError, match=r"no such walk record"):
        WalkRecord.from_npz(tmp_path / "none.npz")
    n = 3
    arrays = {
        "format": np.array("paperrepro.walk/1"),
        "summary": np.array("{}"),
        "t_s": np.arange(1, n + 1) / 60.0,
        "base_pose": np.zeros((n, 6)),
        "commanded": np.zeros((n, 12)),
        "measured": np.zeros((n, 12)),
        "cycle_start": np.zeros(1, int),
        "cycle_compute_s": np.zeros(1),
        "rpy0": np.zeros(3),
    }
    cases = {
        "not a walk record: format='paperrepro.run/1': expected 'paperrepro.walk/1'": {
            **arrays,
            "format": np.array("paperrepro.run/1"),
        },
        "measured has shape (3, 11): expected (3, 12)": {
            **arrays,
            "measured": np.zeros((n, 11)),
        },
        "summary is not a JSON object": {**arrays, "summary": np.array("[1, 2")},
        "summary lacks ['status',": arrays,
    }
    for expected, raw in cases.items():
        save_npz(bad, **raw)
        with pytest.raises(WalkRecordError) as info:
            WalkRecord.from_npz(bad)
        message = str(info.value)
        assert message.startswith(f"{bad}: ") and expected in message and "\n" not in message


def test_pm_walks_a_real_robot_with_the_tiny_models(tiny_results: Path, tmp_path: Path) -> None:
    from paperrepro.config import load_config

    cfg = load_config(tiny_results / "config.yaml")
    robot = Robot.from_config(cfg.robot, cfg.planner.gait)
    policy = make_policy(cfg, robot, "pm", tiny_results / "models", 4)
    urdf = tiny_results / "robot" / "robot.urdf"
    start, goal = np.array([0.0, 0.0]), np.array([0.0, -0.25])
    result = perturbed_walk(cfg, robot, policy, urdf, start, goal, None)
    assert result.status in set(WalkStatus) and result.cycles
    for cycle in result.cycles:  # each cycle's targets are the models' output for its (S, G)
        expected = policy.models.cycle(cycle.start.base_pos[:2], result.goal)
        np.testing.assert_array_equal(cycle.command.targets, expected)
        assert cycle.command.compute_s < 0.05
    assert result.cycles[0].command.targets.shape == (240, 12)
    assert np.isfinite(result.distance_m)
