"""The cached sparse core of the COM QP: everything that depends only on the timing.

The body COM trajectory in x and y is a chain of quintic segments (see
:mod:`paperrepro.planning.quintic`, coefficient order ``[a5, ..., a0]``). For segment
durations ``T_k`` (s) this module builds, once per timing, the pieces of the QP that do not
change between the MIQP's candidates (TOWR's variable set, the rows of its constraint sets
and its cost term):

- the variables: all x coefficients segment by segment, then all y coefficients, index
  ``axis * 6 n_seg + 6 k + j`` (length ``12 n_seg``);
- the acceleration cost of Eq. 11, ``P = 2 blockdiag(Q(T_k))``;
- the rows of the start state, the C2 continuity at every interior knot and the end state;
- the ZMP sampling rows, Eq. 10 at constant COM height h (zdd = 0)
  (:func:`paperrepro.planning.zmp.zmp_at_height`), at the check samples of every segment.

:class:`paperrepro.planning.com_qp.ComQp` adds what does change: half-planes, boundary
states and margin.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from paperrepro.planning.quintic import N_COEFFS, basis, cost_matrix
from paperrepro.planning.zmp import zmp_at_height

__all__ = [
    "GRAVITY",
    "MAX_SAMPLE_SPACING_S",
    "MIN_SAMPLES_PER_SEGMENT",
    "ComQpStructure",
    "com_qp_structure",
    "default_samples_per_segment",
]

#: Standard gravity in m/s^2.
GRAVITY = 9.81

#: Largest spacing (s) between ZMP check samples used by the default density.
#: See :func:`default_samples_per_segment` for the inter-sample argument.
MAX_SAMPLE_SPACING_S = 1.0 / 60.0
#: Lower bound on the default number of check samples per segment.
MIN_SAMPLES_PER_SEGMENT = 11


@dataclass(frozen=True, eq=False)
class ComQpStructure:
    """Timing-dependent, candidate-independent parts of the COM QP.

    Build with :func:`com_qp_structure` (cached).  Arrays are read-only; the
    sparse matrices are shared between all candidates with the same timing
    and must not be modified.

    Attributes
    ----------
    durations:
        Segment durations in s.
    samples_per_segment:
        Number of ZMP check samples per segment, evenly spaced on ``[0, T_k]``
        including both ends.
    com_height_m:
        Constant COM height h in m.
    gravity:
        Gravity g in m/s^2.
    P:
        ``(12n, 12n)`` CSC cost matrix, ``P = 2 blockdiag(Q(T_k))`` for the x
        block then the y block, so ``0.5 z^T P z`` is the cost in m^2/s^3.
    A_start:
        ``(6, 12n)`` CSC rows: x pos, vel, acc then y pos, vel, acc at t = 0.
    A_continuity:
        ``(6 (n-1), 12n)`` CSC rows: for each interior knot, x then y, pos,
        vel, acc of segment k at ``T_k`` minus segment k+1 at 0 (rhs 0).
    A_end:
        ``(6, 12n)`` CSC rows: x pos, vel, acc then y pos, vel, acc of the last
        segment at its end.
    sample_times:
        ``(n, S)`` local check times in s.
    zmp_rows:
        ``(n, S, 6)`` rows mapping one axis' segment coefficients to the ZMP
        coordinate (m) at the check times: ``basis(t, 0) - (h/g) basis(t, 2)``.
    """

    durations: tuple[float, ...]
    samples_per_segment: int
    com_height_m: float
    gravity: float
    P: sp.csc_matrix
    A_start: sp.csc_matrix
    A_continuity: sp.csc_matrix
    A_end: sp.csc_matrix
    sample_times: np.ndarray
    zmp_rows: np.ndarray

    @property
    def n_segments(self) -> int:
        """Number of segments."""
        return len(self.durations)

    @property
    def n_variables(self) -> int:
        """Length of the decision vector, ``12 n_seg``."""
        return 2 * N_COEFFS * self.n_segments


def readonly(array: np.ndarray) -> np.ndarray:
    """A C-contiguous, read-only view (or copy) of ``array``: shared results stay unchanged."""
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


def _col(n_seg: int, axis: int, segment: int) -> int:
    """First decision-vector index of ``(axis, segment)``."""
    return axis * N_COEFFS * n_seg + N_COEFFS * segment


def com_qp_structure(
    durations: Sequence[float] | np.ndarray,
    samples_per_segment: int | None = None,
    *,
    com_height_m: float,
    gravity: float = GRAVITY,
) -> ComQpStructure:
    """Build (or fetch from the cache) the QP structure for a timing.

    Parameters
    ----------
    durations:
        Segment durations in s (positive, finite), e.g. ``(1/3, 2/3, ...)``
        for alternating four-leg shifts and three-leg swings.
    samples_per_segment:
        ZMP check samples per segment, evenly spaced on ``[0, T_k]`` with both
        ends included (>= 2).  ``None`` uses
        :func:`default_samples_per_segment` (41 for segments of at most
        2/3 s).
    com_height_m:
        Constant COM height h in m (> 0).
    gravity:
        Gravity g in m/s^2 (> 0), default 9.81.

    Returns
    -------
    ComQpStructure
        The same object for equal (hashable, converted to float) arguments.
    """
    try:
        key = tuple(float(T) for T in np.asarray(durations, dtype=float).ravel())
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"durations must be a sequence of segment durations in s, got {durations!r}"
        ) from exc
    if np.ndim(durations) != 1 or len(key) == 0:
        raise ValueError(
            "durations must be a non-empty 1-D sequence of segment durations in s, "
            f"got shape {np.shape(durations)}"
        )
    if not all(math.isfinite(T) and T > 0.0 for T in key):
        raise ValueError(f"durations must be positive finite values in s, got {key}")
    if samples_per_segment is None:
        samples_per_segment = default_samples_per_segment(key)
    if (
        isinstance(samples_per_segment, bool)
        or not isinstance(samples_per_segment, (int, np.integer))
        or samples_per_segment < 2
    ):
        raise ValueError(
            "samples_per_segment must be an integer >= 2 (ZMP check samples per "
            f"segment, both ends included), got {samples_per_segment!r}"
        )
    h = float(com_height_m)
    g = float(gravity)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(
            f"com_height_m must be a positive finite height in m, got {com_height_m!r}"
        )
    if not (math.isfinite(g) and g > 0.0):
        raise ValueError(f"gravity must be a positive finite value in m/s^2, got {gravity!r}")
    return _build_structure(key, int(samples_per_segment), h, g)


def default_samples_per_segment(durations: Sequence[float] | np.ndarray) -> int:
    """Default number of ZMP check samples per segment for a timing.

    The same count is used for every segment, chosen so that the longest
    segment is sampled at least every :data:`MAX_SAMPLE_SPACING_S` (1/60 s)
    and never fewer than :data:`MIN_SAMPLES_PER_SEGMENT` samples: 41 samples
    for a 2/3 s three-leg swing (dt = 16.7 ms), which gives 8.3 ms on a 1/3 s
    four-leg shift.

    Why this holds between samples: along a segment the half-plane value
    ``f(t) = p x_zmp + q y_zmp + r + margin`` is a quintic in t.  Where the QP
    pushes the ZMP onto an edge, ``f`` touches 0 near a sample; if its true
    maximum is a distance ``delta <= dt/2`` from the nearest sample, the
    inter-sample excess is about ``0.5 |f''| delta^2 <= |f''| dt^2 / 8``.  On
    the crawl-gait benchmark (h = 0.15 m, 0.3 m support triangles, margin
    0.03 m) the active arcs have ``|f''|`` of a few 0.01 m/s^2, and the
    measured excess at 10x the density is below 2e-7 m with 41 samples (about
    7e-6 m with 21 samples, 5e-4 m with 5).  This is an empirical bound, not a
    guarantee for arbitrary inputs: re-check with
    :func:`paperrepro.planning.com_checks.max_zmp_violation`.

    Parameters
    ----------
    durations:
        Segment durations in s.

    Returns
    -------
    int
        Samples per segment, both ends included.
    """
    T = np.asarray(durations, dtype=float)
    if T.ndim != 1 or T.size == 0 or not np.all(np.isfinite(T)) or np.any(T <= 0.0):
        raise ValueError(
            f"durations must be a non-empty 1-D array of positive durations in s, got {T}"
        )
    intervals = math.ceil(float(T.max()) / MAX_SAMPLE_SPACING_S - 1e-9)
    return max(MIN_SAMPLES_PER_SEGMENT, intervals + 1)


def _state_rows(n_seg: int, segment: int, rows3: np.ndarray) -> sp.csc_matrix:
    """``(6, 12 n_seg)`` rows x pos, vel, acc then y pos, vel, acc of one segment."""
    block = sp.block_diag([rows3, rows3], format="csc")  # (6, 12): x coeffs then y coeffs
    cols = np.concatenate([_col(n_seg, axis, segment) + np.arange(N_COEFFS) for axis in range(2)])
    select = sp.csc_matrix(
        (np.ones(2 * N_COEFFS), (np.arange(2 * N_COEFFS), cols)),
        shape=(2 * N_COEFFS, 2 * N_COEFFS * n_seg),
    )
    return (block @ select).tocsc()


def zmp_sample_rows(
    durations: np.ndarray, samples: int, com_height_m: float, gravity: float
) -> tuple[np.ndarray, np.ndarray]:
    """ZMP rows at ``samples`` evenly spaced local times per segment, both ends included.

    Returns the ``(n, S)`` local times (s) and the ``(n, S, 6)`` rows mapping one axis'
    segment coefficients to the ZMP coordinate (m), Eq. 10 at constant height:
    ``basis(t, 0) - (h/g) basis(t, 2)``.
    """
    T = np.asarray(durations, dtype=float)
    times = T[:, None] * np.linspace(0.0, 1.0, samples)[None, :]
    flat = times.ravel()
    rows = zmp_at_height(basis(flat, 0), basis(flat, 2), com_height_m, gravity)
    return times, rows.reshape(T.size, samples, N_COEFFS)


@functools.lru_cache(maxsize=256)
def _build_structure(
    durations: tuple[float, ...], samples: int, com_height_m: float, gravity: float
) -> ComQpStructure:
    n = len(durations)
    nv = 2 * N_COEFFS * n
    T = np.asarray(durations)

    blocks = [2.0 * cost_matrix(Tk) for Tk in durations]
    P = sp.block_diag(blocks + blocks, format="csc")

    b0 = np.vstack([basis(0.0, d) for d in range(3)])  # (3, 6) pos, vel, acc at t = 0
    A_start = _state_rows(n, 0, b0)
    A_end = _state_rows(n, n - 1, np.vstack([basis(T[-1], d) for d in range(3)]))

    # Continuity rows: end of segment k minus start of segment k+1, per knot.
    knots = [
        _state_rows(n, k, np.vstack([basis(T[k], d) for d in range(3)])) - _state_rows(n, k + 1, b0)
        for k in range(n - 1)
    ]
    A_cont = sp.vstack(knots, format="csc") if knots else sp.csc_matrix((0, nv))

    sample_times, zmp_rows = zmp_sample_rows(T, samples, com_height_m, gravity)

    return ComQpStructure(
        durations=durations,
        samples_per_segment=samples,
        com_height_m=com_height_m,
        gravity=gravity,
        P=P,
        A_start=A_start,
        A_continuity=A_cont,
        A_end=A_end,
        sample_times=readonly(sample_times),
        zmp_rows=readonly(zmp_rows),
    )
