"""The training set's file, ``dataset/cycles.npz`` (Sec. 4's cycles, as Sec. 5 reads them).

X ``(n, 4)`` = (S_x, S_y, G_x, G_y) (m) at each cycle's start; Y ``(n, 240, 12)`` its joint
targets (rad), in joint-index order. :mod:`paperrepro.experiments.cycles` makes it from the
runs; the trainer reads one joint's column of it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from paperrepro.io import load_npz, save_npz, write_text
from paperrepro.robot.model import N_JOINTS


class DatasetError(ValueError):
    """A run or dataset file that cannot be used (one-line message naming the file)."""


def save_dataset(x: np.ndarray, y: np.ndarray, summary: dict, npz: Path, summary_json: Path):
    """Write ``cycles.npz`` and ``summary.json`` atomically."""
    save_npz(npz, X=x, Y=y)
    write_text(summary_json, json.dumps(summary, indent=2) + "\n")


def load_dataset(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read ``cycles.npz``: X ``(n, 4)`` and Y ``(n, 240, 12)``, checked."""
    path = Path(path)
    data = load_npz(path, DatasetError, "dataset file", " (run the clean_dataset rule)")
    if "X" not in data or "Y" not in data:
        raise DatasetError(f"{path}: a dataset file holds X and Y, this one {sorted(data)}")
    x, y = data["X"], data["Y"]
    if (
        x.ndim != 2
        or x.shape[1] != 4
        or y.ndim != 3
        or y.shape[0] != x.shape[0]
        or y.shape[2] != N_JOINTS
    ):
        raise DatasetError(
            f"{path}: X {x.shape} and Y {y.shape}: expected (n, 4) and (n, samples, {N_JOINTS})"
        )
    return x, y
