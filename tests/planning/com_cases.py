"""Shared cases of the COM QP tests: the crawl gait's numbers, polygons and states.

Four-leg shifts of 1/3 s, three-leg swings of 2/3 s, COM height h = 0.15 m,
g = 9.81 m/s^2, feet on a 0.3 m square (so support triangles have sides of 0.3 m
and 0.42 m), ZMP margin 0.03 m.
"""

from __future__ import annotations

import numpy as np

from paperrepro.planning.com_qp import ComQp, ComSolution
from paperrepro.planning.com_solve import solve_com
from paperrepro.planning.com_structure import ComQpStructure
from paperrepro.planning.quintic import basis
from paperrepro.planning.zmp import support_polygon

H_COM = 0.15  # m
G = 9.81  # m/s^2
MARGIN = 0.03  # m
SHIFT = 1.0 / 3.0  # s, four-leg COM shift
SWING = 2.0 / 3.0  # s, three-leg swing
HALF = 0.15  # m, half side of the foot square
STRIDE = 0.1  # m, foot advance per swing
REST = np.zeros((2, 3))
#: End state of the eight-segment crawl case: at rest at (0.08, -0.04) m.
CRAWL_END = np.array([[0.08, 0.0, 0.0], [-0.04, 0.0, 0.0]])
SWING_ORDER = ("HR", "FR", "HL", "FL")


def halfplanes(vertices) -> np.ndarray:
    """Rows (p, q, r), sqrt(p^2+q^2) = 1, of the convex polygon with these vertices (m)."""
    return support_polygon(np.asarray(vertices, dtype=float)).halfplanes


def crawl(n_iterations: int):
    """Alternating shift/swing support polygons of a straight crawl."""
    feet = {
        "FL": np.array([HALF, HALF]),
        "FR": np.array([HALF, -HALF]),
        "HL": np.array([-HALF, HALF]),
        "HR": np.array([-HALF, -HALF]),
    }
    polygons, durations, labels = [], [], []
    for i in range(n_iterations):
        leg = SWING_ORDER[i % 4]
        polygons.append(halfplanes(list(feet.values())))
        durations.append(SHIFT)
        labels.append(f"iteration {i} shift")
        polygons.append(halfplanes([p for name, p in feet.items() if name != leg]))
        durations.append(SWING)
        labels.append(f"iteration {i} swing")
        feet[leg] = feet[leg] + np.array([STRIDE, 0.0])
    return polygons, tuple(durations), labels


def huge_square() -> np.ndarray:
    return halfplanes([(-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0)])


def state(x, y, vx=0.0, vy=0.0, ax=0.0, ay=0.0) -> np.ndarray:
    return np.array([[x, vx, ax], [y, vy, ay]], dtype=float)


def boundary_rows(T: float) -> np.ndarray:
    return np.vstack([basis(t, d) for t in (0.0, T) for d in range(3)])


def solve(
    structure: ComQpStructure, polygons, start, end, margin=MARGIN, labels=None
) -> ComSolution:
    """``solve_com`` of the problem object built from these pieces."""
    return solve_com(ComQp(structure, polygons, start, end, margin, labels))
