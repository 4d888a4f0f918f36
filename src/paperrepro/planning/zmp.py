"""Zero-moment point (Eq. 10) and support polygons as half-planes (Table 3).

A support polygon is the convex hull of the stance feet's ground points. Its edges are kept
as half-planes ``p x + q y + r <= 0`` (inside), normalised so that ``(p, q)`` is the unit
outward normal: ``-(p x + q y + r)`` is then the distance of (x, y) to the edge's line,
positive inside. This is the inequality form of the paper's Table 3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Feet closer than this to a common line (m of triangle height) leave no support area.
_DEGENERATE = 1e-6


class DegeneratePolygonError(ValueError):
    """Stance feet that span no area (collinear or coincident)."""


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
    scale = (position[..., 2] / vertical)[..., None]
    return position[..., :2] - scale * acceleration[..., :2]


@dataclass(frozen=True, eq=False)
class Polygon:
    """A convex support polygon: vertices ``(m, 2)`` counter-clockwise, half-planes ``(m, 3)``.

    Edge k runs from vertex k to vertex k + 1 and is the half-plane row k.
    """

    vertices: np.ndarray
    halfplanes: np.ndarray

    @property
    def area(self) -> float:
        x, y = self.vertices[:, 0], self.vertices[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of a few points (Andrew's monotone chain)."""
    pts = points[np.lexsort((points[:, 1], points[:, 0]))]
    lower: list[np.ndarray] = []
    upper: list[np.ndarray] = []
    for chain, seq in ((lower, pts), (upper, pts[::-1])):
        for pt in seq:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], pt) <= 0:
                chain.pop()
            chain.append(pt)
    return np.array(lower[:-1] + upper[:-1])


def halfplanes_of(vertices: np.ndarray) -> np.ndarray:
    """Normalised half-planes ``(m, 3)`` of a counter-clockwise convex polygon ``(m, 2)``."""
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    edge = b - a
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1)  # outward for counter-clockwise
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    r = -np.einsum("ij,ij->i", normal, a)
    return np.column_stack([normal, r])


def support_polygon(feet_xy: np.ndarray) -> Polygon:
    """The support polygon of 3 or 4 stance feet ``(n, 2)`` (m).

    Four feet with one inside the triangle of the others give that triangle.
    Raises :class:`DegeneratePolygonError` when the feet span no area.
    """
    feet_xy = np.asarray(feet_xy, dtype=float)
    if feet_xy.ndim != 2 or feet_xy.shape[1] != 2 or feet_xy.shape[0] not in (3, 4):
        raise ValueError(f"feet_xy has shape {feet_xy.shape}: expected (3, 2) or (4, 2)")
    # Feet closer than the degeneracy threshold are one support point.
    distinct = [feet_xy[0]]
    for foot in feet_xy[1:]:
        if min(np.linalg.norm(foot - d) for d in distinct) > _DEGENERATE:
            distinct.append(foot)
    hull = _hull(np.array(distinct)) if len(distinct) >= 3 else np.zeros((0, 2))
    if len(hull) < 3:
        raise DegeneratePolygonError(f"stance feet {feet_xy.round(4).tolist()} are collinear")
    halfplanes = halfplanes_of(hull)
    # Smallest distance of a vertex to the line of an edge it is not on: the polygon's thickness.
    dist = -(hull @ halfplanes[:, :2].T + halfplanes[:, 2])
    thickness = float(dist.max(axis=0).min())
    if thickness < _DEGENERATE:
        raise DegeneratePolygonError(
            f"stance feet {feet_xy.round(4).tolist()} span a polygon only {thickness:.2e} m "
            f"thick: expected at least {_DEGENERATE:g} m"
        )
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
