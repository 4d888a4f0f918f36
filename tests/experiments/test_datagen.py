"""Data generation and cleaning: seeded runs, byte-identical repeats, dropped cycles, errors."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest

from paperrepro.config import ConfigError, compose, walk_setup
from paperrepro.experiments.cycles import clean, heading_arc_deg
from paperrepro.experiments.datagen import (
    ITERATION_FIELDS,
    TIMING_FIELDS,
    RunRecord,
    generate_run,
    run_chunks,
    run_start_goal,
)
from paperrepro.io import save_npz
from paperrepro.learning.dataset import Dataset, DatasetError, save_dataset
from paperrepro.planning.cycle_miqp import assignment_label
from paperrepro.robot.urdf import write_urdf
from paperrepro.sim.walker import WalkStatus


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    cfg = compose(profile="tiny")
    folder = tmp_path_factory.mktemp("runs")
    urdf = folder / "robot.urdf"
    write_urdf(cfg.robot, urdf)
    return cfg, urdf, folder


def test_run_zero_is_the_papers_walk_and_others_are_seeded(tiny) -> None:
    cfg, _, _ = tiny
    start, goal = run_start_goal(walk_setup(cfg), cfg.datagen, 0)
    assert start.tolist() == [0.0, 0.0] and goal.tolist() == [0.0, -0.25]
    s1, g1 = run_start_goal(walk_setup(cfg), cfg.datagen, 1)
    assert cfg.datagen.min_distance <= np.hypot(*(g1 - s1)) <= cfg.datagen.max_distance
    np.testing.assert_array_equal(run_start_goal(walk_setup(cfg), cfg.datagen, 1)[1], g1)


def test_goal_headings_in_a_sector_round_the_papers_walk_move_only_the_heading() -> None:
    from paperrepro.experiments.pairs import start_goal

    whole = compose(["datagen.heading_half_width_deg=180"])
    sector = compose(["datagen.heading_half_width_deg=40"])
    for run in range(1, 60):
        s, g = run_start_goal(walk_setup(whole), whole.datagen, run)
        # 180 draws what the draw did before the key: the whole circle, the same numbers.
        old = start_goal(whole.datagen.seed, run, 0.2, 1.25)
        np.testing.assert_array_equal(np.concatenate([s, g]), np.concatenate(old))
        s40, g40 = run_start_goal(walk_setup(sector), sector.datagen, run)
        np.testing.assert_array_equal(s40, s)  # same start and distance, only the heading moves
        assert np.hypot(*(g40 - s40)) == pytest.approx(np.hypot(*(g - s)), abs=1e-12)
        heading = np.degrees(np.arctan2(*(g40 - s40)[::-1]))  # the walk (0,0)->(0,-0.25): -90
        assert -130.0 <= heading <= -50.0, (run, heading)
        # the same uniform draw, scaled into the sector
        expected = -90.0 + np.degrees(np.arctan2(*(g - s)[::-1])) * 40.0 / 180.0
        assert heading == pytest.approx(expected, abs=1e-9)
    default = compose()  # the default profile: a quarter circle round the paper's walk
    pairs = [run_start_goal(walk_setup(default), default.datagen, run) for run in range(200)]
    headings = [np.degrees(np.arctan2(g[1] - s[1], g[0] - s[0])) for s, g in pairs]
    assert -135.0 <= min(headings) < -130.0 and -50.0 < max(headings) <= -45.0
    assert compose(profile="paper").datagen.heading_half_width_deg == 180.0  # the whole circle
    with pytest.raises(ConfigError, match=r"heading_half_width_deg=200"):
        compose(["datagen.heading_half_width_deg=200"])
    with pytest.raises(ConfigError, match=r"^datagen.heading_half_width_deg=40: expected 180"):
        compose(["datagen.heading_half_width_deg=40", "eval.goal=[0,0]"])


def test_the_goal_headings_arc_is_the_shortest_that_holds_them_all() -> None:
    arc = heading_arc_deg(np.radians([-135.0, -90.0, -45.5]))
    assert arc == pytest.approx({"from": -135.0, "to": -45.5, "span": 89.5})
    arc = heading_arc_deg(np.radians([170.0, -170.0, 179.0, 175.0]))  # across 180 deg
    assert arc == pytest.approx({"from": 170.0, "to": -170.0, "span": 20.0})
    assert heading_arc_deg(np.radians([10.0])) == pytest.approx({"from": 10, "to": 10, "span": 0})
    whole = heading_arc_deg(np.random.default_rng(0).uniform(-np.pi, np.pi, 200))
    assert 340.0 < whole["span"] < 360.0
    with pytest.raises(ValueError, match="no headings given"):
        heading_arc_deg(np.array([]))


def test_same_run_twice_gives_byte_identical_arrays(tiny) -> None:
    cfg, urdf, _ = tiny
    first = generate_run(walk_setup(cfg), cfg.datagen, 1, urdf)
    a = first.npz_arrays()
    b = generate_run(walk_setup(cfg), cfg.datagen, 1, urdf).npz_arrays()
    assert list(a) == list(b)
    for key in set(a) - set(TIMING_FIELDS):
        assert a[key].dtype == b[key].dtype and a[key].tobytes() == b[key].tobytes(), key
    assert first.status is WalkStatus.REACHED and first.run == 1
    assert first.targets.shape == (len(first.cycle), 60, 12)
    assert (first.steps == 60).all()


def test_runs_are_sliced_in_fixed_steps_the_last_slice_shorter() -> None:
    assert run_chunks(7, 3) == [range(0, 3), range(3, 6), range(6, 7)]
    assert run_chunks(6, 3) == [range(0, 3), range(3, 6)]
    assert run_chunks(2, 10) == [range(0, 2)]
    assert run_chunks(1, 1) == [range(0, 1)]
    # More runs leave every slice but the last as it was.
    assert run_chunks(8, 3)[:2] == run_chunks(7, 3)[:2]
    with pytest.raises(ValueError, match=r"runs_per_job=0: expected"):
        run_chunks(5, 0)


def test_a_run_walked_after_others_in_one_process_equals_one_walked_alone(tiny) -> None:
    """A job walks a slice of runs in one process: run 2 after runs 0 and 1 there, byte for
    byte the run 2 of a fresh process (the workflow's one-run job before slicing)."""
    cfg, urdf, folder = tiny
    alone = folder / "alone2.npz"
    code = (
        "import sys; from paperrepro.config import compose, walk_setup; "
        "from paperrepro.experiments.datagen import generate_run; "
        "cfg = compose(profile='tiny'); "
        "generate_run(walk_setup(cfg), cfg.datagen, 2, sys.argv[1]).to_npz(sys.argv[2])"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(urdf), str(alone)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    setup = walk_setup(cfg)
    for run in (0, 1):
        generate_run(setup, cfg.datagen, run, urdf)
    after = generate_run(setup, cfg.datagen, 2, urdf).npz_arrays()
    fresh = RunRecord.from_npz(alone).npz_arrays()
    assert list(after) == list(fresh)
    for key in set(after) - set(TIMING_FIELDS):
        assert after[key].dtype == fresh[key].dtype, key
        assert after[key].tobytes() == fresh[key].tobytes(), key


@pytest.fixture(scope="module")
def run0(tiny) -> RunRecord:
    cfg, urdf, _ = tiny
    return generate_run(walk_setup(cfg), cfg.datagen, 0, urdf)


def test_run_record_reads_back_what_it_wrote(run0, tmp_path) -> None:
    path = tmp_path / "0.npz"
    run0.to_npz(path)
    again = RunRecord.from_npz(path)
    for key, array in run0.npz_arrays().items():
        back = again.npz_arrays()[key]
        assert back.dtype == array.dtype and back.tobytes() == array.tobytes(), key
    assert again.status is WalkStatus.REACHED and isinstance(again.reason, str)


def test_a_foreign_or_incomplete_run_file_is_one_line(run0, tmp_path) -> None:
    arrays = run0.npz_arrays()
    cases = {
        "format=2: expected 3": {**arrays, "format": np.array(2)},
        "format='3': expected 3": {**arrays, "format": np.array("3")},
        "run file lacks ['cost']": {k: v for k, v in arrays.items() if k != "cost"},
        "decided has shape (3,): expected": {**arrays, "decided": arrays["decided"][:3]},
        "steps has shape (3,): expected": {**arrays, "steps": arrays["steps"][:3]},
        "order has shape (12,): expected": {**arrays, "order": arrays["order"][:, 0]},
        "status='lost': expected one of": {**arrays, "status": np.array("lost")},
    }
    for expected, bad in cases.items():
        path = tmp_path / "0.npz"
        save_npz(path, **bad)
        with pytest.raises(DatasetError) as info:
            RunRecord.from_npz(path)
        message = str(info.value)
        assert message.startswith(f"{path}: ") and expected in message and "\n" not in message


def test_cleaning_refuses_a_copied_or_repeated_run_file(run0, tmp_path) -> None:
    runs = tmp_path / "runs"
    run0.to_npz(runs / "0.npz")
    dataclasses.replace(run0, run=1).to_npz(runs / "1.npz")
    shutil.copy(runs / "0.npz", runs / "2.npz")  # run 2 lost, run 0 copied in its place
    with pytest.raises(DatasetError, match=r"2.npz: run=0: expected run 2 as its file name says"):
        clean([runs / "0.npz", runs / "1.npz", runs / "2.npz"])
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(runs / "1.npz", copy / "1.npz")
    with pytest.raises(DatasetError, match=r"copy/1.npz: run=1: already given as .*runs/1.npz"):
        clean([runs / "0.npz", runs / "1.npz", copy / "1.npz"])
    _, summary = clean([runs / "0.npz", runs / "1.npz"])
    assert summary["runs"] == 2 and summary["runs_by_status"] == {"reached": 2}


def test_cleaning_keeps_complete_cycles_and_counts_drops(run0, tmp_path) -> None:
    record = run0
    complete = tmp_path / "0.npz"
    record.to_npz(complete)
    # Run 1: the last cycle stopped after 30 samples of its third iteration.
    last = np.flatnonzero(record.cycle == record.cycle.max())
    keep = np.ones(len(record.cycle), dtype=bool)
    keep[last[3:]] = False
    cut = {key: getattr(record, key)[keep] for key in ITERATION_FIELDS}
    cut["steps"] = cut["steps"].copy()
    cut["steps"][-1] = 30
    partial = tmp_path / "1.npz"
    dataclasses.replace(record, run=1, **cut).to_npz(partial)
    fallen = tmp_path / "2.npz"
    dataclasses.replace(record, run=2, status=WalkStatus.FELL, reason="roll").to_npz(fallen)
    dataset, summary = clean([complete, partial, fallen])
    x, y = dataset.X, dataset.Y
    cycles = len(np.unique(record.cycle))
    assert summary["cycles_kept"] == len(x) == cycles + cycles - 1
    assert summary["dropped_because"] == {"fewer than 240 steps": 1, "run fell": cycles}
    assert summary["runs_by_status"] == {"fell": 1, "reached": 2}
    assert x.shape == (len(x), 4) and y.shape == (len(x), 240, 12)
    np.testing.assert_array_equal(x[0], [*record.S[0, :2], 0.0, -0.25])
    np.testing.assert_array_equal(y[0], record.targets[:4].reshape(240, 12))
    # Provenance: run 0's cycles, then run 1's but its cut last one; run 2 fell.
    np.testing.assert_array_equal(dataset.run, [0] * cycles + [1] * (cycles - 1))
    np.testing.assert_array_equal(dataset.cycle, [*range(cycles), *range(cycles - 1)])
    np.testing.assert_array_equal(dataset.first, dataset.cycle == 0)
    assert summary["cycles_first"] == 2
    # Runs 0 and 1 start alike: their goal headings (S -> G at the start) span no arc.
    heading = np.degrees(np.arctan2(-0.25 - record.S[0, 1], 0.0 - record.S[0, 0]))
    arc = summary["goal_headings_deg"]
    assert arc["span"] == 0.0 and arc["from"] == arc["to"] == pytest.approx(heading, abs=1e-9)
    for r, c in [(0, 0), (1, cycles - 2)]:  # any cycle traces back to its run's iterations
        row = np.flatnonzero((dataset.run == r) & (dataset.cycle == c))[0]
        rows = np.flatnonzero(record.cycle == c)
        np.testing.assert_array_equal(dataset.Y[row], record.targets[rows].reshape(240, 12))
    # Each kept cycle's assignment, as the run recorded it: its order, stride and the shift
    # of each of its four iterations.
    rows = np.flatnonzero(record.cycle == 0)
    first = assignment_label(record.order[0], record.stride[0], record.shift[rows])
    assert sum(summary["assignments"].values()) == len(x)
    assert first in summary["assignments"]
    label = assignment_label(np.array([0, 1, 3, 2]), 0.1, np.array([25, 15, 20, 25]))
    assert label == "legs 1-2-4-3, stride 0.100 m, shifts 25-15-20-25"
    assert np.all(record.order == record.order[rows[0]], where=(record.cycle == 0)[:, None])
    orders = summary["cycles_by_leg_order"]
    assert sum(orders.values()) == len(x) and set(orders) == set(
        summary["floor_by_leg_order_rmse_rad"]
    )
    # The state each kept cycle's assignment was chosen from, as its first iteration recorded.
    expected = Counter(
        str(record.decided[np.flatnonzero(record.cycle == c)[0]]) for c in dataset.cycle
    )
    assert summary["cycles_by_decision"] == dict(expected) and sum(expected.values()) == len(x)
    assert set(expected) <= {"measured", "nominal"}
    assert summary["floor_neighbours"] >= 1 and summary["floor_rmse_rad"] >= 0.0
    assert summary["floor_pair_radius_m"] == 0.01
    assert summary["floor_pairs"] >= summary["floor_pairs_same_order"] >= 0
    save_dataset(dataset, summary, tmp_path / "cycles.npz", tmp_path / "summary.json")
    again = Dataset.from_npz(tmp_path / "cycles.npz")
    for key, array in dataset.npz_arrays().items():
        back = again.npz_arrays()[key]
        assert back.dtype == array.dtype and back.tobytes() == array.tobytes(), key


def test_corrupt_or_truncated_run_file_is_one_line_naming_it(run0, tmp_path) -> None:
    good = tmp_path / "0.npz"
    run0.to_npz(good)
    truncated = tmp_path / "1.npz"
    truncated.write_bytes(good.read_bytes()[:500])
    garbage = tmp_path / "2.npz"
    garbage.write_text("not a zip file")
    for bad in (truncated, garbage, tmp_path / "missing.npz"):
        with pytest.raises(DatasetError) as info:
            clean([good, bad])
        message = str(info.value)
        assert message.startswith(str(bad)) and "\n" not in message
    with pytest.raises(DatasetError, match="no such dataset file"):
        Dataset.from_npz(tmp_path / "cycles.npz")
