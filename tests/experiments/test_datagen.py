"""Data generation and cleaning: seeded runs, byte-identical repeats, dropped cycles, errors."""

from __future__ import annotations

import numpy as np
import pytest

from paperrepro.config import compose, walk_setup
from paperrepro.experiments.cycles import clean
from paperrepro.experiments.datagen import TIMING_FIELDS, generate_run, run_start_goal
from paperrepro.io import save_npz
from paperrepro.learning.dataset import DatasetError, load_dataset, save_dataset
from paperrepro.robot.urdf import write_urdf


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


def test_same_run_twice_gives_byte_identical_arrays(tiny) -> None:
    cfg, urdf, _ = tiny
    a = generate_run(walk_setup(cfg), cfg.datagen, 1, urdf)
    b = generate_run(walk_setup(cfg), cfg.datagen, 1, urdf)
    assert set(a) == set(b)
    for key in set(a) - set(TIMING_FIELDS):
        assert a[key].tobytes() == b[key].tobytes(), key
    assert str(a["status"]) == "reached"
    assert a["targets"].shape == (len(a["cycle"]), 60, 12)
    assert (a["steps"] == 60).all()


def test_cleaning_keeps_complete_cycles_and_counts_drops(tiny, tmp_path) -> None:
    cfg, urdf, _ = tiny
    record = generate_run(walk_setup(cfg), cfg.datagen, 0, urdf)
    complete = tmp_path / "0.npz"
    save_npz(complete, **record)
    cut = dict(record)  # the last cycle stopped after 30 samples of its third iteration
    last = np.flatnonzero(record["cycle"] == record["cycle"].max())
    keep = np.ones(len(record["cycle"]), dtype=bool)
    keep[last[3:]] = False
    for key in ("cycle", "S", "G", "targets", "measured", "steps"):
        cut[key] = record[key][keep]
    cut["steps"] = cut["steps"].copy()
    cut["steps"][-1] = 30
    partial = tmp_path / "1.npz"
    save_npz(partial, **cut)
    fell = dict(record, status=np.array("fell"), reason=np.array("roll"))
    fallen = tmp_path / "2.npz"
    save_npz(fallen, **fell)
    x, y, summary = clean([complete, partial, fallen])
    cycles = len(np.unique(record["cycle"]))
    assert summary["cycles_kept"] == len(x) == cycles + cycles - 1
    assert summary["dropped_because"] == {"fewer than 240 steps": 1, "run fell": cycles}
    assert summary["runs_by_status"] == {"fell": 1, "reached": 2}
    assert x.shape == (len(x), 4) and y.shape == (len(x), 240, 12)
    np.testing.assert_array_equal(x[0], [*record["S"][0, :2], 0.0, -0.25])
    np.testing.assert_array_equal(y[0], record["targets"][:4].reshape(240, 12))
    save_dataset(x, y, summary, tmp_path / "cycles.npz", tmp_path / "summary.json")
    x2, y2 = load_dataset(tmp_path / "cycles.npz")
    np.testing.assert_array_equal(x2, x)
    np.testing.assert_array_equal(y2, y)


def test_corrupt_or_truncated_run_file_is_one_line_naming_it(tiny, tmp_path) -> None:
    cfg, urdf, _ = tiny
    good = tmp_path / "0.npz"
    save_npz(good, **generate_run(walk_setup(cfg), cfg.datagen, 0, urdf))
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
        load_dataset(tmp_path / "cycles.npz")
