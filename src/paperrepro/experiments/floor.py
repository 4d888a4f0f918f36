"""The learnability floor of a dataset: how well (S, G) can determine a cycle's targets.

A k-nearest-neighbour regressor on the displacement G - S predicts each cycle from the cycles
of *other* runs only (a run's cycles are near copies of each other, so they would flatter it).
Its RMSE over every sample and joint (rad) is an estimate of the error below which no
regressor on (S, G) can go on this data: when two cycles with the same G - S have different
targets (a cycle that starts where the previous one happened to stop), no model can tell them
apart. The mean trajectory of the other runs is the baseline that ignores the inputs.

Where the targets jump with G - S (the MIQP switching leg orders where two cost about the
same), k neighbours straddling the jump average both sides, so the estimate there measures
how finely the data places the jump as well as how far (S, G) determine the targets. The
second asks the latter directly: pairs of cycles of different runs whose G - S lie within
``PAIR_RADIUS_M`` of each other, and the RMS of their targets' difference over sqrt(2) (the
difference-based estimate of the targets' spread at one input: two draws of a spread sigma
differ by sigma sqrt(2)), over all such pairs and over the pairs whose groups (leg orders)
agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NEIGHBOURS = 5  # k of the estimate (the value the audit of the default run used)
PAIR_RADIUS_M = 0.01  # near pairs: G - S within 1 cm (twice the runs' 5 mm start jitter)
_CHUNK_ROWS = 256  # rows of the (n, n) distance matrix held at once


@dataclass(frozen=True)
class Floor:
    """The floor's RMSEs (rad; None where no cycle of that kind exists): ``rmse_rad`` over all
    cycles, ``first_rmse_rad`` over runs' first cycles, ``later_rmse_rad`` over the others,
    ``mean_rmse_rad`` of the other runs' mean trajectory, ``by_group`` per group label given,
    with ``neighbours`` the k used. Near pairs (module docstring): ``pairs`` of them within
    ``pair_radius_m``, their spread ``pairs_rmse_rad``, and of the ``pairs_same_group``
    whose group labels agree (all pairs without labels) ``pairs_same_group_rmse_rad``."""

    rmse_rad: float | None
    first_rmse_rad: float | None
    later_rmse_rad: float | None
    mean_rmse_rad: float | None
    by_group: dict[str, float]
    neighbours: int
    pair_radius_m: float = PAIR_RADIUS_M
    pairs: int = 0
    pairs_rmse_rad: float | None = None
    pairs_same_group: int = 0
    pairs_same_group_rmse_rad: float | None = None


def _rmse(squared: np.ndarray, rows: np.ndarray) -> float | None:
    """RMSE of the per-cycle sums of squared errors ``squared (n,)`` over ``rows``."""
    return float(np.sqrt(squared[rows].mean())) if rows.any() else None


def learnability_floor(
    X: np.ndarray,
    Y: np.ndarray,
    run: np.ndarray,
    first: np.ndarray,
    group: np.ndarray | None = None,
    k: int = NEIGHBOURS,
    pair_radius_m: float = PAIR_RADIUS_M,
) -> Floor:
    """The leave-run-out k-nearest-neighbour floor of X ``(n, 4)`` = (S, G) (m) and Y ``(n,
    samples, joints)`` (rad), with ``run (n,)`` each cycle's run, ``first (n,)`` (bool) whether
    it is its run's first and optional ``group (n,)`` labels to report the floor per group.

    Neighbours are the k nearest in Euclidean distance of G - S among cycles of other runs
    (ties broken by index); the prediction is their mean. Fewer than k other-run cycles for
    some cycle lowers k for all; none gives None everywhere. Near pairs are the pairs of
    cycles of different runs whose G - S are less than ``pair_radius_m`` apart.
    """
    X, Y = np.asarray(X, dtype=float), np.asarray(Y, dtype=float)
    run, first = np.asarray(run), np.asarray(first, dtype=bool)
    n = len(X)
    if X.shape != (n, 4) or Y.ndim != 3 or len(Y) != n or run.shape != (n,) or first.shape != (n,):
        raise ValueError(
            f"X {X.shape}, Y {Y.shape}, run {run.shape}, first {first.shape}: expected (n, 4), "
            "(n, samples, joints), (n,) and (n,)"
        )
    if group is not None and np.shape(group) != (n,):
        raise ValueError(f"group {np.shape(group)}: expected ({n},), one label per cycle")
    if k < 1:
        raise ValueError(f"k={k}: expected at least 1 neighbour")
    if not pair_radius_m > 0.0:
        raise ValueError(f"pair_radius_m={pair_radius_m}: expected a distance above 0 m")
    runs, run_index, run_size = np.unique(run, return_inverse=True, return_counts=True)
    k = min(k, n - int(run_size.max(initial=0)))
    if k < 1:
        return Floor(None, None, None, None, {}, 0, pair_radius_m)
    flat = Y.reshape(n, -1)
    d = X[:, 2:] - X[:, :2]
    labels = np.asarray(group) if group is not None else np.zeros(n, dtype=int)
    squared = np.empty(n)  # per cycle: mean squared error over samples and joints
    pair_squared, pair_same = [], []  # per near pair: mean squared difference, same label
    for a in range(0, n, _CHUNK_ROWS):
        rows = slice(a, min(a + _CHUNK_ROWS, n))
        dist = np.linalg.norm(d[rows, None, :] - d[None, :, :], axis=2)
        dist[run_index[rows, None] == run_index[None, :]] = np.inf
        nearest = np.argsort(dist, axis=1, kind="stable")[:, :k]
        predicted = flat[nearest].mean(axis=1)
        squared[rows] = ((predicted - flat[rows]) ** 2).mean(axis=1)
        i, j = np.nonzero(dist < pair_radius_m)
        i = i + a
        i, j = i[i < j], j[i < j]  # each pair once
        pair_squared.append(((flat[i] - flat[j]) ** 2).mean(axis=1))
        pair_same.append(labels[i] == labels[j])
    pair_sq, same = np.concatenate(pair_squared), np.concatenate(pair_same)
    # The other runs' mean trajectory: all cycles' sum less this run's, per run.
    per_run = np.zeros((len(runs), flat.shape[1]))
    np.add.at(per_run, run_index, flat)
    others = (flat.sum(axis=0) - per_run[run_index]) / (n - run_size[run_index])[:, None]
    baseline = ((others - flat) ** 2).mean(axis=1)
    everything = np.ones(n, dtype=bool)
    groups = np.unique(labels) if group is not None else []
    by_group = {str(g): _rmse(squared, labels == g) for g in groups}
    halved = pair_sq / 2.0  # two draws of a spread sigma differ by sigma sqrt(2)
    return Floor(
        rmse_rad=_rmse(squared, everything),
        first_rmse_rad=_rmse(squared, first),
        later_rmse_rad=_rmse(squared, ~first),
        mean_rmse_rad=_rmse(baseline, everything),
        by_group=by_group,
        neighbours=k,
        pair_radius_m=pair_radius_m,
        pairs=len(pair_sq),
        pairs_rmse_rad=_rmse(halved, np.ones(len(halved), dtype=bool)),
        pairs_same_group=int(same.sum()),
        pairs_same_group_rmse_rad=_rmse(halved, same),
    )
