"""Minimum-acceleration COM trajectory QP with ZMP support-polygon constraints.

The body COM trajectory in x and y is a chain of quintic segments (see
:mod:`paperrepro.planning.quintic`, coefficient order ``[a5, ..., a0]``).
For segment durations ``T_k`` (s) the quadratic program is

    minimise    sum_k  c_xk^T Q(T_k) c_xk + c_yk^T Q(T_k) c_yk      (Eq. 11)
    subject to  start position / velocity / acceleration (x and y),
                C2 continuity (pos, vel, acc) at every interior knot,
                optional terminal position / velocity / acceleration,
                p x_zmp + q y_zmp + r <= -margin at the check samples of
                every segment, for every half-plane (p, q, r) of its
                support polygon,

with the ZMP of Eq. 10 at constant COM height h (zdd = 0):

    x_zmp = x - (h / g) xdd,   y_zmp = y - (h / g) ydd.

Decision vector layout (length ``12 n_seg``): all x coefficients segment by
segment, then all y coefficients: index ``axis * 6 n_seg + 6 k + j``.

Everything that depends only on the timing (cost, equality rows, ZMP sampling
rows) lives in a cached :class:`ComQpStructure`; only the half-plane numbers,
the boundary states and the margin change between candidates.  The QP is
solved with PIQP through :func:`qpsolvers.solve_problem`.  When PIQP fails,
cheap diagnostic variants are solved to name the segment and the constraint
family responsible, and :class:`ComQpInfeasible` is raised.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from qpsolvers import Problem, solve_problem

from paperrepro.planning.quintic import N_COEFFS, basis, cost_matrix

__all__ = [
    "FAMILY_CONTINUITY",
    "FAMILY_START",
    "FAMILY_TERMINAL",
    "FAMILY_ZMP",
    "GRAVITY",
    "MAX_SAMPLE_SPACING_S",
    "MIN_SAMPLES_PER_SEGMENT",
    "PIQP_SETTINGS",
    "ComQpInfeasible",
    "ComQpSolverError",
    "ComQpStructure",
    "ComSolution",
    "com_qp_structure",
    "continuity_residuals",
    "default_samples_per_segment",
    "max_zmp_violation",
    "solve_com",
    "zmp_positions",
]

#: Standard gravity in m/s^2.
GRAVITY = 9.81

#: Largest spacing (s) between ZMP check samples used by the default density.
#: See :func:`default_samples_per_segment` for the inter-sample argument.
MAX_SAMPLE_SPACING_S = 1.0 / 60.0
#: Lower bound on the default number of check samples per segment.
MIN_SAMPLES_PER_SEGMENT = 11

#: PIQP settings used for the main solve (names are attributes of
#: ``piqp.Settings``; qpsolvers forwards them with ``setattr``).
PIQP_SETTINGS: dict[str, float | int] = {
    "eps_abs": 1e-9,
    "eps_rel": 1e-10,
    "eps_duality_gap_abs": 1e-9,
    "eps_duality_gap_rel": 1e-10,
    "max_iter": 500,
}
#: Looser settings for the diagnostic feasibility re-solves.
_DIAGNOSTIC_SETTINGS: dict[str, float | int] = {
    "eps_abs": 1e-8,
    "eps_rel": 1e-9,
    "max_iter": 500,
}

FAMILY_ZMP = "ZMP support polygon"
FAMILY_START = "start state"
FAMILY_TERMINAL = "terminal state"
FAMILY_CONTINUITY = "continuity"

#: Tolerance on ``sqrt(p^2 + q^2) == 1`` for the half-plane rows.
_NORMAL_ATOL = 1e-6
#: Analytic checks of fixed ZMP points (start/end) tolerate this much, in m.
_POINT_ATOL = 1e-9
#: Accepted residuals of a solution PIQP reports as solved.
_EQUALITY_RESIDUAL_MAX = 1e-8
_INEQUALITY_RESIDUAL_MAX = 1e-8


class ComQpInfeasible(ValueError):
    """The COM QP has no solution.

    Attributes
    ----------
    segment:
        Index of the segment the failure is attributed to.
    label:
        Human-readable label of that segment (``iteration_labels[segment]``
        or ``"segment k"``).
    family:
        Constraint family responsible: one of :data:`FAMILY_ZMP`,
        :data:`FAMILY_START`, :data:`FAMILY_TERMINAL`,
        :data:`FAMILY_CONTINUITY`.
    status:
        PIQP status name of the original solve.
    """

    def __init__(self, message: str, *, segment: int, label: str, family: str, status: str):
        super().__init__(message)
        self.segment = segment
        self.label = label
        self.family = family
        self.status = status


class ComQpSolverError(RuntimeError):
    """PIQP failed although the diagnostics found no infeasible constraint family."""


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


@dataclass(frozen=True, eq=False)
class ComSolution:
    """Solved COM trajectory.

    Attributes
    ----------
    coeffs:
        ``(n_seg, 2, 6)`` coefficients ``[a5, ..., a0]`` per segment for x
        (index 0) and y (index 1); positions in m, local time in s.
    durations:
        ``(n_seg,)`` segment durations in s.
    cost:
        Integral of the squared COM acceleration, x plus y, in m^2/s^3.
    zmp_min_margin:
        Smallest signed distance (m) of the ZMP inside its support polygon
        over all check samples and half-planes; ``>= margin`` up to solver
        tolerance.
    solve_time_s:
        Wall-clock time in s of the successful solve: inequality assembly,
        qpsolvers conversion and PIQP.
    status:
        PIQP status name (``"PIQP_SOLVED"``).
    margin:
        Requested ZMP margin in m.
    com_height_m, gravity:
        h (m) and g (m/s^2) used for the ZMP.
    samples_per_segment:
        ZMP check samples per segment used in the solve.
    continuity_residual:
        Largest absolute mismatch of pos (m), vel (m/s) or acc (m/s^2) at
        the interior knots.
    iterations:
        PIQP iteration count.
    """

    coeffs: np.ndarray
    durations: np.ndarray
    cost: float
    zmp_min_margin: float
    solve_time_s: float
    status: str
    margin: float
    com_height_m: float
    gravity: float
    samples_per_segment: int
    continuity_residual: float
    iterations: int


# --------------------------------------------------------------------------
# Structure
# --------------------------------------------------------------------------


def _readonly(array: np.ndarray) -> np.ndarray:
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
    guarantee for arbitrary inputs: re-check with :func:`max_zmp_violation`.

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

    # ZMP sampling rows.
    unit = np.linspace(0.0, 1.0, samples)
    sample_times = T[:, None] * unit[None, :]  # (n, S)
    flat = sample_times.ravel()
    zmp_rows = (basis(flat, 0) - (com_height_m / gravity) * basis(flat, 2)).reshape(
        n, samples, N_COEFFS
    )

    return ComQpStructure(
        durations=durations,
        samples_per_segment=samples,
        com_height_m=com_height_m,
        gravity=gravity,
        P=P,
        A_start=A_start,
        A_continuity=A_cont,
        A_end=A_end,
        sample_times=_readonly(sample_times),
        zmp_rows=_readonly(zmp_rows),
    )


# --------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------


def _check_halfplanes(halfplanes: Sequence[np.ndarray], n_seg: int) -> list[np.ndarray]:
    if isinstance(halfplanes, np.ndarray) and halfplanes.ndim == 2:
        raise ValueError(
            "halfplanes must be a list with one (m_k, 3) array per segment, got a single "
            f"array of shape {halfplanes.shape}"
        )
    try:
        items = list(halfplanes)
    except TypeError as exc:
        raise ValueError(
            f"halfplanes must be a list of {n_seg} arrays of shape (m_k, 3), got {halfplanes!r}"
        ) from exc
    if len(items) != n_seg:
        raise ValueError(
            f"halfplanes must have one (m_k, 3) array per segment ({n_seg}), got {len(items)}"
        )
    out = []
    for k, H in enumerate(items):
        H = np.asarray(H, dtype=float)
        if H.ndim != 2 or H.shape[1] != 3 or H.shape[0] == 0:
            raise ValueError(
                f"halfplanes[{k}] must have shape (m_k >= 1, 3) with rows (p, q, r), got {H.shape}"
            )
        if not np.all(np.isfinite(H)):
            raise ValueError(f"halfplanes[{k}] must be finite, got NaN or inf")
        norms = np.hypot(H[:, 0], H[:, 1])
        bad = np.abs(norms - 1.0) > _NORMAL_ATOL
        if np.any(bad):
            raise ValueError(
                f"halfplanes[{k}] rows must be normalised so that sqrt(p^2 + q^2) = 1 "
                f"(r in m); row(s) {np.flatnonzero(bad).tolist()} have norms "
                f"{norms[bad].tolist()}"
            )
        out.append(H)
    return out


def _check_state(state: np.ndarray, name: str, allow_nan: bool) -> np.ndarray:
    state = np.asarray(state, dtype=float)
    if state.shape != (2, 3):
        raise ValueError(
            f"{name} must have shape (2, 3): rows x, y; columns position (m), velocity "
            f"(m/s), acceleration (m/s^2); got {state.shape}"
        )
    if allow_nan:
        if np.any(np.isinf(state)):
            raise ValueError(f"{name} must be finite or NaN (= free), got inf")
    elif not np.all(np.isfinite(state)):
        raise ValueError(f"{name} must be finite, got {state.tolist()}")
    return state


def _check_labels(labels: Sequence[str] | None, n_seg: int) -> list[str]:
    if labels is None:
        return [f"segment {k}" for k in range(n_seg)]
    if isinstance(labels, str):
        raise ValueError(
            f"iteration_labels must be a sequence of {n_seg} strings, got a single string"
        )
    labels = list(labels)
    if len(labels) != n_seg:
        raise ValueError(
            f"iteration_labels must have one label per segment ({n_seg}), got {len(labels)}"
        )
    # Keep messages on one line.
    return [" ".join(str(label).split()) for label in labels]


# --------------------------------------------------------------------------
# Assembly and solve
# --------------------------------------------------------------------------


def _assemble_zmp(
    structure: ComQpStructure,
    halfplanes: list[np.ndarray],
    margin: float,
    segments: Sequence[int] | None = None,
) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """Sparse ZMP inequalities ``G z <= h`` for the selected segments.

    Returns ``G``, ``h`` and ``r`` (the half-plane offsets repeated per row).
    """
    n = structure.n_segments
    S = structure.samples_per_segment
    if segments is None:
        segments = range(n)
    segments = list(segments)
    nv = structure.n_variables
    if not segments:
        return sp.csc_matrix((0, nv)), np.zeros(0), np.zeros(0)
    H = np.concatenate([halfplanes[k] for k in segments])  # (M, 3)
    seg = np.repeat(np.asarray(segments), [halfplanes[k].shape[0] for k in segments])
    M = H.shape[0]
    Z = structure.zmp_rows[seg]  # (M, S, 6)
    data = np.concatenate((H[:, 0, None, None] * Z, H[:, 1, None, None] * Z), axis=2)
    j = np.arange(N_COEFFS)
    cols = np.concatenate(
        (N_COEFFS * seg[:, None] + j, N_COEFFS * n + N_COEFFS * seg[:, None] + j), axis=1
    )  # (M, 12)
    cols = np.broadcast_to(cols[:, None, :], data.shape)
    rows = np.broadcast_to(np.arange(M * S).reshape(M, S, 1), data.shape)
    G = sp.csc_matrix((data.ravel(), (rows.ravel(), cols.ravel())), shape=(M * S, nv))
    r = np.repeat(H[:, 2], S)
    return G, -margin - r, r


def _equalities(
    structure: ComQpStructure,
    start: np.ndarray,
    end: np.ndarray | None,
    include_end: bool = True,
) -> tuple[sp.csc_matrix, np.ndarray]:
    blocks = [structure.A_start, structure.A_continuity]
    rhs = [start.ravel(), np.zeros(structure.A_continuity.shape[0])]
    if include_end and end is not None:
        free = np.isnan(end.ravel())
        if not np.all(free):
            keep = np.flatnonzero(~free)
            blocks.append(structure.A_end[keep])
            rhs.append(end.ravel()[keep])
    return sp.vstack(blocks, format="csc"), np.concatenate(rhs)


@dataclass(frozen=True)
class _RawResult:
    x: np.ndarray | None
    status: str
    iterations: int


def _status_name(status: object) -> str:
    return getattr(status, "name", str(status))


def _run_piqp(
    P: sp.csc_matrix,
    G: sp.csc_matrix,
    h: np.ndarray,
    A: sp.csc_matrix,
    b: np.ndarray,
    settings: dict[str, float | int],
) -> _RawResult:
    n = P.shape[0]
    problem = Problem(
        P,
        np.zeros(n),
        G if G.shape[0] else None,
        h if G.shape[0] else None,
        A if A.shape[0] else None,
        b if A.shape[0] else None,
    )
    solution = solve_problem(problem, solver="piqp", **settings)
    info = (solution.extras or {}).get("info")
    status = _status_name(info.status) if info is not None else "UNKNOWN"
    iterations = int(getattr(info, "iter", -1)) if info is not None else -1
    x = solution.x
    ok = (
        bool(solution.found)
        and status == "PIQP_SOLVED"
        and x is not None
        and np.shape(x) == (n,)
        and bool(np.all(np.isfinite(x)))
    )
    return _RawResult(np.asarray(x, dtype=float) if ok else None, status, iterations)


def solve_com(
    structure: ComQpStructure,
    halfplanes: Sequence[np.ndarray],
    start: np.ndarray,
    end: np.ndarray | None,
    margin: float,
    iteration_labels: Sequence[str] | None = None,
) -> ComSolution:
    """Solve the minimum-acceleration COM QP for one candidate.

    Parameters
    ----------
    structure:
        Timing-dependent structure from :func:`com_qp_structure`.
    halfplanes:
        One ``(m_k, 3)`` array per segment with rows ``(p, q, r)``,
        ``sqrt(p^2 + q^2) = 1``, ``r`` in m; ``p x + q y + r <= 0`` is inside
        the support polygon.
    start:
        ``(2, 3)`` initial state: rows x, y; columns position (m), velocity
        (m/s), acceleration (m/s^2).
    end:
        ``(2, 3)`` terminal state in the same layout, or ``None`` for a free
        end.  NaN entries leave that component free.
    margin:
        Required distance (m, >= 0) of the ZMP inside every half-plane:
        ``p x_zmp + q y_zmp + r <= -margin`` at all check samples.
    iteration_labels:
        Optional label per segment (e.g. ``"iteration 3 swing"``) used in
        error messages.

    Returns
    -------
    ComSolution

    Raises
    ------
    ComQpInfeasible
        The constraints cannot be met; the one-line message names the
        segment label and the constraint family responsible.
    ComQpSolverError
        PIQP failed but no constraint family could be shown infeasible.
    ValueError
        Malformed inputs.
    """
    if not isinstance(structure, ComQpStructure):
        raise ValueError(
            f"structure must be a ComQpStructure from com_qp_structure(), got {type(structure)}"
        )
    n = structure.n_segments
    H = _check_halfplanes(halfplanes, n)
    start = _check_state(start, "start", allow_nan=False)
    if end is not None:
        end = _check_state(end, "end", allow_nan=True)
    try:
        margin = float(margin)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"margin must be a finite distance >= 0 in m, got {margin!r}") from exc
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin must be a finite distance >= 0 in m, got {margin!r}")
    labels = _check_labels(iteration_labels, n)

    t0 = time.perf_counter()
    G, h, r = _assemble_zmp(structure, H, margin)
    A, b = _equalities(structure, start, end)
    raw = _run_piqp(structure.P, G, h, A, b, PIQP_SETTINGS)
    elapsed = time.perf_counter() - t0

    if raw.x is None:
        _diagnose_and_raise(structure, H, start, end, margin, labels, raw.status)

    z = raw.x
    eq_res = float(np.max(np.abs(A @ z - b))) if A.shape[0] else 0.0
    gz = G @ z
    ineq_res = float(np.max(gz - h))
    if eq_res > _EQUALITY_RESIDUAL_MAX or ineq_res > _INEQUALITY_RESIDUAL_MAX:
        raise ComQpSolverError(
            f"PIQP reported {raw.status} but the solution violates the constraints: "
            f"equality residual {eq_res:.3g} (expected <= {_EQUALITY_RESIDUAL_MAX:g}), "
            f"ZMP inequality residual {ineq_res:.3g} m (expected <= "
            f"{_INEQUALITY_RESIDUAL_MAX:g} m)"
        )
    coeffs = z.reshape(2, n, N_COEFFS).transpose(1, 0, 2)
    cont = structure.A_continuity @ z
    return ComSolution(
        coeffs=_readonly(coeffs),
        durations=_readonly(np.asarray(structure.durations)),
        cost=float(0.5 * z @ (structure.P @ z)),
        zmp_min_margin=float(np.min(-(gz + r))),
        solve_time_s=elapsed,
        status=raw.status,
        margin=margin,
        com_height_m=structure.com_height_m,
        gravity=structure.gravity,
        samples_per_segment=structure.samples_per_segment,
        continuity_residual=float(np.max(np.abs(cont))) if cont.size else 0.0,
        iterations=raw.iterations,
    )


# --------------------------------------------------------------------------
# Diagnostics
# --------------------------------------------------------------------------


def _region_empty(H: np.ndarray, margin: float) -> bool:
    """True if no point is at least ``margin`` inside all half-planes of ``H``."""
    from scipy.optimize import linprog  # diagnostics only: keep it off the import path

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


def _feasible(
    structure: ComQpStructure,
    H: list[np.ndarray],
    start: np.ndarray,
    end: np.ndarray | None,
    margin: float,
    segments: Sequence[int],
    include_end: bool,
) -> bool:
    G, h, _ = _assemble_zmp(structure, H, margin, segments)
    A, b = _equalities(structure, start, end, include_end)
    return _run_piqp(structure.P, G, h, A, b, _DIAGNOSTIC_SETTINGS).x is not None


def _diagnose_and_raise(
    structure: ComQpStructure,
    H: list[np.ndarray],
    start: np.ndarray,
    end: np.ndarray | None,
    margin: float,
    labels: list[str],
    status: str,
) -> None:
    n = structure.n_segments
    ratio = structure.com_height_m / structure.gravity

    def fail(k: int, family: str, detail: str) -> None:
        message = (
            f"COM QP infeasible at {labels[k]} (segment {k}): {family}: {detail} "
            f"[margin {margin:g} m, PIQP status {status}]"
        )
        raise ComQpInfeasible(message, segment=k, label=labels[k], family=family, status=status)

    # 1. A support polygon that is empty once shrunk by the margin.
    for k in range(n):
        if _region_empty(H[k], margin):
            fail(k, FAMILY_ZMP, "the support polygon shrunk by the margin is empty")
    # 2. The ZMP is continuous at knots, so consecutive polygons must overlap.
    for k in range(n - 1):
        if _region_empty(np.vstack((H[k], H[k + 1])), margin):
            fail(
                k + 1,
                FAMILY_CONTINUITY,
                f"the ZMP is continuous at the knot after {labels[k]} but the support "
                f"polygons of {labels[k]} and {labels[k + 1]} shrunk by the margin "
                "do not overlap",
            )
    # 3. The start state fixes the ZMP at t = 0.
    zmp0 = start[:, 0] - ratio * start[:, 2]
    v = _point_violation(H[0], zmp0, margin)
    if v > _POINT_ATOL:
        fail(
            0,
            FAMILY_START,
            f"the start state puts the ZMP at ({zmp0[0]:.4g}, {zmp0[1]:.4g}) m, "
            f"{v:.3g} m beyond the margin of the support polygon",
        )
    # 4. A fully given terminal position and acceleration fix the final ZMP.
    if end is not None and not np.any(np.isnan(end[:, [0, 2]])):
        zmp1 = end[:, 0] - ratio * end[:, 2]
        v = _point_violation(H[-1], zmp1, margin)
        if v > _POINT_ATOL:
            fail(
                n - 1,
                FAMILY_TERMINAL,
                f"the terminal state puts the ZMP at ({zmp1[0]:.4g}, {zmp1[1]:.4g}) m, "
                f"{v:.3g} m beyond the margin of the support polygon",
            )
    # 5. First segment whose ZMP constraint cannot be met from the start state
    #    (no terminal equality).  Feasibility is monotone in the prefix length,
    #    so bisect.
    if not _feasible(structure, H, start, end, margin, range(n), include_end=False):
        lo, hi = 0, n - 1  # smallest k with prefix 0..k infeasible lies in [lo, hi]
        while lo < hi:
            mid = (lo + hi) // 2
            if _feasible(structure, H, start, end, margin, range(mid + 1), include_end=False):
                lo = mid + 1
            else:
                hi = mid
        fail(
            lo,
            FAMILY_ZMP,
            "the ZMP cannot be kept inside the support polygon by the margin from the "
            "start state within the segment durations (C2 continuity, no terminal state)",
        )
    # 6. Without the terminal equality everything is feasible.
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


# --------------------------------------------------------------------------
# Checks on solutions
# --------------------------------------------------------------------------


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
    T = np.asarray(solution.durations, dtype=float)
    n = T.size
    t = T[:, None] * np.linspace(0.0, 1.0, int(density))[None, :]
    flat = t.ravel()
    ratio = solution.com_height_m / solution.gravity
    Z = (basis(flat, 0) - ratio * basis(flat, 2)).reshape(n, int(density), N_COEFFS)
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
    H = _check_halfplanes(halfplanes, n)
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
