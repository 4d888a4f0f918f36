"""Tests for the quintic segment helpers (paper Eq. 11)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from paperrepro.planning.quintic import basis, cost_matrix, evaluate, knot_times, segment_index

# Coefficients of the size a 0.3 m crawl step produces over 1/3-2/3 s.
coefficient = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
coefficients = st.lists(coefficient, min_size=6, max_size=6).map(np.array)
local_time = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)


@pytest.mark.parametrize("T", [0.05, 1.0 / 3.0, 2.0 / 3.0, 1.0, 2.5])
def test_cost_matrix_matches_numerical_integral_of_squared_acceleration(T):
    rng = np.random.default_rng(7)
    Q = cost_matrix(T)
    for _ in range(5):
        c = rng.normal(scale=5.0, size=6)

        def acc_squared(t, c=c):
            return float((basis(t, 2) @ c)[0] ** 2)

        integral, abserr = quad(acc_squared, 0.0, T, epsabs=0.0, epsrel=1e-13, limit=200)
        assert abserr < 1e-10 * max(integral, 1.0)
        np.testing.assert_allclose(c @ Q @ c, integral, rtol=1e-10)


def test_cost_matrix_is_symmetric_and_ignores_linear_and_constant_terms():
    Q = cost_matrix(2.0 / 3.0)
    np.testing.assert_array_equal(Q, Q.T)
    np.testing.assert_array_equal(Q[4:], 0.0)
    assert np.all(np.linalg.eigvalsh(Q[:4, :4]) > 0.0)


@pytest.mark.parametrize("T", [0.0, -1.0, np.nan, np.inf, "abc"])
def test_cost_matrix_rejects_invalid_durations(T):
    with pytest.raises(ValueError, match="positive finite duration"):
        cost_matrix(T)


@settings(max_examples=60, deadline=None)
@given(c=coefficients, t=local_time, derivative=st.integers(min_value=0, max_value=5))
def test_basis_matches_numpy_polyder(c, t, derivative):
    # numpy's polyval uses the same highest-power-first order as the paper.
    expected = np.polyval(np.polyder(c, derivative), t) if derivative else np.polyval(c, t)
    value = basis(t, derivative) @ c
    assert value.shape == (1,)
    np.testing.assert_allclose(value[0], expected, rtol=1e-12, atol=1e-9)


def test_basis_is_vectorised_and_exact_at_zero():
    t = np.array([0.0, 0.1, 0.5])
    B = basis(t, 0)
    assert B.shape == (3, 6)
    np.testing.assert_array_equal(B[0], [0, 0, 0, 0, 0, 1])
    np.testing.assert_array_equal(basis(0.0, 1)[0], [0, 0, 0, 0, 1, 0])
    np.testing.assert_array_equal(basis(0.0, 2)[0], [0, 0, 0, 2, 0, 0])
    np.testing.assert_array_equal(basis(0.0, 3)[0], [0, 0, 6, 0, 0, 0])


@pytest.mark.parametrize("derivative", [-1, 6, 1.5, True])
def test_basis_rejects_invalid_derivative(derivative):
    with pytest.raises(ValueError, match="derivative must be an integer"):
        basis(0.1, derivative)


def test_evaluate_matches_per_segment_polynomials():
    rng = np.random.default_rng(3)
    durations = np.array([1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0])
    coeffs = rng.normal(size=(3, 6))
    knots = knot_times(durations)
    t = np.linspace(0.0, knots[-1], 101)
    for derivative in range(4):
        values = evaluate(coeffs, durations, t, derivative)
        expected = []
        for ti in t:
            k = min(np.searchsorted(knots, ti, side="right") - 1, len(durations) - 1)
            poly = np.polyder(coeffs[k], derivative) if derivative else coeffs[k]
            expected.append(np.polyval(poly, ti - knots[k]))
        np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-12)


def test_evaluate_handles_several_axes_and_the_end_point():
    durations = np.array([0.5, 0.5])
    coeffs = np.zeros((2, 2, 6))
    coeffs[:, 0, 5] = [1.0, 2.0]  # x constant per segment
    coeffs[:, 1, 4] = [1.0, -1.0]  # y velocity per segment
    values = evaluate(coeffs, durations, np.array([0.0, 0.5, 1.0]))
    assert values.shape == (3, 2)
    # A knot belongs to the later segment; the final time to the last one.
    np.testing.assert_allclose(values[:, 0], [1.0, 2.0, 2.0])
    np.testing.assert_allclose(values[:, 1], [0.0, 0.0, -0.5])


def test_segment_index_and_errors():
    index, local = segment_index([0.25, 0.5], [0.0, 0.25, 0.7, 0.75])
    np.testing.assert_array_equal(index, [0, 1, 1, 1])
    np.testing.assert_allclose(local, [0.0, 0.0, 0.45, 0.5])
    with pytest.raises(ValueError, match=r"must lie in \[0, 0.75\] s"):
        segment_index([0.25, 0.5], [0.8])
    with pytest.raises(ValueError, match="coeffs must have shape"):
        evaluate(np.zeros((3, 6)), [0.25, 0.5], [0.1])
    with pytest.raises(ValueError, match="positive finite segment durations"):
        evaluate(np.zeros((2, 6)), [0.25, -0.5], [0.1])
