"""Walk records: ``results/{exp}/walks/**/*.npz``, one evaluation walk each.

A record (:class:`WalkRecord`) holds, one row per executed control sample, the simulated time
since the walk began ``t_s (n,)`` (s, at the end of each sample), the base pose
``base_pose (n, 6)`` (x, y, z in m; roll, pitch, yaw in rad), the commanded and measured joint
angles ``commanded`` and ``measured (n, 12)`` (rad); one row per cycle, the index of its first
sample ``cycle_start (c,)`` and its planning or inference time ``cycle_compute_s (c,)`` (s); the
orientation the walk started from ``rpy0 (3,)`` (rad); and ``summary``
(:class:`RecordSummary`), stored as one JSON object: the caller's metadata (method, epochs,
set, index, perturbation) and the walk's figures
(:class:`paperrepro.sim.walker.WalkSummary`). Its ``format`` array is :data:`WALK_FORMAT`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from paperrepro.io import load_npz, save_npz
from paperrepro.robot.model import N_JOINTS
from paperrepro.sim.walker import WalkResult, WalkSummary

WALK_FORMAT = "paperrepro.walk/1"
ARRAYS = ("t_s", "base_pose", "commanded", "measured", "cycle_start", "cycle_compute_s", "rpy0")
META = ("method", "epochs", "set", "index", "perturbation")  # first in the summary's JSON


class WalkRecordError(ValueError):
    """A walk record that cannot be used (one-line message naming the file)."""


@dataclass(frozen=True)
class RecordSummary(WalkSummary):
    """An evaluation walk's summary as its record holds it: the walk's figures and the caller's
    metadata, ``method`` (``cm`` or ``pm``), ``epochs`` (PM's milestone; None for CM), ``set``
    (``trials`` or ``heldout``), ``index`` (1-based) and ``perturbation`` (the JSON object of
    :meth:`paperrepro.experiments.evaluation.Perturbation.describe`)."""

    method: str
    epochs: int | None
    set: str
    index: int
    perturbation: dict[str, Any]

    @classmethod
    def of(
        cls,
        walk: WalkSummary,
        *,
        method: str,
        epochs: int | None,
        set: str,
        index: int,
        perturbation: dict[str, Any],
    ) -> RecordSummary:
        """The summary of a walk's figures ``walk`` with the caller's metadata."""
        figures = {f.name: getattr(walk, f.name) for f in fields(WalkSummary)}
        return cls(
            **figures,
            method=method,
            epochs=epochs,
            set=set,
            index=index,
            perturbation=perturbation,
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the summary: the metadata's keys, then the figures'."""
        out = super().to_dict()
        return {**{k: out.pop(k) for k in META}, **out}


@dataclass(frozen=True, eq=False)
class WalkRecord:
    """One evaluation walk's record (see the module docstring for the fields and units)."""

    summary: RecordSummary
    t_s: np.ndarray
    base_pose: np.ndarray
    commanded: np.ndarray
    measured: np.ndarray
    cycle_start: np.ndarray
    cycle_compute_s: np.ndarray
    rpy0: np.ndarray

    @classmethod
    def of(cls, result: WalkResult, control_rate_hz: float, **meta: Any) -> WalkRecord:
        """The record of one walk; ``meta`` are :meth:`RecordSummary.of`'s keywords."""
        lengths = [c.execution.samples for c in result.cycles]
        n = int(sum(lengths))

        def joined(name: str, width: int) -> np.ndarray:
            return result.concatenated(name).reshape(n, width) if n else np.zeros((0, width))

        if lengths:
            cycle_start = np.cumsum([0, *lengths[:-1]]).astype(int)
        else:
            cycle_start = np.zeros(0, int)
        return cls(
            summary=RecordSummary.of(result.summary(), **meta),
            t_s=np.arange(1, n + 1) / control_rate_hz,
            base_pose=joined("base_pose", 6),
            commanded=joined("commanded", N_JOINTS),
            measured=joined("joints", N_JOINTS),
            cycle_start=cycle_start,
            cycle_compute_s=np.array([c.command.compute_s for c in result.cycles], dtype=float),
            rpy0=result.start_rpy,
        )

    def to_npz(self, path: str | os.PathLike[str]) -> None:
        """Write the record atomically to ``path``."""
        save_npz(
            path,
            format=np.array(WALK_FORMAT),
            summary=np.array(json.dumps(self.summary.to_dict())),
            **{k: getattr(self, k) for k in ARRAYS},
        )

    @classmethod
    def from_npz(cls, path: str | os.PathLike[str]) -> WalkRecord:
        """Read and check the record at ``path``; :class:`WalkRecordError` in one line."""
        path = Path(path)
        raw = load_npz(path, WalkRecordError, "walk record", tag=WALK_FORMAT)
        missing = [k for k in (*ARRAYS, "summary") if k not in raw]
        if missing:
            raise WalkRecordError(f"{path}: walk record lacks {missing}")
        n = len(raw["t_s"])
        for name, width in (("base_pose", 6), ("commanded", N_JOINTS), ("measured", N_JOINTS)):
            if raw[name].shape != (n, width):
                raise WalkRecordError(
                    f"{path}: {name} has shape {raw[name].shape}: expected ({n}, {width})"
                )
        try:
            data = json.loads(str(raw["summary"]))
        except json.JSONDecodeError:
            data = None
        if not isinstance(data, dict):
            raise WalkRecordError(f"{path}: summary is not a JSON object")
        try:
            summary = RecordSummary.from_dict(data)
        except ValueError as exc:
            raise WalkRecordError(f"{path}: {exc}") from None
        return cls(summary=summary, **{k: raw[k] for k in ARRAYS})


def load_summaries(paths: Iterable[str | os.PathLike[str]]) -> list[RecordSummary]:
    """The summaries of several walk records, in the given order."""
    return [WalkRecord.from_npz(p).summary for p in paths]
