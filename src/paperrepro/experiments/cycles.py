"""From runs to the training set: four consecutive iterations make one walking cycle.

A cycle's input is X = (S_x, S_y, G_x, G_y), the base position read from the simulator at
the cycle's start and the goal (m); its output Y is the 240 x 12 joint targets of its four
iterations (rad), in joint-index order. Cycles with fewer than 240 executed samples are
dropped (a walk that stopped inside a cycle), and so is every cycle of a run that fell or
failed: the dataset holds stable walking only. Each kept cycle keeps its provenance (run,
cycle number, first or not), and the summary gives the learnability floor of the whole and
how often each of the MIQP's discrete assignments was chosen.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paperrepro import paper
from paperrepro.experiments.datagen import RunRecord
from paperrepro.experiments.floor import learnability_floor
from paperrepro.learning.dataset import FIELDS, Dataset, DatasetError
from paperrepro.planning.cycle_miqp import assignment_label
from paperrepro.planning.planner import ITERATIONS_PER_CYCLE
from paperrepro.robot.model import N_JOINTS
from paperrepro.sim.walker import WalkStatus

PAPER_RUNS, PAPER_CYCLES = paper.RUNS, paper.CYCLES
KEPT_STATUSES = (WalkStatus.REACHED, WalkStatus.TIME_LIMIT)


@dataclass(frozen=True)
class RunCycles:
    """The complete cycles of one run: ``dataset`` (with provenance), each kept cycle's MIQP
    ``assignments`` and leg ``orders`` (labels, in order), the state each was ``decided``
    from (``"measured"`` or ``"nominal"``) and the ``drops`` (reason -> cycles)."""

    dataset: Dataset
    assignments: tuple[str, ...]
    orders: tuple[str, ...]
    decided: tuple[str, ...]
    drops: Counter


def cycles_of(record: RunRecord) -> RunCycles:
    """The complete cycles of one run: X ``(m, 4)``, Y ``(m, 240, 12)``, provenance, the
    MIQP's choices and the drop reasons."""
    drops: Counter = Counter()
    status = record.status
    per_step = record.targets.shape[1]
    xs, ys, numbers, labels, orders, decided = [], [], [], [], [], []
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
            numbers.append(int(c))
            # One plan per cycle: its four iterations share the order and the stride.
            label = assignment_label(record.order[first], record.stride[first], record.shift[rows])
            labels.append(label)
            orders.append("legs " + "-".join(str(int(leg) + 1) for leg in record.order[first]))
            decided.append(str(record.decided[first]))
    samples = ITERATIONS_PER_CYCLE * per_step
    cycle = np.array(numbers, dtype=np.int64)
    dataset = Dataset(
        X=np.array(xs).reshape(-1, 4),
        Y=np.array(ys).reshape(-1, samples, N_JOINTS),
        run=np.full(len(cycle), record.run, dtype=np.int64),
        cycle=cycle,
        first=cycle == 0,
    )
    return RunCycles(dataset, tuple(labels), tuple(orders), tuple(decided), drops)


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


def _concatenate(parts: Sequence[Dataset]) -> Dataset:
    return Dataset(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in FIELDS})


def heading_arc_deg(headings: np.ndarray) -> dict[str, float]:
    """The shortest arc of the circle that holds every heading (rad): ``from`` and ``to``
    (deg, in [-180, 180]) counterclockwise, and its ``span`` (deg). One heading spans 0; the
    headings of goals drawn round the whole circle span nearly 360."""
    if len(headings) == 0:
        raise ValueError("no headings given: expected at least one")
    h = np.sort(np.mod(np.asarray(headings, dtype=float), 2.0 * np.pi))
    gaps = np.diff(np.append(h, h[0] + 2.0 * np.pi))  # gaps[i]: from h[i] on to the next
    widest = int(np.argmax(gaps))
    lo, hi = h[(widest + 1) % len(h)], h[widest]

    def deg(angle: float) -> float:
        return float(np.degrees(np.arctan2(np.sin(angle), np.cos(angle))))

    span = max(0.0, float(np.degrees(2.0 * np.pi - gaps[widest])))  # equal headings: 0, not -1e-14
    return {"from": deg(lo), "to": deg(hi), "span": span}


def clean(paths: Sequence[str | os.PathLike[str]]) -> tuple[Dataset, dict]:
    """Gather every run into one :class:`Dataset`, with the summary: the counts, the
    learnability floor (:func:`~paperrepro.experiments.floor.learnability_floor`, overall,
    first and later cycles, per leg order the MIQP chose, and the near pairs' spread, all and
    of the same leg order), the MIQP's chosen
    assignments (label -> cycles, most frequent first), the states they were chosen from
    (``planner.miqp.decide_from``; "measured" where the nominal choice had no solution) and
    the arc the runs' goal headings span (:func:`heading_arc_deg`, each run's first cycle's
    S -> G: the directions the data covers)."""
    parts: list[Dataset] = []
    statuses: Counter = Counter()
    drops: Counter = Counter()
    assignments: Counter = Counter()
    decided: Counter = Counter()
    orders: list[str] = []
    iterations = 0
    for record in load_runs(paths):
        statuses[record.status.value] += 1
        iterations += len(record.cycle)
        kept = cycles_of(record)
        parts.append(kept.dataset)
        assignments.update(kept.assignments)
        orders.extend(kept.orders)
        decided.update(kept.decided)
        drops.update(kept.drops)
    if not parts:
        raise DatasetError("no run files given: expected runs/{run}.npz for every run")
    dataset = _concatenate(parts)
    x, y = dataset.X, dataset.Y
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise DatasetError("the gathered dataset has non-finite values")
    to_goal = x[dataset.first, 2:] - x[dataset.first, :2]  # G - S at each run's start
    floor = learnability_floor(x, y, dataset.run, dataset.first, np.array(orders, dtype=str))
    summary = {
        "runs": len(paths),
        "runs_by_status": dict(sorted(statuses.items())),
        "iterations": iterations,
        "cycles_kept": len(x),
        "cycles_first": int(dataset.first.sum()),
        "goal_headings_deg": heading_arc_deg(np.arctan2(to_goal[:, 1], to_goal[:, 0])),
        "cycles_dropped": sum(drops.values()),
        "dropped_because": dict(sorted(drops.items())),
        "shapes": {"X": list(x.shape), "Y": list(y.shape)},
        "floor_rmse_rad": floor.rmse_rad,
        "floor_first_rmse_rad": floor.first_rmse_rad,
        "floor_later_rmse_rad": floor.later_rmse_rad,
        "floor_mean_trajectory_rmse_rad": floor.mean_rmse_rad,
        "floor_neighbours": floor.neighbours,
        "floor_by_leg_order_rmse_rad": floor.by_group,
        "floor_pair_radius_m": floor.pair_radius_m,
        "floor_pairs": floor.pairs,
        "floor_pairs_rmse_rad": floor.pairs_rmse_rad,
        "floor_pairs_same_order": floor.pairs_same_group,
        "floor_pairs_same_order_rmse_rad": floor.pairs_same_group_rmse_rad,
        "cycles_by_leg_order": dict(sorted(Counter(orders).items())),
        "assignments": dict(sorted(assignments.items(), key=lambda kv: (-kv[1], kv[0]))),
        "cycles_by_decision": dict(sorted(decided.items())),
        "paper": {"runs": PAPER_RUNS, "cycles": PAPER_CYCLES},
    }
    return dataset, summary
