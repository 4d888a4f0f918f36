"""The training set's file, ``dataset/cycles.npz`` (Sec. 4's cycles, as Sec. 5 reads them).

One :class:`Dataset` per file: X ``(n, 4)`` = (S_x, S_y, G_x, G_y) (m) at each cycle's start,
Y ``(n, 240, 12)`` its joint targets (rad) in joint-index order, and each cycle's provenance:
the run it came from (``runs/{run}.npz``), its cycle number in that run and whether it was the
run's first (which starts from the run's start pose, not from the previous cycle's end).
:mod:`paperrepro.experiments.cycles` makes it from the runs; the trainer reads one joint's
column of it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paperrepro.io import load_npz, save_npz, write_text
from paperrepro.robot.model import N_JOINTS

DATASET_FORMAT = 1  # bump when Dataset's fields change
FIELDS = ("X", "Y", "run", "cycle", "first")


class DatasetError(ValueError):
    """A run or dataset file that cannot be used (one-line message naming the file)."""


def _problem(arrays: dict[str, np.ndarray]) -> str | None:
    """What is wrong with a dataset's arrays (one line), or None."""
    x, y = arrays["X"], arrays["Y"]
    if x.ndim != 2 or x.shape[1] != 4 or y.ndim != 3 or y.shape[::2] != (len(x), N_JOINTS):
        return f"X {x.shape} and Y {y.shape}: expected (n, 4) and (n, samples, {N_JOINTS})"
    kinds = {"run": "iu", "cycle": "iu", "first": "b"}
    for key, kind in kinds.items():
        a = arrays[key]
        if a.shape != (len(x),) or a.dtype.kind not in kind:
            want = "bool" if kind == "b" else "integer"
            return f"{key} is {a.dtype} {a.shape}: expected {want} ({len(x)},), one per cycle"
    return None


@dataclass(frozen=True, eq=False)
class Dataset:
    """The cycles of every kept run: ``X (n, 4)`` (m), ``Y (n, samples, 12)`` (rad), and per
    cycle ``run (n,)`` (its run file's number), ``cycle (n,)`` (its index in that run, from 0)
    and ``first (n,)`` (bool: the run's first cycle). Its file's ``format`` array is
    :data:`DATASET_FORMAT`. Raises :class:`DatasetError` on inconsistent arrays.
    """

    X: np.ndarray
    Y: np.ndarray
    run: np.ndarray
    cycle: np.ndarray
    first: np.ndarray

    def __post_init__(self) -> None:
        problem = _problem({k: np.asarray(getattr(self, k)) for k in FIELDS})
        if problem:
            raise DatasetError(f"dataset: {problem}")

    def __len__(self) -> int:
        return len(self.X)

    def npz_arrays(self) -> dict[str, np.ndarray]:
        """The arrays of ``cycles.npz``, as :meth:`to_npz` writes them."""
        return {**{k: getattr(self, k) for k in FIELDS}, "format": np.array(DATASET_FORMAT)}

    def to_npz(self, path: str | os.PathLike[str]) -> None:
        """Write the dataset atomically to ``path``."""
        save_npz(path, **self.npz_arrays())

    @classmethod
    def from_npz(cls, path: str | os.PathLike[str]) -> Dataset:
        """Read and check ``cycles.npz``; :class:`DatasetError` in one line naming it."""
        path = Path(path)
        raw = load_npz(
            path, DatasetError, "dataset file", " (run the clean_dataset rule)", tag=DATASET_FORMAT
        )
        missing = [k for k in FIELDS if k not in raw]
        if missing:
            raise DatasetError(f"{path}: dataset file lacks {missing}: expected {list(FIELDS)}")
        problem = _problem(raw)
        if problem:
            raise DatasetError(f"{path}: {problem}")
        return cls(**{k: raw[k] for k in FIELDS})


def save_dataset(dataset: Dataset, summary: dict, npz: Path, summary_json: Path) -> None:
    """Write ``cycles.npz`` and ``summary.json`` atomically."""
    dataset.to_npz(npz)
    write_text(summary_json, json.dumps(summary, indent=2) + "\n")
