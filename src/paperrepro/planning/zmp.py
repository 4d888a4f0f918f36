"""Zero-moment point (Eq. 10) and support polygons as half-planes (Table 3).

A support polygon is the convex hull of the stance feet's ground points. Its edges are kept
as half-planes ``p x + q y + r <= 0`` (inside), normalised so that ``(p, q)`` is the unit
outward normal: ``-(p x + q y + r)`` is then the distance of (x, y) to the edge's line,
positive inside. This is the inequality form of the paper's Table 3.

:func:`zmp_at_height` is Eq. 10 at a constant COM height (zdd = 0), the form the planner
uses everywhere: in the COM QP's constraint rows, its diagnosis and post-hoc checks, and the
planned trajectories.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Feet closer than this to a common line (m of triangle height) leave no support area.
_DEGENERATE = 1e-6


class DegeneratePolygonError(ValueError):
    """Stance feet that span no area (collinear or coincident)."""


def zmp_at_height(
    position: np.ndarray, acceleration: np.ndarray, height_m: float, gravity: float
) -> np.ndarray:
    """ZMP of Eq. 10 at constant COM height (zdd = 0): ``position - (h / g) acceleration``.

    ``position`` (m) and ``acceleration`` (m/s^2) broadcast together, e.g. ``(..., 2)``
    horizontal COM states, or the rows of a polynomial basis (then the result maps
    coefficients to the ZMP coordinate); ``height_m`` is h (m) and ``gravity`` g (m/s^2),
    scalars or arrays broadcasting with them. Returns the ZMP (m) in the broadcast shape.
    """
    return position - (height_m / gravity) * acceleration


def zmp(position: np.ndarray, acceleration: np.ndarray, gravity: float = 9.81) -> np.ndarray:
    """ZMP (x, y) of a point mass, Eq. 10: ``x - z xdd / (zdd + g)``; shapes ``(..., 3)``.

    ``position`` is the COM (m) above a flat ground at z = 0, ``acceleration`` its
    acceleration (m/s^2); returns ``(..., 2)`` (m).
    """
    position = np.asarray(position, dtype=float)
    acceleration = np.asarray(acceleration, dtype=float)
    if position.shape[-1:] != (3,) or acceleration.shape[-1:] != (3,):
        raise ValueError(
            f"position {position.shape} and acceleration {acceleration.shape}: expected (..., 3)"
        )
    vertical = acceleration[..., 2] + gravity
    if np.any(vertical <= 0):
        raise ValueError(
            f"vertical acceleration + g = {float(np.min(vertical)):.4g} m/s^2: expected > 0 "
            "(the body would leave the ground)"
        )
    # The COM height over the vertical acceleration plus g plays the constant-height ratio.
    return zmp_at_height(
        position[..., :2], acceleration[..., :2], position[..., 2, None], vertical[..., None]
    )


@dataclass(frozen=True, eq=False)
class Polygon:
    """A convex support polygon: vertices ``(m, 2)`` counter-clockwise, half-planes ``(m, 3)``.

    Edge k runs from vertex k to vertex k + 1 and is the half-plane row k.
    """

    vertices: np.ndarray
    halfplanes: np.ndarray

    def contains(self, point: np.ndarray) -> bool:
        """Whether the point (x, y) (m) lies inside or on the polygon."""
        h = self.halfplanes
        return bool(np.all(h[:, 0] * point[0] + h[:, 1] * point[1] + h[:, 2] <= 0.0))

    @property
    def area(self) -> float:
        x, y = self.vertices[:, 0], self.vertices[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull of a few distinct points.

    Sorted by angle about their mean, then vertices that do not turn left (inside the
    others' hull, or on a line between neighbours) are dropped until all do. Plain floats:
    for three or four feet this is several times faster than NumPy on tiny arrays.
    """
    cx = sum(p[0] for p in points) / len(points)
    cy = sum(p[1] for p in points) / len(points)
    hull = sorted(points, key=lambda p: math.atan2(p[1] - cy, p[0] - cx))
    while len(hull) >= 3:
        m = len(hull)
        turns = []
        for i in range(m):
            (ax, ay), (bx, by), (qx, qy) = hull[i - 1], hull[i], hull[(i + 1) % m]
            turns.append((bx - ax) * (qy - by) - (by - ay) * (qx - bx))
        worst = min(range(m), key=turns.__getitem__)
        if turns[worst] > 0:
            break
        del hull[worst]
    return hull


def support_polygon(feet_xy: np.ndarray) -> Polygon:
    """The support polygon of 3 or 4 stance feet ``(n, 2)`` (m).

    Four feet with one inside the triangle of the others give that triangle.
    Raises :class:`DegeneratePolygonError` when the feet span no area.
    """
    feet_xy = np.asarray(feet_xy, dtype=float)
    if feet_xy.ndim != 2 or feet_xy.shape[1] != 2 or feet_xy.shape[0] not in (3, 4):
        raise ValueError(f"feet_xy has shape {feet_xy.shape}: expected (3, 2) or (4, 2)")
    # Feet closer than the degeneracy threshold are one support point.
    distinct: list[tuple[float, float]] = []
    for x, y in feet_xy.tolist():
        if all(math.hypot(x - u, y - v) > _DEGENERATE for u, v in distinct):
            distinct.append((x, y))
    hull = _hull(distinct) if len(distinct) >= 3 else []
    if len(hull) < 3:
        raise DegeneratePolygonError(f"stance feet {feet_xy.round(4).tolist()} are collinear")
    rows = []
    for i, (ax, ay) in enumerate(hull):
        bx, by = hull[(i + 1) % len(hull)]
        length = math.hypot(bx - ax, by - ay)
        p, q = (by - ay) / length, (ax - bx) / length  # outward for counter-clockwise
        rows.append((p, q, -(p * ax + q * ay)))
    # Largest distance of a vertex inside each edge's line; the smallest is the thickness.
    thickness = min(max(-(p * x + q * y + r) for x, y in hull) for p, q, r in rows)
    if thickness < _DEGENERATE:
        raise DegeneratePolygonError(
            f"stance feet {feet_xy.round(4).tolist()} span a polygon only {thickness:.2e} m "
            f"thick: expected at least {_DEGENERATE:g} m"
        )
    hull, halfplanes = np.array(hull), np.array(rows)
    return Polygon(hull, halfplanes)


def signed_margin(points: np.ndarray, polygon: Polygon) -> np.ndarray:
    """Signed distance (m) of points ``(..., 2)`` to the polygon's boundary: + inside, - out.

    Inside, the distance to the nearest edge line (for a convex polygon, the distance to the
    boundary); outside, minus the Euclidean distance to the polygon.
    """
    points = np.asarray(points, dtype=float)
    if points.shape[-1:] != (2,):
        raise ValueError(f"points has shape {points.shape}: expected (..., 2)")
    h = polygon.halfplanes
    line = -(points @ h[:, :2].T + h[:, 2])  # (..., m) distance to each edge line, + inside
    inside = line.min(axis=-1)
    a = polygon.vertices
    edge = np.roll(a, -1, axis=0) - a
    rel = points[..., None, :] - a  # (..., m, 2)
    t = np.clip(np.einsum("...mi,mi->...m", rel, edge) / np.einsum("mi,mi->m", edge, edge), 0, 1)
    nearest = np.linalg.norm(rel - t[..., None] * edge, axis=-1).min(axis=-1)
    return np.where(inside >= 0, inside, -nearest)
