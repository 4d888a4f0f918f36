"""Post-hoc checks of a solved COM trajectory, independent of the QP's own check samples.

The QP keeps the ZMP inside its support polygons at a finite set of samples per segment;
:func:`max_zmp_violation` re-checks at any density (e.g. ten times the solve's),
:func:`zmp_positions` gives the ZMP (Eq. 10 at constant height) there, and
:func:`continuity_residuals` the knot mismatches of the spline.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from paperrepro.planning.com_qp import ComSolution, check_halfplanes
from paperrepro.planning.com_structure import zmp_sample_rows
from paperrepro.planning.quintic import basis

__all__ = ["continuity_residuals", "max_zmp_violation", "zmp_positions"]


def zmp_positions(solution: ComSolution, density: int) -> tuple[np.ndarray, np.ndarray]:
    """ZMP samples of a solution, evenly spaced per segment.

    Parameters
    ----------
    solution:
        A :class:`ComSolution`.
    density:
        Samples per segment (>= 2), both ends included.

    Returns
    -------
    local_times, zmp:
        ``(n_seg, density)`` local times in s and ``(n_seg, density, 2)``
        ZMP x, y in m.
    """
    if isinstance(density, bool) or not isinstance(density, (int, np.integer)) or density < 2:
        raise ValueError(f"density must be an integer >= 2 (samples per segment), got {density!r}")
    t, Z = zmp_sample_rows(
        solution.durations, int(density), solution.com_height_m, solution.gravity
    )
    return t, np.einsum("ksj,kaj->ksa", Z, solution.coeffs)


def max_zmp_violation(
    solution: ComSolution,
    halfplanes: Sequence[np.ndarray],
    margin: float,
    density: int,
) -> float:
    """Largest ZMP margin violation of a solution at a given sample density.

    Parameters
    ----------
    solution:
        A :class:`ComSolution`.
    halfplanes:
        The per-segment ``(m_k, 3)`` half-planes used for the solve.
    margin:
        Required margin in m.
    density:
        Samples per segment (>= 2), both ends included, e.g.
        ``10 * solution.samples_per_segment``.

    Returns
    -------
    float
        ``max(p x_zmp + q y_zmp + r + margin)`` over all samples and
        half-planes, in m; ``<= 0`` means the margin holds at every sample.
    """
    n = len(solution.durations)
    H = check_halfplanes(halfplanes, n)
    margin = float(margin)
    _, zmp = zmp_positions(solution, density)  # (n, D, 2)
    all_h = np.concatenate(H)
    seg = np.repeat(np.arange(n), [h.shape[0] for h in H])
    values = (
        all_h[:, 0, None] * zmp[seg, :, 0]
        + all_h[:, 1, None] * zmp[seg, :, 1]
        + all_h[:, 2, None]
        + margin
    )
    return float(values.max())


def continuity_residuals(solution: ComSolution) -> np.ndarray:
    """Knot mismatches of a solution.

    Returns
    -------
    residuals:
        ``(n_seg - 1, 2, 3)`` absolute differences between the end of segment
        k and the start of segment k+1, for x/y and pos (m), vel (m/s),
        acc (m/s^2).
    """
    T = np.asarray(solution.durations, dtype=float)
    c = np.asarray(solution.coeffs)
    if T.size < 2:
        return np.zeros((0, 2, 3))
    ends = np.stack([np.einsum("kj,kaj->ka", basis(T[:-1], d), c[:-1]) for d in range(3)], axis=-1)
    b0 = np.vstack([basis(0.0, d) for d in range(3)])  # (3, 6)
    starts = np.einsum("dj,kaj->kad", b0, c[1:])
    return np.abs(ends - starts)
