"""The folds' rows made once (the workflow's folds rule) are scikit-learn's RepeatedKFold."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from test_trainer import N_CYCLES, small_config, small_dataset

from paperrepro.learning.folds import FoldsError, fold_indices, load_folds, save_folds
from paperrepro.learning.trainer import train_folds


def test_saved_folds_are_repeated_kfold_and_checked(tmp_path: Path) -> None:
    from sklearn.model_selection import RepeatedKFold

    cfg = dataclasses.replace(small_config(), n_repeats=3, random_state=5)
    path = tmp_path / "folds.npz"
    save_folds(path, 40, cfg.n_splits, cfg.n_repeats, cfg.random_state)
    train, test = load_folds(path, 40, cfg)
    pairs = list(RepeatedKFold(n_splits=4, n_repeats=3, random_state=5).split(np.arange(40)))
    assert train.shape == (12, 30) and test.shape == (12, 10)
    for f, (tr, te) in enumerate(pairs):
        np.testing.assert_array_equal(train[f], tr)
        np.testing.assert_array_equal(test[f], te)
    for other, what in (
        (
            {"n_repeats": 2},
            "n_repeats=3, random_state=5: expected 40 cycles, n_splits=4, n_repeats=2",
        ),
        ({"random_state": 1}, "expected 40 cycles, n_splits=4, n_repeats=3, random_state=1"),
    ):
        with pytest.raises(FoldsError, match=what):
            load_folds(path, 40, dataclasses.replace(cfg, **other))
    with pytest.raises(FoldsError, match=r"folds of 40 cycles.*expected 44 cycles"):
        load_folds(path, 44, cfg)
    with pytest.raises(FoldsError, match="no such folds file"):
        load_folds(tmp_path / "missing.npz", 40, cfg)


def test_training_from_the_saved_folds_is_training_from_fresh_ones(tmp_path: Path) -> None:
    X, Y = small_dataset()
    cfg = dataclasses.replace(small_config(), epochs=(2,))
    used = N_CYCLES - N_CYCLES % cfg.n_splits
    folds = tmp_path / "folds.npz"
    save_folds(folds, used, cfg.n_splits, cfg.n_repeats, cfg.random_state)
    np.testing.assert_array_equal(fold_indices(used, cfg)[1], np.load(folds)["test"])
    for name, given in (("fresh", None), ("saved", folds)):
        train_folds(X, Y[:, :, 0], 0, cfg, 2, None, tmp_path / name / "folds0-3", folds_file=given)
    a, b = (np.load(tmp_path / name / "folds0-3" / "state.npz") for name in ("fresh", "saved"))
    assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
    with pytest.raises(FoldsError, match=r"folds of 24 cycles, .*: expected 20 cycles"):
        train_folds(X[:20], Y[:20, :, 0], 0, cfg, 2, None, tmp_path / "x", folds_file=folds)
