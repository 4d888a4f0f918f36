"""From runs to the training set: four consecutive iterations make one walking cycle.

A cycle's input is X = (S_x, S_y, G_x, G_y), the base position read from the simulator at
the cycle's start and the goal (m); its output Y is the 240 x 12 joint targets of its four
iterations (rad), in joint-index order. Cycles with fewer than 240 executed samples are
dropped (a walk that stopped inside a cycle), and so is every cycle of a run that fell or
failed: the dataset holds stable walking only.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from paperrepro import paper
from paperrepro.experiments.datagen import RunRecord
from paperrepro.learning.dataset import DatasetError
from paperrepro.planning.planner import ITERATIONS_PER_CYCLE
from paperrepro.robot.model import N_JOINTS
from paperrepro.sim.walker import WalkStatus

PAPER_RUNS, PAPER_CYCLES = paper.RUNS, paper.CYCLES
KEPT_STATUSES = (WalkStatus.REACHED, WalkStatus.TIME_LIMIT)


def cycles_of(record: RunRecord) -> tuple[np.ndarray, np.ndarray, Counter]:
    """The complete cycles of one run: X ``(m, 4)``, Y ``(m, 240, 12)``, and drop reasons."""
    drops: Counter = Counter()
    status = record.status
    per_step = record.targets.shape[1]
    xs, ys = [], []
    for c in np.unique(record.cycle):
        rows = np.flatnonzero(record.cycle == c)
        steps = int(record.steps[rows].sum())
        if status not in KEPT_STATUSES:
            drops[f"run {status.value}"] += 1
        elif len(rows) != ITERATIONS_PER_CYCLE or steps < ITERATIONS_PER_CYCLE * per_step:
            drops[f"fewer than {ITERATIONS_PER_CYCLE * per_step} steps"] += 1
        elif not np.all(np.isfinite(record.targets[rows])):
            drops["non-finite targets"] += 1
        else:
            first = rows[0]
            xs.append(np.r_[record.S[first, :2], record.G[first]])
            ys.append(record.targets[rows].reshape(-1, N_JOINTS))
    samples = ITERATIONS_PER_CYCLE * per_step
    x = np.array(xs).reshape(-1, 4)
    y = np.array(ys).reshape(-1, samples, N_JOINTS)
    return x, y, drops


def load_runs(paths: Sequence[str | os.PathLike[str]]) -> list[RunRecord]:
    """Read every ``runs/{run}.npz``, checking that each holds the run its file name says and
    that no run comes twice (a copied run file would otherwise count twice, and the run it
    replaced go unnoticed)."""
    records: list[RunRecord] = []
    seen: dict[int, Path] = {}
    for path in map(Path, paths):
        record = RunRecord.from_npz(path)
        if path.name != f"{record.run}.npz":
            raise DatasetError(
                f"{path}: run={record.run}: expected run {path.stem} as its file name says "
                f"(runs/{{run}}.npz; a copied or renamed run file?)"
            )
        if record.run in seen:
            raise DatasetError(f"{path}: run={record.run}: already given as {seen[record.run]}")
        seen[record.run] = path
        records.append(record)
    return records


def clean(paths: Sequence[str | os.PathLike[str]]) -> tuple[np.ndarray, np.ndarray, dict]:
    """Gather every run into X ``(n, 4)`` and Y ``(n, 240, 12)``, with the counts."""
    xs, ys = [], []
    statuses: Counter = Counter()
    drops: Counter = Counter()
    iterations = 0
    for record in load_runs(paths):
        statuses[record.status.value] += 1
        iterations += len(record.cycle)
        x, y, dropped = cycles_of(record)
        xs.append(x)
        ys.append(y)
        drops.update(dropped)
    if not xs:
        raise DatasetError("no run files given: expected runs/{run}.npz for every run")
    x, y = np.concatenate(xs), np.concatenate(ys)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise DatasetError("the gathered dataset has non-finite values")
    summary = {
        "runs": len(paths),
        "runs_by_status": dict(sorted(statuses.items())),
        "iterations": iterations,
        "cycles_kept": len(x),
        "cycles_dropped": sum(drops.values()),
        "dropped_because": dict(sorted(drops.items())),
        "shapes": {"X": list(x.shape), "Y": list(y.shape)},
        "paper": {"runs": PAPER_RUNS, "cycles": PAPER_CYCLES},
    }
    return x, y, summary
