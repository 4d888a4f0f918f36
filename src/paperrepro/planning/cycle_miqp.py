"""One crawl cycle's MIQP: the leg order, the stride and every leg step's support-switch time.

The cycle's COM spline has one knot grid for all assignments: each leg step is cut at every
lift-off option (``shift_samples``), then the closing four-leg shift follows if any. So the
continuous variables, the cost and the equality rows are those of one cached
:class:`~paperrepro.planning.com_structure.ComQpStructure`, and an assignment changes only

- which polygon each segment's ZMP samples lie in: a segment of leg step k before its
  lift-off lies in the four-leg polygon, one after it in the triangle of the three others
  (the support-switch timing of a ZMP MIQP planner; the binaries of the segments between the
  options), and
- the layout: the leg order (which leg swings in which step; under ``leg_order=miqp`` one of
  the crawl's four lateral sequences) and the stride (a fraction of the longest stride), one
  hot choice among their combinations: they set every foothold and polygon, and the end
  state.

Objective: the COM's squared acceleration (Eq. 11) plus the swing feet's (known in closed form
for a given swing time and foot travel, see :data:`SWING_A`) plus the progress term (the
distance the stance centre still has to go after the cycle, weighted). The last two are known
before any QP is solved, and each assignment's QP has the feasible set of the relaxation in
which every switchable segment is four-legged (triangles lie inside their quadrilateral), so

    bound(c) = swing(c) + progress(c) + COM cost of the layout's relaxation

is a valid lower bound of c's objective; :func:`paperrepro.planning.miqp.enumerate_miqp`
prunes with it. :mod:`paperrepro.planning.miqp_scip` solves the same problem as one MIQP.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from paperrepro.planning import com_qp
from paperrepro.planning.com_structure import ComQpStructure

__all__ = [
    "SWING_A",
    "SWING_B",
    "Assignment",
    "CycleMiqp",
    "Layout",
    "Segment",
    "assignment_label",
    "swing_effort",
]

#: The squared acceleration of one swing, integrated over it, is ``(A d^2 + B h^2) / T^3``
#: (m^2/s^3) for a horizontal travel ``d`` (m) along the minimum-jerk
#: :func:`~paperrepro.planning.gait.smoothstep` and a rise ``h`` (m) along ``sin^2`` in
#: ``T`` s: A = int_0^1 s''(t)^2 dt = 120/7 and B = 2 pi^4 (tested against the sampled path).
SWING_A, SWING_B = 120.0 / 7.0, 2.0 * np.pi**4


def swing_effort(travel: np.ndarray, height: float, seconds: np.ndarray) -> np.ndarray:
    """Integrated squared acceleration (m^2/s^3) of swings of horizontal ``travel`` (m),
    rise ``height`` (m) and duration ``seconds`` (s); arrays broadcast."""
    travel, seconds = np.asarray(travel, dtype=float), np.asarray(seconds, dtype=float)
    return (SWING_A * travel**2 + SWING_B * height**2) / seconds**3


def assignment_label(order, stride_m: float, shifts) -> str:
    """A cycle's discrete choice: its legs (0-based ``order``, named 1-based) in swing order,
    its stride (m of stance-centre travel) and each leg step's shift (samples)."""
    legs = "-".join(str(int(leg) + 1) for leg in order)
    steps = "-".join(str(int(s)) for s in shifts)
    return f"legs {legs}, stride {stride_m:.3f} m, shifts {steps}"


@dataclass(frozen=True)
class Segment:
    """One spline segment: control samples ``[first, end)`` of leg step ``step`` (0-based).

    ``closing``: the closing four-leg shift after the last step. Otherwise the segment is
    four-legged when the step's shift covers it (``end <= shift``), three-legged when the
    step's leg is lifted.
    """

    step: int
    first: int
    end: int
    closing: bool = False

    def four_legged(self, shift: int) -> bool:
        return self.closing or self.end <= shift


@dataclass(frozen=True)
class Layout:
    """Where the feet go: the legs (0-based) in swing order and the stride (m)."""

    order: tuple[int, ...]
    stride: float


@dataclass(frozen=True)
class Assignment:
    """One discrete assignment: the layout's index and each leg step's shift (samples)."""

    layout: int
    shifts: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class CycleMiqp:
    """Everything one cycle's MIQP needs, for any solver.

    ``four_legged[i][j]`` and ``three_legged[i][j]`` are segment j's half-planes ``(m, 3)``
    under layout i (both the same array where the segment is never switched); ``ends[i]`` the
    ``(2, 3)`` end state of layout i (NaN entries free); ``progress`` ``(n_layouts,)`` and
    ``swing`` ``(n_layouts, n_steps, n_options)`` the costs known before a QP (m^2/s^3).
    ``shared``: one shift for every step (the assignment set of the older formulation).
    """

    structure: ComQpStructure
    segments: tuple[Segment, ...]
    shift_options: tuple[int, ...]
    layouts: tuple[Layout, ...]
    start: np.ndarray
    ends: tuple[np.ndarray, ...]
    margin: float
    four_legged: tuple[tuple[np.ndarray, ...], ...]
    three_legged: tuple[tuple[np.ndarray, ...], ...]
    progress: np.ndarray
    swing: np.ndarray
    shared: bool
    labels: tuple[str, ...]

    @property
    def n_steps(self) -> int:
        return self.swing.shape[1]

    def assignments(self) -> list[Assignment]:
        n = self.n_steps
        if self.shared:
            timings = [(s,) * n for s in self.shift_options]
        else:
            timings = list(itertools.product(self.shift_options, repeat=n))
        return [Assignment(i, t) for i in range(len(self.layouts)) for t in timings]

    def relaxed(self, layout: int) -> Assignment:
        """The assignment whose QP is the layout's relaxation: every step shifts longest."""
        return Assignment(layout, (self.shift_options[-1],) * self.n_steps)

    def describe(self, a: Assignment) -> str:
        """``"legs 1-2-4-3, stride 0.100 m, shifts 20-15-20-15"`` (legs 1-based)."""
        layout = self.layouts[a.layout]
        return assignment_label(layout.order, layout.stride, a.shifts)

    def known_cost(self, a: Assignment) -> float:
        """The objective's part known before the QP: swings plus progress (m^2/s^3)."""
        columns = [self.shift_options.index(s) for s in a.shifts]
        swing = self.swing[a.layout, np.arange(self.n_steps), columns]
        return float(np.sum(swing) + self.progress[a.layout])

    def halfplanes(self, a: Assignment) -> list[np.ndarray]:
        i = a.layout
        return [
            self.four_legged[i][j]
            if seg.four_legged(a.shifts[seg.step])
            else self.three_legged[i][j]
            for j, seg in enumerate(self.segments)
        ]

    def qp(self, a: Assignment) -> com_qp.ComQp:
        return com_qp.ComQp(
            self.structure,
            self.halfplanes(a),
            self.start,
            self.ends[a.layout],
            self.margin,
            self.labels,
        )


def check_sizes(miqp: CycleMiqp) -> None:
    """One-line errors for inconsistent pieces (the planner builds them consistently)."""
    n_seg, n_str = len(miqp.segments), len(miqp.layouts)
    shapes: Sequence[tuple[str, int, int]] = (
        ("four_legged", len(miqp.four_legged), n_str),
        ("three_legged", len(miqp.three_legged), n_str),
        ("ends", len(miqp.ends), n_str),
        ("progress", len(miqp.progress), n_str),
        ("swing", miqp.swing.shape[0], n_str),
        ("segments", miqp.structure.n_segments, n_seg),
    )
    for name, got, want in shapes:
        if got != want:
            raise ValueError(f"CycleMiqp.{name}: {got} entries, expected {want}")
