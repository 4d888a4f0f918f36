"""Why a COM QP has no solution: the segment and the constraint family responsible.

When PIQP fails on a :class:`~paperrepro.planning.com_qp.ComQp`, cheap checks and variants of
the same problem (restricted with :meth:`~paperrepro.planning.com_qp.ComQp.problem`) name the
first cause found, in this order:

1. a support polygon that is empty once shrunk by the margin (ZMP family);
2. consecutive polygons that do not overlap, though the ZMP is continuous at the knot;
3. a start state whose ZMP (Eq. 10 at constant height) is outside the first polygon;
4. a fully given terminal position and acceleration whose ZMP is outside the last polygon;
5. the first segment whose ZMP rows cannot be met from the start state (bisection on the
   prefix, without the terminal rows);
6. otherwise the terminal state.

If every variant is feasible the failure is numerical (:class:`ComQpSolverError`).
"""

from __future__ import annotations

from typing import NoReturn

import numpy as np

from paperrepro.planning.com_qp import (
    FAMILY_CONTINUITY,
    FAMILY_START,
    FAMILY_TERMINAL,
    FAMILY_ZMP,
    ComQp,
    ComQpInfeasible,
    ComQpSolverError,
    run_piqp,
)
from paperrepro.planning.zmp import zmp_at_height

__all__ = ["DIAGNOSTIC_SETTINGS", "diagnose"]

#: Looser PIQP settings for the diagnostic feasibility re-solves.
DIAGNOSTIC_SETTINGS: dict[str, float | int] = {
    "eps_abs": 1e-8,
    "eps_rel": 1e-9,
    "max_iter": 500,
}
#: Analytic checks of fixed ZMP points (start/end) tolerate this much, in m.
_POINT_ATOL = 1e-9


def _region_empty(H: np.ndarray, margin: float) -> bool:
    """True if no point is at least ``margin`` (m) inside all half-planes ``(m, 3)`` of ``H``."""
    from scipy.optimize import linprog  # diagnostics only: keep it off the planner's import path

    res = linprog(
        c=np.zeros(2),
        A_ub=H[:, :2],
        b_ub=-margin - H[:, 2],
        bounds=[(None, None), (None, None)],
        method="highs",
    )
    return res.status == 2


def _point_violation(H: np.ndarray, point: np.ndarray, margin: float) -> float:
    return float(np.max(H[:, :2] @ point + H[:, 2] + margin))


def _feasible(qp: ComQp, segments: range) -> bool:
    """Whether the ZMP rows of ``segments`` can be met from the start, terminal rows dropped."""
    return run_piqp(qp.problem(segments, include_end=False), DIAGNOSTIC_SETTINGS).x is not None


def diagnose(qp: ComQp, status: str) -> NoReturn:
    """Raise the one-line :class:`ComQpInfeasible` naming the cause of PIQP's ``status`` on
    ``qp``, or :class:`ComQpSolverError` when no constraint family is infeasible."""
    H, start, end, margin, labels = qp.halfplanes, qp.start, qp.end, qp.margin, qp.labels
    n = qp.n_segments
    height, gravity = qp.structure.com_height_m, qp.structure.gravity

    def fail(k: int, family: str, detail: str) -> NoReturn:
        message = (
            f"COM QP infeasible at {labels[k]} (segment {k}): {family}: {detail} "
            f"[margin {margin:g} m, PIQP status {status}]"
        )
        raise ComQpInfeasible(message, segment=k, label=labels[k], family=family, status=status)

    for k in range(n):
        if _region_empty(H[k], margin):
            fail(k, FAMILY_ZMP, "the support polygon shrunk by the margin is empty")
    for k in range(n - 1):
        if _region_empty(np.vstack((H[k], H[k + 1])), margin):
            fail(
                k + 1,
                FAMILY_CONTINUITY,
                f"the ZMP is continuous at the knot after {labels[k]} but the support "
                f"polygons of {labels[k]} and {labels[k + 1]} shrunk by the margin "
                "do not overlap",
            )
    zmp0 = zmp_at_height(start[:, 0], start[:, 2], height, gravity)
    v = _point_violation(H[0], zmp0, margin)
    if v > _POINT_ATOL:
        fail(
            0,
            FAMILY_START,
            f"the start state puts the ZMP at ({zmp0[0]:.4g}, {zmp0[1]:.4g}) m, "
            f"{v:.3g} m beyond the margin of the support polygon",
        )
    if end is not None and not np.any(np.isnan(end[:, [0, 2]])):
        zmp1 = zmp_at_height(end[:, 0], end[:, 2], height, gravity)
        v = _point_violation(H[-1], zmp1, margin)
        if v > _POINT_ATOL:
            fail(
                n - 1,
                FAMILY_TERMINAL,
                f"the terminal state puts the ZMP at ({zmp1[0]:.4g}, {zmp1[1]:.4g}) m, "
                f"{v:.3g} m beyond the margin of the support polygon",
            )
    # Feasibility is monotone in the prefix length, so bisect.
    if not _feasible(qp, range(n)):
        lo, hi = 0, n - 1  # smallest k with prefix 0..k infeasible lies in [lo, hi]
        while lo < hi:
            mid = (lo + hi) // 2
            if _feasible(qp, range(mid + 1)):
                lo = mid + 1
            else:
                hi = mid
        fail(
            lo,
            FAMILY_ZMP,
            "the ZMP cannot be kept inside the support polygon by the margin from the "
            "start state within the segment durations (C2 continuity, no terminal state)",
        )
    if end is not None and not np.all(np.isnan(end)):
        fail(
            n - 1,
            FAMILY_TERMINAL,
            "the terminal state cannot be reached while keeping the ZMP inside the "
            "support polygons by the margin (feasible without the terminal state)",
        )
    raise ComQpSolverError(
        f"PIQP failed with status {status} although every diagnostic variant (each "
        "support polygon, knot overlaps, start/terminal ZMP, the problem without the "
        "terminal state) is feasible; numerical failure"
    )
