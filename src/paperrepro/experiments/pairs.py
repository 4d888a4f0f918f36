"""Seeded start/goal pairs: the same pair for the same (seed, index) on every machine."""

from __future__ import annotations

import numpy as np


def start_goal(
    seed: int,
    index: int,
    min_distance: float,
    max_distance: float,
    half_width: float = 1.0,
    sector: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pair ``index`` of the stream ``seed``: start and goal ``(2,)`` (m).

    Start uniform in the square [-half_width, half_width]^2, heading uniform over the circle,
    distance uniform in [min_distance, max_distance]. Each index has its own generator
    (seeded with ``(seed, index)``), so a pair does not depend on how many others are drawn.
    ``sector = (centre, half)`` (rad) draws the heading uniform in [centre - half, centre +
    half] instead, from the same number (so only the heading moves); None or ``half >= pi``
    is the whole circle, as without it.
    """
    rng = np.random.default_rng([seed, index])
    start = rng.uniform(-half_width, half_width, size=2)
    heading = rng.uniform(-np.pi, np.pi)
    if sector is not None and sector[1] < np.pi:
        centre, half = sector
        heading = centre + heading * half / np.pi
    distance = rng.uniform(min_distance, max_distance)
    return start, start + distance * np.array([np.cos(heading), np.sin(heading)])


def random_pairs(
    n: int, seed: int, min_distance: float, max_distance: float, half_width: float = 1.0
) -> np.ndarray:
    """Pairs ``0 .. n-1`` of the stream ``seed`` as ``(n, 2, 2)``: (start, goal) in m."""
    return np.array(
        [start_goal(seed, i, min_distance, max_distance, half_width) for i in range(n)]
    ).reshape(n, 2, 2)
