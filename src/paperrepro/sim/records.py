"""Walk records: ``results/{exp}/walks/**/*.npz``, one evaluation walk each.

A record holds, one row per executed control sample, the simulated time since the walk began
``t_s (n,)`` (s, at the end of each sample), the base pose ``base_pose (n, 6)`` (x, y, z in m;
roll, pitch, yaw in rad), the commanded and measured joint angles ``commanded`` and
``measured (n, 12)`` (rad); one row per cycle, the index of its first sample
``cycle_start (c,)`` and its planning or inference time ``cycle_compute_s (c,)`` (s); the
orientation the walk started from ``rpy0 (3,)`` (rad); and ``summary``, one JSON object: the
walk's figures (:meth:`paperrepro.sim.walker.WalkResult.summary`) with the caller's metadata
(method, epochs, trial or pair, perturbation).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paperrepro.io import load_npz, save_npz
from paperrepro.robot.model import N_JOINTS
from paperrepro.sim.walker import WalkResult

WALK_FORMAT = "paperrepro.walk/1"
ARRAYS = ("t_s", "base_pose", "commanded", "measured", "cycle_start", "cycle_compute_s", "rpy0")


class WalkRecordError(ValueError):
    """A walk record that cannot be used (one-line message naming the file)."""


@dataclass(frozen=True, eq=False)
class WalkRecord:
    summary: dict
    t_s: np.ndarray
    base_pose: np.ndarray
    commanded: np.ndarray
    measured: np.ndarray
    cycle_start: np.ndarray
    cycle_compute_s: np.ndarray
    rpy0: np.ndarray


def walk_arrays(result: WalkResult, control_rate_hz: float, meta: dict) -> dict[str, np.ndarray]:
    """The arrays of one walk's record; ``meta`` joins the summary (its keys come first)."""
    lengths = [c.execution.samples for c in result.cycles]
    n = int(sum(lengths))

    def joined(name: str, width: int) -> np.ndarray:
        return result.concatenated(name).reshape(n, width) if n else np.zeros((0, width))

    return {
        "format": np.array(WALK_FORMAT),
        "summary": np.array(json.dumps({**meta, **result.summary()})),
        "t_s": np.arange(1, n + 1) / control_rate_hz,
        "base_pose": joined("base_pose", 6),
        "commanded": joined("commanded", N_JOINTS),
        "measured": joined("joints", N_JOINTS),
        "cycle_start": np.cumsum([0, *lengths[:-1]]).astype(int) if lengths else np.zeros(0, int),
        "cycle_compute_s": np.array([c.command.compute_s for c in result.cycles], dtype=float),
        "rpy0": result.start_rpy,
    }


def save_walk(
    path: str | os.PathLike[str], result: WalkResult, control_rate_hz: float, meta: dict
) -> dict:
    """Write one walk's record atomically; returns its summary."""
    arrays = walk_arrays(result, control_rate_hz, meta)
    save_npz(path, **arrays)
    return json.loads(str(arrays["summary"]))


def load_walk(path: str | os.PathLike[str]) -> WalkRecord:
    """Read and check one walk record."""
    path = Path(path)
    raw = load_npz(path, WalkRecordError, "walk record")
    if str(raw.get("format", "")) != WALK_FORMAT:
        raise WalkRecordError(f"{path}: not a walk record: expected format {WALK_FORMAT}")
    missing = [k for k in (*ARRAYS, "summary") if k not in raw]
    if missing:
        raise WalkRecordError(f"{path}: walk record lacks {missing}")
    n = len(raw["t_s"])
    for name, width in (("base_pose", 6), ("commanded", N_JOINTS), ("measured", N_JOINTS)):
        if raw[name].shape != (n, width):
            raise WalkRecordError(
                f"{path}: {name} has shape {raw[name].shape}: expected ({n}, {width})"
            )
    return WalkRecord(summary=json.loads(str(raw["summary"])), **{k: raw[k] for k in ARRAYS})


def load_summaries(paths) -> list[dict]:
    """The summaries of several walk records, in the given order."""
    return [load_walk(p).summary for p in paths]
