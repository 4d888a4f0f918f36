"""Tests for the minimum-acceleration COM QP with ZMP constraints (real PIQP).

Numbers are those of the crawl gait: four-leg shifts of 1/3 s, three-leg swings
of 2/3 s, COM height h = 0.15 m, g = 9.81 m/s^2, feet on a 0.3 m square (so
support triangles have sides of 0.3 m and 0.42 m), ZMP margin 0.03 m.
"""

from __future__ import annotations

import numpy as np
import piqp
import pytest
from scipy.optimize import minimize

from paperrepro.planning.com_qp import (
    FAMILY_CONTINUITY,
    FAMILY_START,
    FAMILY_TERMINAL,
    FAMILY_ZMP,
    PIQP_SETTINGS,
    ComQpInfeasible,
    com_qp_structure,
    continuity_residuals,
    default_samples_per_segment,
    max_zmp_violation,
    solve_com,
    zmp_positions,
)
from paperrepro.planning.quintic import basis, cost_matrix, evaluate
from paperrepro.planning.zmp import support_polygon

H_COM = 0.15  # m
G = 9.81  # m/s^2
MARGIN = 0.03  # m
SHIFT = 1.0 / 3.0  # s, four-leg COM shift
SWING = 2.0 / 3.0  # s, three-leg swing
HALF = 0.15  # m, half side of the foot square
STRIDE = 0.1  # m, foot advance per swing
REST = np.zeros((2, 3))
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


# --------------------------------------------------------------------------
# Known solutions
# --------------------------------------------------------------------------


def test_fully_constrained_segment_equals_boundary_interpolant():
    # Six boundary values fix the six coefficients: the QP must return the
    # unique quintic through them, whatever the cost.
    start = state(0.0, 0.0, 0.1, -0.05, 0.2, 0.0)
    end = state(0.08, 0.03, 0.05, 0.0, 0.0, -0.1)
    structure = com_qp_structure((SWING,), None, com_height_m=H_COM, gravity=G)
    solution = solve_com(structure, [huge_square()], start, end, MARGIN)
    M = boundary_rows(SWING)
    for axis in range(2):
        expected = np.linalg.solve(M, np.concatenate((start[axis], end[axis])))
        np.testing.assert_allclose(solution.coeffs[0, axis], expected, rtol=1e-7, atol=1e-8)
    assert solution.status == "PIQP_SOLVED"
    c = solution.coeffs[0]
    Q = cost_matrix(SWING)
    np.testing.assert_allclose(solution.cost, c[0] @ Q @ c[0] + c[1] @ Q @ c[1], rtol=1e-10)


def dense_kkt(durations, start, end_position):
    """Minimum-acceleration chain with start state, C2 knots and end position, no ZMP."""
    n = len(durations)
    nv = 6 * n
    P = np.zeros((nv, nv))
    for k, T in enumerate(durations):
        P[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = 2.0 * cost_matrix(T)
    rows, rhs = [], []
    for d in range(3):
        row = np.zeros(nv)
        row[:6] = basis(0.0, d)[0]
        rows.append(row)
        rhs.append(start[d])
    for k in range(n - 1):
        for d in range(3):
            row = np.zeros(nv)
            row[6 * k : 6 * k + 6] = basis(durations[k], d)[0]
            row[6 * k + 6 : 6 * k + 12] = -basis(0.0, d)[0]
            rows.append(row)
            rhs.append(0.0)
    row = np.zeros(nv)
    row[-6:] = basis(durations[-1], 0)[0]
    rows.append(row)
    rhs.append(end_position)
    A = np.array(rows)
    kkt = np.block([[P, A.T], [A, np.zeros((len(rows), len(rows)))]])
    sol = np.linalg.solve(kkt, np.concatenate((np.zeros(nv), rhs)))
    return sol[:nv].reshape(n, 6)


def test_unconstrained_chain_matches_dense_kkt_solution():
    # Free terminal velocity/acceleration (NaN): the cost decides the answer.
    durations = (SHIFT, SWING, SHIFT)
    start = state(0.0, 0.01, 0.05, 0.0)
    end = np.full((2, 3), np.nan)
    end[:, 0] = [0.12, -0.04]
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    solution = solve_com(structure, [huge_square()] * 3, start, end, MARGIN)
    for axis in range(2):
        expected = dense_kkt(durations, start[axis], end[axis, 0])
        np.testing.assert_allclose(solution.coeffs[:, axis], expected, rtol=1e-6, atol=1e-7)
    # The ZMP stays far inside the 100 m square, so no inequality is active.
    assert solution.zmp_min_margin > 40.0


def test_active_zmp_constraint_matches_independent_slsqp_solve():
    polygons, durations, labels = crawl(1)
    start = REST
    end = np.full((2, 3), np.nan)
    end[:, 0] = [0.06, -0.06]
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    solution = solve_com(structure, polygons, start, end, MARGIN, labels)

    # The origin lies on the first swing triangle's diagonal edge, so the
    # margin is active: the cost is far above the unconstrained one.
    unconstrained = solve_com(structure, [huge_square()] * 2, start, end, MARGIN)
    assert solution.cost > 5.0 * unconstrained.cost
    assert solution.zmp_min_margin == pytest.approx(MARGIN, abs=1e-8)

    # Independent formulation: SLSQP on the same sampled problem, written out
    # with the quintic basis alone.
    n = len(durations)
    ratio = H_COM / G
    Qs = [cost_matrix(T) for T in durations]
    zmp_rows = [basis(t, 0) - ratio * basis(t, 2) for t in structure.sample_times]
    b0 = np.vstack([basis(0.0, d) for d in range(3)])

    def unpack(z):
        return z.reshape(n, 2, 6)

    def cost(z):
        c = unpack(z)
        return sum(c[k, a] @ Qs[k] @ c[k, a] for k in range(n) for a in range(2))

    def cost_grad(z):
        c = unpack(z)
        return np.stack([[2.0 * Qs[k] @ c[k, a] for a in range(2)] for k in range(n)]).ravel()

    def equalities(z):
        c = unpack(z)
        out = []
        for a in range(2):
            out.append(b0 @ c[0, a] - start[a])
            for k in range(n - 1):
                bT = np.vstack([basis(durations[k], d) for d in range(3)])
                out.append(bT @ c[k, a] - b0 @ c[k + 1, a])
            out.append(basis(durations[-1], 0) @ c[-1, a] - end[a, 0])
        return np.concatenate(out)

    def inequalities(z):  # >= 0 when inside by the margin
        c = unpack(z)
        out = []
        for k in range(n):
            zx, zy = zmp_rows[k] @ c[k, 0], zmp_rows[k] @ c[k, 1]
            H = polygons[k]
            out.append(-(H[:, :1] * zx + H[:, 1:2] * zy + H[:, 2:]).ravel() - MARGIN)
        return np.concatenate(out)

    # Both constraint maps are linear, so their Jacobians are exact columns.
    eye = np.eye(12 * n)
    eq_jac = np.column_stack([equalities(e) - equalities(0 * e) for e in eye])
    ineq_jac = np.column_stack([inequalities(e) - inequalities(0 * e) for e in eye])
    reference = minimize(
        cost,
        np.zeros(12 * n),
        jac=cost_grad,
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": equalities, "jac": lambda z: eq_jac},
            {"type": "ineq", "fun": inequalities, "jac": lambda z: ineq_jac},
        ],
        options={"ftol": 1e-15, "maxiter": 1000},
    )
    assert reference.success, reference.message
    assert np.max(np.abs(equalities(reference.x))) < 1e-10
    assert np.min(inequalities(reference.x)) > -1e-10
    # Stated tolerances: cost to 1e-8 relative, positions to 1e-6 m.
    assert solution.cost == pytest.approx(reference.fun, rel=1e-8)
    t = np.linspace(0.0, sum(durations), 301)
    ours = evaluate(solution.coeffs, durations, t)
    theirs = evaluate(unpack(reference.x), durations, t)
    np.testing.assert_allclose(ours, theirs, atol=1e-6)


# --------------------------------------------------------------------------
# Multi-segment properties
# --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def crawl_solution():
    polygons, durations, labels = crawl(4)
    end = state(0.08, -0.04)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    return structure, polygons, solve_com(structure, polygons, REST, end, MARGIN, labels)


def test_eight_segment_solve_is_c2_continuous_at_every_knot(crawl_solution):
    structure, _, solution = crawl_solution
    assert solution.coeffs.shape == (8, 2, 6)
    # Independent of continuity_residuals(): evaluate both sides of each knot.
    for k in range(7):
        for d in range(3):
            left = basis(structure.durations[k], d)[0] @ solution.coeffs[k].T
            right = basis(0.0, d)[0] @ solution.coeffs[k + 1].T
            assert np.max(np.abs(left - right)) <= 1e-8, (k, d, left - right)
    residuals = continuity_residuals(solution)
    assert residuals.shape == (7, 2, 3)
    assert residuals.max() <= 1e-8
    assert solution.continuity_residual <= 1e-8


def test_eight_segment_solve_meets_start_and_end_states(crawl_solution):
    structure, _, solution = crawl_solution
    total = sum(structure.durations)
    for d in range(3):
        np.testing.assert_allclose(
            evaluate(solution.coeffs, solution.durations, 0.0, d)[0], 0.0, atol=1e-9
        )
    end = evaluate(solution.coeffs, solution.durations, np.array([total]))[0]
    np.testing.assert_allclose(end, [0.08, -0.04], atol=1e-9)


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
    solution = solve_com(structure, polygons, REST, None, MARGIN, labels)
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


# --------------------------------------------------------------------------
# Infeasibility
# --------------------------------------------------------------------------


def assert_one_line(error: ComQpInfeasible, label: str, family: str):
    message = str(error)
    assert "\n" not in message
    assert label in message
    assert family in message
    assert error.label == label
    assert error.family == family


def forward_only_polygons(rear_edge: float):
    # A four-leg polygon whose rear edge lets the ZMP go at most rear_edge +
    # margin behind the start, then a swing triangle ahead of the start.
    quad = halfplanes([(rear_edge, -HALF), (0.3, -HALF), (0.3, HALF), (rear_edge, HALF)])
    triangle = halfplanes([(0.05, -HALF), (0.35, -HALF), (0.05, HALF)])
    return [quad, triangle]


def test_unreachable_support_polygon_names_the_swing_and_the_zmp_family():
    # With the ZMP never behind x = 0 the COM, starting at rest at 0, cannot
    # accelerate forward (xdd = g/h (x - x_zmp) <= g/h x), yet the swing
    # triangle needs the ZMP ahead of x = 0.08 m.
    structure = com_qp_structure((SHIFT, SWING), None, com_height_m=H_COM, gravity=G)
    labels = ["iteration 3 shift", "iteration 3 swing"]
    with pytest.raises(ComQpInfeasible) as info:
        solve_com(structure, forward_only_polygons(-MARGIN), REST, None, MARGIN, labels)
    assert_one_line(info.value, "iteration 3 swing", FAMILY_ZMP)
    assert info.value.segment == 1
    # Control: 2 cm more room behind the start makes it feasible.
    solution = solve_com(structure, forward_only_polygons(-0.05), REST, None, MARGIN, labels)
    assert solution.zmp_min_margin >= MARGIN - 1e-8


def test_contradictory_terminal_velocity_names_the_terminal_state():
    polygons, durations, labels = crawl(4)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    end = state(0.08, -0.04, vx=5.0)
    with pytest.raises(ComQpInfeasible) as info:
        solve_com(structure, polygons, REST, end, MARGIN, labels)
    assert_one_line(info.value, "iteration 3 swing", FAMILY_TERMINAL)


def test_terminal_zmp_outside_last_polygon_names_the_terminal_state():
    polygons, durations, labels = crawl(2)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve_com(structure, polygons, REST, state(0.5, 0.0), MARGIN, labels)
    assert_one_line(info.value, "iteration 1 swing", FAMILY_TERMINAL)


def test_start_zmp_outside_first_polygon_names_the_start_state():
    polygons, durations, labels = crawl(1)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve_com(structure, polygons, state(0.14, 0.0), None, MARGIN, labels)
    assert_one_line(info.value, "iteration 0 shift", FAMILY_START)


def test_disjoint_consecutive_polygons_name_continuity():
    polygons, durations, labels = crawl(1)
    far = polygons[1].copy()
    far[:, 2] -= far[:, 0] * 1.0  # the swing triangle moved 1 m along +x
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve_com(structure, [polygons[0], far], REST, None, MARGIN, labels)
    assert_one_line(info.value, "iteration 0 swing", FAMILY_CONTINUITY)


def test_polygon_smaller_than_the_margin_names_the_zmp_family():
    polygons, durations, labels = crawl(1)
    tiny = halfplanes([(0.0, 0.0), (0.04, 0.0), (0.0, 0.04)])  # inradius 0.012 m < margin
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve_com(structure, [polygons[0], tiny], REST, None, MARGIN, labels)
    assert_one_line(info.value, "iteration 0 swing", FAMILY_ZMP)
    assert "empty" in str(info.value)


# --------------------------------------------------------------------------
# Structure cache and input checks
# --------------------------------------------------------------------------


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


def test_inputs_are_validated_with_clear_messages():
    polygons, durations, _ = crawl(1)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ValueError, match="one \\(m_k, 3\\) array per segment"):
        solve_com(structure, polygons[:1], REST, None, MARGIN)
    with pytest.raises(ValueError, match="normalised"):
        solve_com(structure, [polygons[0] * 2.0, polygons[1]], REST, None, MARGIN)
    with pytest.raises(ValueError, match="start must have shape \\(2, 3\\)"):
        solve_com(structure, polygons, np.zeros(6), None, MARGIN)
    with pytest.raises(ValueError, match="margin must be a finite distance"):
        solve_com(structure, polygons, REST, None, -0.01)
    with pytest.raises(ValueError, match="one label per segment"):
        solve_com(structure, polygons, REST, None, MARGIN, ["only one"])
    with pytest.raises(ValueError, match="positive finite values in s"):
        com_qp_structure((SHIFT, 0.0), com_height_m=H_COM)
    with pytest.raises(ValueError, match="samples_per_segment must be an integer >= 2"):
        com_qp_structure((SHIFT,), 1, com_height_m=H_COM)


def test_piqp_settings_exist_so_qpsolvers_does_not_drop_them():
    # qpsolvers silently skips unknown settings unless verbose; check each name.
    known = piqp.SparseSolver().settings
    for name in PIQP_SETTINGS:
        assert hasattr(known, name), name
