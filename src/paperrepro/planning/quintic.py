"""Quintic polynomial segments for the body COM trajectory (paper Eq. 11).

A segment of one axis is described by six coefficients in the paper's order
``c = [a5, a4, a3, a2, a1, a0]`` so that

    x(t) = a5 t^5 + a4 t^4 + a3 t^3 + a2 t^2 + a1 t + a0,   t in [0, T],

with ``t`` the local time of the segment in s and ``x`` in m.  A piecewise
trajectory is a chain of such segments with durations ``T_k`` (s); segment
``k`` covers the global time interval ``[sum(T_0..T_{k-1}), sum(T_0..T_k)]``.

Functions here are pure and vectorised: they take arrays and return arrays.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "DEGREE",
    "N_COEFFS",
    "basis",
    "cost_matrix",
    "evaluate",
    "knot_times",
    "segment_index",
]

#: Polynomial degree of a segment.
DEGREE = 5
#: Number of coefficients of one segment and one axis.
N_COEFFS = DEGREE + 1
#: Power of ``t`` multiplying each coefficient, in the paper's order.
_POWERS = np.arange(DEGREE, -1, -1)


def _check_duration(T: float, name: str = "T") -> float:
    try:
        value = float(T)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a positive finite duration in s, got {T!r}") from exc
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a positive finite duration in s, got {T!r}")
    return value


def _check_derivative(derivative: int) -> int:
    if isinstance(derivative, bool) or not isinstance(derivative, (int, np.integer)):
        raise ValueError(f"derivative must be an integer in [0, {DEGREE}], got {derivative!r}")
    if not 0 <= int(derivative) <= DEGREE:
        raise ValueError(
            f"derivative must be an integer in [0, {DEGREE}] "
            f"(0 position, 1 velocity, 2 acceleration, 3 jerk, ...), got {derivative}"
        )
    return int(derivative)


def cost_matrix(T: float) -> np.ndarray:
    """Closed-form cost matrix of one segment (paper Eq. 11).

    Parameters
    ----------
    T:
        Segment duration in s (positive, finite).

    Returns
    -------
    Q:
        Symmetric positive semidefinite ``(6, 6)`` array such that
        ``c @ Q @ c == integral_0^T xdd(t)^2 dt`` (units m^2/s^3 for ``c`` in
        the coefficient units of a trajectory in m) for coefficients ``c`` in
        the order ``[a5, a4, a3, a2, a1, a0]``.  The last two rows/columns
        (``a1``, ``a0``) are zero because they do not affect acceleration.
    """
    T = _check_duration(T)
    Q = np.zeros((N_COEFFS, N_COEFFS))
    Q[:4, :4] = [
        [400.0 / 7.0 * T**7, 40.0 * T**6, 24.0 * T**5, 10.0 * T**4],
        [40.0 * T**6, 144.0 / 5.0 * T**5, 18.0 * T**4, 8.0 * T**3],
        [24.0 * T**5, 18.0 * T**4, 12.0 * T**3, 6.0 * T**2],
        [10.0 * T**4, 8.0 * T**3, 6.0 * T**2, 4.0 * T],
    ]
    return Q


def basis(t: np.ndarray | float, derivative: int = 0) -> np.ndarray:
    """Rows mapping segment coefficients to a derivative at local times.

    Parameters
    ----------
    t:
        Local times in s, scalar or 1-D array (any real values; the polynomial
        is simply evaluated there).
    derivative:
        Order of the time derivative: 0 position (m), 1 velocity (m/s),
        2 acceleration (m/s^2), 3 jerk (m/s^3), up to 5.

    Returns
    -------
    B:
        ``(len(t), 6)`` array with ``B @ c`` the requested derivative at each
        time for coefficients ``c = [a5, a4, a3, a2, a1, a0]``.
    """
    d = _check_derivative(derivative)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ValueError(f"t must be a scalar or a 1-D array of times in s, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must contain finite times in s, got NaN or inf")
    # Falling factorial p (p-1) ... (p-d+1); zero when p < d.
    factor = np.ones(N_COEFFS)
    for i in range(d):
        factor = factor * (_POWERS - i)
    exponent = np.clip(_POWERS - d, 0, None)
    # 0.0 ** 0 == 1.0 in NumPy, so the constant term is exact at t = 0.
    return factor[None, :] * t[:, None] ** exponent[None, :]


def knot_times(durations: np.ndarray) -> np.ndarray:
    """Global knot times ``[0, T_0, T_0 + T_1, ..., sum(T)]`` in s.

    Parameters
    ----------
    durations:
        ``(n_seg,)`` positive segment durations in s.

    Returns
    -------
    knots:
        ``(n_seg + 1,)`` array of global knot times in s.
    """
    durations = _check_durations(durations)
    return np.concatenate(([0.0], np.cumsum(durations)))


def _check_durations(durations: np.ndarray) -> np.ndarray:
    durations = np.asarray(durations, dtype=float)
    if durations.ndim != 1 or durations.size == 0:
        raise ValueError(
            "durations must be a non-empty 1-D array of segment durations in s, "
            f"got shape {durations.shape}"
        )
    if not np.all(np.isfinite(durations)) or np.any(durations <= 0.0):
        raise ValueError(
            f"durations must be positive finite segment durations in s, got {durations}"
        )
    return durations


def segment_index(
    durations: np.ndarray, t_global: np.ndarray | float, atol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
    """Locate global times in a chain of segments.

    Parameters
    ----------
    durations:
        ``(n_seg,)`` positive segment durations in s.
    t_global:
        Global times in s, scalar or 1-D array, inside ``[0, sum(durations)]``
        (up to ``atol`` s outside is clipped onto the ends).
    atol:
        Tolerance in s for times slightly outside the trajectory.

    Returns
    -------
    index, t_local:
        ``(len(t),)`` integer segment index and local time in s.  A time
        exactly on an interior knot belongs to the later segment (local time
        0); the final time belongs to the last segment (local time ``T``).
    """
    durations = _check_durations(durations)
    knots = np.concatenate(([0.0], np.cumsum(durations)))
    t = np.atleast_1d(np.asarray(t_global, dtype=float))
    if t.ndim != 1:
        raise ValueError(
            f"t_global must be a scalar or 1-D array of times in s, got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)):
        raise ValueError("t_global must contain finite times in s, got NaN or inf")
    total = knots[-1]
    if np.any(t < -atol) or np.any(t > total + atol):
        raise ValueError(
            f"t_global must lie in [0, {total:.6g}] s (the trajectory duration), "
            f"got values in [{t.min():.6g}, {t.max():.6g}] s"
        )
    t = np.clip(t, 0.0, total)
    index = np.searchsorted(knots[1:-1], t, side="right")
    t_local = np.clip(t - knots[index], 0.0, durations[index])
    return index, t_local


def evaluate(
    coeffs: np.ndarray,
    durations: np.ndarray,
    t_global: np.ndarray | float,
    derivative: int = 0,
) -> np.ndarray:
    """Sample a piecewise quintic trajectory at global times.

    Parameters
    ----------
    coeffs:
        ``(n_seg, 6)`` coefficients ``[a5, ..., a0]`` per segment, or
        ``(n_seg, ..., 6)`` for several axes at once (e.g. ``(n_seg, 2, 6)``
        for x and y).
    durations:
        ``(n_seg,)`` positive segment durations in s.
    t_global:
        Global times in s in ``[0, sum(durations)]``, scalar or 1-D array.
    derivative:
        0 position (m), 1 velocity (m/s), 2 acceleration (m/s^2), 3 jerk ...

    Returns
    -------
    values:
        ``(len(t),)`` for ``(n_seg, 6)`` coefficients, otherwise
        ``(len(t), ...)`` with the extra axes of ``coeffs``.
    """
    coeffs = np.asarray(coeffs, dtype=float)
    durations = _check_durations(durations)
    if coeffs.ndim < 2 or coeffs.shape[0] != durations.size or coeffs.shape[-1] != N_COEFFS:
        raise ValueError(
            f"coeffs must have shape (n_seg={durations.size}, ..., {N_COEFFS}), got {coeffs.shape}"
        )
    index, t_local = segment_index(durations, t_global)
    rows = basis(t_local, derivative)  # (n_t, 6)
    selected = coeffs[index]  # (n_t, ..., 6)
    return np.einsum("nj,n...j->n...", rows, selected)
