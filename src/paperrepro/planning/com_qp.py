"""The minimum-acceleration COM QP of one MIQP candidate, as a problem object (Eq. 10-11).

For segment durations ``T_k`` (s) the quadratic program is

    minimise    sum_k  c_xk^T Q(T_k) c_xk + c_yk^T Q(T_k) c_yk      (Eq. 11)
    subject to  start position / velocity / acceleration (x and y),
                C2 continuity (pos, vel, acc) at every interior knot,
                optional terminal position / velocity / acceleration,
                p x_zmp + q y_zmp + r <= -margin at the check samples of
                every segment, for every half-plane (p, q, r) of its
                support polygon (Table 3),

with the ZMP of Eq. 10 at constant COM height h (zdd = 0):
``x_zmp = x - (h / g) xdd``, ``y_zmp = y - (h / g) ydd``.

In TOWR's spirit the QP is assembled from separate pieces: the variables, cost and the
timing's constraint rows are the cached :class:`~paperrepro.planning.com_structure.ComQpStructure`;
:class:`ComQp` adds what changes between candidates (half-planes, boundary states, margin,
labels) and has one method per piece (:meth:`ComQp.cost`, :meth:`ComQp.equalities`,
:meth:`ComQp.zmp_inequalities`) and the assembled :meth:`ComQp.problem`, a
:class:`qpsolvers.Problem`. Solving is :func:`paperrepro.planning.com_solve.solve_com`, the
diagnosis of a failure :mod:`paperrepro.planning.com_diagnosis`, and the post-hoc checks of a
solution :mod:`paperrepro.planning.com_checks`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from qpsolvers import Problem, Solution, solve_problem

from paperrepro.planning.com_structure import ComQpStructure
from paperrepro.planning.quintic import N_COEFFS

__all__ = [
    "FAMILY_CONTINUITY",
    "FAMILY_START",
    "FAMILY_TERMINAL",
    "FAMILY_ZMP",
    "PIQP_SETTINGS",
    "ComQp",
    "ComQpInfeasible",
    "ComQpSolverError",
    "ComSolution",
    "PiqpRun",
    "check_halfplanes",
    "run_piqp",
]

#: PIQP settings used for the main solve (names are attributes of
#: ``piqp.Settings``; qpsolvers forwards them with ``setattr``).
PIQP_SETTINGS: dict[str, float | int] = {
    "eps_abs": 1e-9,
    "eps_rel": 1e-10,
    "eps_duality_gap_abs": 1e-9,
    "eps_duality_gap_rel": 1e-10,
    "max_iter": 500,
}

FAMILY_ZMP = "ZMP support polygon"
FAMILY_START = "start state"
FAMILY_TERMINAL = "terminal state"
FAMILY_CONTINUITY = "continuity"

#: Tolerance on ``sqrt(p^2 + q^2) == 1`` for the half-plane rows.
_NORMAL_ATOL = 1e-6


class ComQpInfeasible(ValueError):
    """The COM QP has no solution.

    Attributes
    ----------
    segment:
        Index of the segment the failure is attributed to.
    label:
        Human-readable label of that segment (``ComQp.labels[segment]``).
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
    primal_residual:
        qpsolvers' :meth:`~qpsolvers.Solution.primal_residual` of the solution: the largest
        equality mismatch or ZMP row excess, in the rows' units (m, m/s, m/s^2).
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
    primal_residual: float


def check_halfplanes(halfplanes: Sequence[np.ndarray], n_seg: int) -> tuple[np.ndarray, ...]:
    """The per-segment ``(m_k, 3)`` half-planes as float arrays; one-line errors otherwise."""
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
    return tuple(out)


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


def _check_margin(margin: float) -> float:
    try:
        value = float(margin)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"margin must be a finite distance >= 0 in m, got {margin!r}") from exc
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"margin must be a finite distance >= 0 in m, got {margin!r}")
    return value


def _check_labels(labels: Sequence[str] | None, n_seg: int) -> tuple[str, ...]:
    if labels is None:
        return tuple(f"segment {k}" for k in range(n_seg))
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
    return tuple(" ".join(str(label).split()) for label in labels)


@dataclass(frozen=True, eq=False)
class ComQp:
    """One candidate's COM QP: the timing's cached structure plus what the candidate fixes.

    Construction checks and normalises the inputs (one-line ``ValueError`` otherwise); the
    arrays given are used as they are and must not be modified afterwards.

    Attributes
    ----------
    structure:
        Timing-dependent structure from
        :func:`~paperrepro.planning.com_structure.com_qp_structure`.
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
    labels:
        One label per segment (e.g. ``"iteration 3 swing"``) for error messages;
        ``None`` gives ``"segment k"``.
    """

    structure: ComQpStructure
    halfplanes: Sequence[np.ndarray]
    start: np.ndarray
    end: np.ndarray | None
    margin: float
    labels: Sequence[str] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.structure, ComQpStructure):
            raise ValueError(
                "structure must be a ComQpStructure from com_qp_structure(), "
                f"got {type(self.structure)}"
            )
        n = self.structure.n_segments
        # Frozen: the checked, normalised values replace the given ones once, here.
        set_ = object.__setattr__
        set_(self, "halfplanes", check_halfplanes(self.halfplanes, n))
        set_(self, "start", _check_state(self.start, "start", allow_nan=False))
        if self.end is not None:
            set_(self, "end", _check_state(self.end, "end", allow_nan=True))
        set_(self, "margin", _check_margin(self.margin))
        set_(self, "labels", _check_labels(self.labels, n))

    @property
    def n_segments(self) -> int:
        """Number of segments."""
        return self.structure.n_segments

    @property
    def n_variables(self) -> int:
        """Length of the decision vector, ``12 n_seg``."""
        return self.structure.n_variables

    def cost(self) -> tuple[sp.csc_matrix, np.ndarray]:
        """``P (12n, 12n)`` and ``q (12n,)`` of the cost ``0.5 z^T P z + q^T z`` (m^2/s^3)."""
        return self.structure.P, np.zeros(self.n_variables)

    def equalities(self, include_end: bool = True) -> tuple[sp.csc_matrix, np.ndarray]:
        """``A z = b``: start state, knot continuity and the given terminal components.

        ``include_end=False`` drops the terminal rows (for the diagnosis).
        """
        s = self.structure
        blocks = [s.A_start, s.A_continuity]
        rhs = [self.start.ravel(), np.zeros(s.A_continuity.shape[0])]
        if include_end and self.end is not None:
            free = np.isnan(self.end.ravel())
            if not np.all(free):
                keep = np.flatnonzero(~free)
                blocks.append(s.A_end[keep])
                rhs.append(self.end.ravel()[keep])
        return sp.vstack(blocks, format="csc"), np.concatenate(rhs)

    def zmp_inequalities(
        self, segments: Sequence[int] | None = None
    ) -> tuple[sp.csc_matrix, np.ndarray]:
        """Sparse ZMP inequalities ``G z <= h`` at the check samples of ``segments`` (all if None).

        Rows run half-plane by half-plane of each segment, sample by sample within a
        half-plane; ``h`` is in m.
        """
        if segments is None:
            G, h, _ = self._zmp_all
            return G, h
        G, h, _ = self._assemble_zmp(list(segments))
        return G, h

    def zmp_distances(self, z: np.ndarray) -> np.ndarray:
        """Signed distances (m, + inside) of the ZMP of ``z`` to every half-plane's line, per row
        of :meth:`zmp_inequalities`."""
        G, _, r = self._zmp_all
        return -(G @ z + r)

    def problem(self, segments: Sequence[int] | None = None, include_end: bool = True) -> Problem:
        """The assembled :class:`qpsolvers.Problem`, optionally restricted for the diagnosis:
        the ZMP rows of ``segments`` only (all if None), the terminal rows if ``include_end``."""
        P, q = self.cost()
        G, h = self.zmp_inequalities(segments)
        A, b = self.equalities(include_end)
        return Problem(
            P,
            q,
            G if G.shape[0] else None,
            h if G.shape[0] else None,
            A if A.shape[0] else None,
            b if A.shape[0] else None,
        )

    @cached_property
    def _zmp_all(self) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        # Shared by the solve and the margin of its solution: assembled once.
        return self._assemble_zmp(list(range(self.n_segments)))

    def _assemble_zmp(self, segments: list[int]) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        """``G``, ``h`` and ``r`` (the half-plane offsets repeated per row) of ``segments``."""
        structure = self.structure
        n = structure.n_segments
        S = structure.samples_per_segment
        nv = structure.n_variables
        if not segments:
            return sp.csc_matrix((0, nv)), np.zeros(0), np.zeros(0)
        halfplanes = self.halfplanes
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
        return G, -self.margin - r, r


@dataclass(frozen=True, eq=False)
class PiqpRun:
    """One PIQP solve through qpsolvers: the :class:`qpsolvers.Solution` and PIQP's verdict.

    ``x`` is the primal solution (m, m/s, ... coefficients) when PIQP reports it solved and it
    is finite of the right length, else ``None`` (qpsolvers hands back an ``x`` on failure).
    """

    solution: Solution
    status: str
    iterations: int
    x: np.ndarray | None


def _status_name(status: object) -> str:
    return getattr(status, "name", str(status))


def run_piqp(problem: Problem, settings: dict[str, float | int]) -> PiqpRun:
    """Solve ``problem`` with PIQP (``settings`` are ``piqp.Settings`` attributes)."""
    n = problem.q.shape[0]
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
    return PiqpRun(solution, status, iterations, np.asarray(x, dtype=float) if ok else None)
