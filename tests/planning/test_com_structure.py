"""The COM QP's cached sparse core: variables, cost and constraint rows of one timing.

Each piece is checked against an independent evaluation of the same quintics with
``numpy.polyval`` (coefficients ``[a5, ..., a0]`` are NumPy's polynomial order).
"""

from __future__ import annotations

import numpy as np
import pytest
from com_cases import H_COM, SHIFT, SWING, G

from paperrepro.planning.com_structure import com_qp_structure, default_samples_per_segment

DURATIONS = (SHIFT, SWING, SHIFT)


def value(c: np.ndarray, t, d: int) -> np.ndarray:
    """The d-th time derivative of the quintic ``c`` at local times ``t`` (s)."""
    return np.polyval(np.polyder(c, d) if d else c, t)


@pytest.fixture(scope="module")
def coeffs() -> np.ndarray:
    """Random ``(n, 2, 6)`` coefficients and their decision vector layout (x block, y block)."""
    return np.random.default_rng(3).normal(size=(len(DURATIONS), 2, 6))


def decision_vector(c: np.ndarray) -> np.ndarray:
    return c.transpose(1, 0, 2).ravel()


def test_boundary_and_continuity_rows_evaluate_the_spline(coeffs):
    s = com_qp_structure(DURATIONS, 11, com_height_m=H_COM, gravity=G)
    z = decision_vector(coeffs)
    start = [value(coeffs[0, a], 0.0, d) for a in range(2) for d in range(3)]
    end = [value(coeffs[-1, a], DURATIONS[-1], d) for a in range(2) for d in range(3)]
    np.testing.assert_allclose(s.A_start @ z, start, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(s.A_end @ z, end, rtol=1e-12, atol=1e-12)
    knots = [
        value(coeffs[k, a], DURATIONS[k], d) - value(coeffs[k + 1, a], 0.0, d)
        for k in range(len(DURATIONS) - 1)
        for a in range(2)
        for d in range(3)
    ]
    np.testing.assert_allclose(s.A_continuity @ z, knots, rtol=1e-12, atol=1e-12)
    assert s.n_variables == 36 and s.A_continuity.shape == (12, 36)


def test_cost_is_the_integral_of_the_squared_acceleration(coeffs):
    s = com_qp_structure(DURATIONS, 11, com_height_m=H_COM, gravity=G)
    z = decision_vector(coeffs)
    # Gauss-Legendre with 8 nodes is exact for the degree-6 integrand.
    nodes, weights = np.polynomial.legendre.leggauss(8)
    integral = 0.0
    for k, T in enumerate(DURATIONS):
        t = 0.5 * T * (nodes + 1.0)
        integral += sum(0.5 * T * weights @ value(coeffs[k, a], t, 2) ** 2 for a in range(2))
    assert 0.5 * z @ (s.P @ z) == pytest.approx(integral, rel=1e-12)


def test_zmp_rows_map_coefficients_to_equation_10(coeffs):
    s = com_qp_structure(DURATIONS, 7, com_height_m=H_COM, gravity=G)
    assert s.sample_times.shape == (3, 7) and s.zmp_rows.shape == (3, 7, 6)
    np.testing.assert_allclose(s.sample_times[1], np.linspace(0.0, SWING, 7))
    for k in range(len(DURATIONS)):
        for a in range(2):
            t = s.sample_times[k]
            expected = value(coeffs[k, a], t, 0) - H_COM / G * value(coeffs[k, a], t, 2)
            np.testing.assert_allclose(s.zmp_rows[k] @ coeffs[k, a], expected, rtol=1e-12)


def test_structure_is_cached_per_timing():
    first = com_qp_structure((SHIFT, SWING), 41, com_height_m=H_COM, gravity=G)
    assert com_qp_structure([SHIFT, SWING], 41, com_height_m=H_COM, gravity=G) is first
    assert com_qp_structure(np.array([SHIFT, SWING]), None, com_height_m=H_COM, gravity=G) is first
    assert com_qp_structure((SHIFT, SWING), 21, com_height_m=H_COM, gravity=G) is not first
    assert com_qp_structure((SWING, SHIFT), 41, com_height_m=H_COM, gravity=G) is not first
    assert com_qp_structure((SHIFT, SWING), 41, com_height_m=0.2, gravity=G) is not first
    assert first.P.format == "csc" and first.A_continuity.format == "csc"
    assert first.P.shape == (24, 24) and first.A_continuity.shape == (6, 24)
    assert first.zmp_rows.shape == (2, 41, 6) and not first.zmp_rows.flags.writeable


def test_default_density_samples_the_longest_segment_every_sixtieth_of_a_second():
    assert default_samples_per_segment((SHIFT, SWING)) == 41
    assert default_samples_per_segment((0.05,)) == 11  # the floor
    assert default_samples_per_segment((1.0,)) == 61


def test_bad_timings_are_one_line_errors():
    with pytest.raises(ValueError, match="positive finite values in s"):
        com_qp_structure((SHIFT, 0.0), com_height_m=H_COM)
    with pytest.raises(ValueError, match="samples_per_segment must be an integer >= 2"):
        com_qp_structure((SHIFT,), 1, com_height_m=H_COM)
    with pytest.raises(ValueError, match="com_height_m must be a positive finite height"):
        com_qp_structure((SHIFT,), com_height_m=-0.1)
    with pytest.raises(ValueError, match="non-empty 1-D"):
        com_qp_structure((), com_height_m=H_COM)
