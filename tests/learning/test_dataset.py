"""The dataset file: what it writes it reads back, with provenance; damaged or foreign files
and inconsistent arrays are one-line errors naming them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from paperrepro.io import save_npz
from paperrepro.learning.dataset import Dataset, DatasetError, save_dataset
from paperrepro.learning.trainer import load_joint


def _dataset(n: int = 6) -> Dataset:
    rng = np.random.default_rng(0)
    cycle = np.array([0, 1, 2, 0, 1, 0][:n], dtype=np.int64)
    return Dataset(
        X=rng.normal(size=(n, 4)),
        Y=rng.normal(size=(n, 240, 12)),
        run=np.array([0, 0, 0, 3, 3, 5][:n], dtype=np.int64),
        cycle=cycle,
        first=cycle == 0,
    )


def test_the_dataset_reads_back_what_it_wrote(tmp_path) -> None:
    dataset = _dataset()
    save_dataset(dataset, {"cycles_kept": 6}, tmp_path / "cycles.npz", tmp_path / "summary.json")
    again = Dataset.from_npz(tmp_path / "cycles.npz")
    for key, array in dataset.npz_arrays().items():
        back = again.npz_arrays()[key]
        assert back.dtype == array.dtype and back.tobytes() == array.tobytes(), key
    assert json.loads((tmp_path / "summary.json").read_text()) == {"cycles_kept": 6}
    assert len(again) == 6 and again.first.tolist() == [True, False, False, True, False, True]
    x, y = load_joint(tmp_path / "cycles.npz", 4)
    np.testing.assert_array_equal(x, dataset.X)
    np.testing.assert_array_equal(y, dataset.Y[:, :, 4])


def test_a_foreign_or_inconsistent_dataset_file_is_one_line(tmp_path) -> None:
    arrays = _dataset().npz_arrays()
    cases = {
        "format=None: expected 1": {k: v for k, v in arrays.items() if k != "format"},
        "format=2: expected 1": {**arrays, "format": np.array(2)},
        "dataset file lacks ['first']": {k: v for k, v in arrays.items() if k != "first"},
        "X (6, 3) and Y (6, 240, 12): expected (n, 4)": {**arrays, "X": arrays["X"][:, :3]},
        "Y (6, 240, 11)": {**arrays, "Y": arrays["Y"][:, :, :11]},
        "run is float64 (6,): expected integer (6,)": {**arrays, "run": arrays["run"] * 1.0},
        "cycle is int64 (5,): expected integer (6,)": {**arrays, "cycle": arrays["cycle"][:5]},
        "first is int64 (6,): expected bool (6,)": {**arrays, "first": arrays["cycle"]},
    }
    for expected, bad in cases.items():
        path = tmp_path / "cycles.npz"
        save_npz(path, **bad)
        with pytest.raises(DatasetError) as info:
            Dataset.from_npz(path)
        message = str(info.value)
        assert message.startswith(f"{path}: ") and expected in message and "\n" not in message
    with pytest.raises(DatasetError, match=r"no such dataset file.*clean_dataset rule"):
        Dataset.from_npz(tmp_path / "missing.npz")


def test_inconsistent_arrays_make_no_dataset() -> None:
    good = _dataset()
    with pytest.raises(DatasetError, match=r"^dataset: run is int64 \(5,\): expected integer"):
        Dataset(good.X, good.Y, good.run[:5], good.cycle, good.first)
    with pytest.raises(DatasetError, match=r"^dataset: X \(6, 4\) and Y \(5, 240, 12\)"):
        Dataset(good.X, good.Y[:5], good.run, good.cycle, good.first)
