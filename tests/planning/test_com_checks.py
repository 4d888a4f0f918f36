"""Post-hoc checks of a solved COM trajectory: the ZMP between the solve's samples, Eq. 10
along the spline, and the knot mismatches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from com_cases import H_COM, MARGIN, REST, G, crawl, solve

from paperrepro.planning.com_checks import continuity_residuals, max_zmp_violation, zmp_positions
from paperrepro.planning.com_structure import com_qp_structure, default_samples_per_segment
from paperrepro.planning.quintic import evaluate


def test_zmp_holds_at_ten_times_the_solve_density(crawl_solution):
    _, polygons, solution = crawl_solution
    assert solution.samples_per_segment == default_samples_per_segment(solution.durations) == 41
    # The margin is active somewhere, otherwise this check would be empty.
    assert solution.zmp_min_margin == pytest.approx(MARGIN, abs=1e-8)
    # Stated tolerance: 1e-6 m between samples.
    dense = max_zmp_violation(solution, polygons, MARGIN, 10 * solution.samples_per_segment)
    assert dense <= 1e-6
    assert max_zmp_violation(solution, polygons, MARGIN, solution.samples_per_segment) <= 1e-8


def test_sparse_sampling_is_caught_by_the_dense_recheck():
    # Five samples per segment leave visible gaps: the 10x re-check must see them.
    polygons, durations, labels = crawl(4)
    structure = com_qp_structure(durations, 5, com_height_m=H_COM, gravity=G)
    solution = solve(structure, polygons, REST, None, MARGIN, labels)
    assert max_zmp_violation(solution, polygons, MARGIN, 5) <= 1e-8
    assert max_zmp_violation(solution, polygons, MARGIN, 50) > 1e-5


def test_zmp_positions_follow_equation_10(crawl_solution):
    _, _, solution = crawl_solution
    t_local, zmp = zmp_positions(solution, 7)
    k = 3
    t = sum(solution.durations[:k]) + t_local[k, 1:-1]
    position = evaluate(solution.coeffs, solution.durations, t, 0)
    acceleration = evaluate(solution.coeffs, solution.durations, t, 2)
    np.testing.assert_allclose(zmp[k, 1:-1], position - H_COM / G * acceleration, atol=1e-12)


def test_continuity_residuals_measure_a_kink(crawl_solution):
    structure, _, solution = crawl_solution
    assert continuity_residuals(solution).max() <= 1e-8
    coeffs = np.array(solution.coeffs)
    coeffs[3, 1, 4] += 0.01  # the y velocity coefficient a1 of segment 3, m/s
    residuals = continuity_residuals(dataclasses.replace(solution, coeffs=coeffs))
    expected = np.zeros((7, 2, 3))
    expected[2, 1, 1] = 0.01  # the knot before segment 3: y velocity
    expected[3, 1, :2] = 0.01 * structure.durations[3], 0.01  # the knot after: y pos and vel
    np.testing.assert_allclose(residuals, expected, atol=1e-8)
