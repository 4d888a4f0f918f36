"""Solving the COM QP with real PIQP: known solutions, an independent solver, and the checks of
the solution through qpsolvers' ``Solution`` (primal and dual residuals, duality gap)."""

from __future__ import annotations

import numpy as np
import piqp
import pytest
from com_cases import (
    CRAWL_END,
    H_COM,
    MARGIN,
    REST,
    SHIFT,
    SWING,
    G,
    boundary_rows,
    crawl,
    huge_square,
    solve,
    state,
)
from scipy.optimize import minimize

from paperrepro.planning.com_checks import continuity_residuals
from paperrepro.planning.com_qp import PIQP_SETTINGS, ComQp, ComQpInfeasible, run_piqp
from paperrepro.planning.com_solve import PRIMAL_RESIDUAL_MAX, solve_com
from paperrepro.planning.com_structure import com_qp_structure
from paperrepro.planning.quintic import basis, cost_matrix, evaluate


def test_fully_constrained_segment_equals_boundary_interpolant():
    # Six boundary values fix the six coefficients: the QP must return the
    # unique quintic through them, whatever the cost.
    start = state(0.0, 0.0, 0.1, -0.05, 0.2, 0.0)
    end = state(0.08, 0.03, 0.05, 0.0, 0.0, -0.1)
    structure = com_qp_structure((SWING,), None, com_height_m=H_COM, gravity=G)
    solution = solve(structure, [huge_square()], start, end, MARGIN)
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
    solution = solve(structure, [huge_square()] * 3, start, end, MARGIN)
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
    solution = solve(structure, polygons, start, end, MARGIN, labels)

    # The origin lies on the first swing triangle's diagonal edge, so the
    # margin is active: the cost is far above the unconstrained one.
    unconstrained = solve(structure, [huge_square()] * 2, start, end, MARGIN)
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
    np.testing.assert_allclose(end, CRAWL_END[:, 0], atol=1e-9)


def test_solution_passes_qpsolvers_checks_of_feasibility_and_optimality(crawl_solution):
    structure, polygons, solution = crawl_solution
    qp = ComQp(structure, polygons, REST, CRAWL_END, MARGIN)
    z = solution.coeffs.transpose(1, 0, 2).ravel()
    A, b = qp.equalities()
    G_, h = qp.zmp_inequalities()
    by_hand = max(0.0, np.max(np.abs(A @ z - b)), np.max(G_ @ z - h))
    assert solution.primal_residual == pytest.approx(by_hand, rel=1e-9, abs=1e-300)
    assert solution.primal_residual <= PRIMAL_RESIDUAL_MAX
    # The same solve's multipliers. Stated tolerances (measured: about 4e-11 and 1e-11): KKT
    # stationarity to 1e-8 in cost units per coefficient, duality gap to 1e-9 m^2/s^3.
    run = run_piqp(qp.problem(), PIQP_SETTINGS)
    np.testing.assert_array_equal(run.x, z)
    assert run.solution.dual_residual() <= 1e-8
    assert run.solution.duality_gap() <= 1e-9


def test_a_failed_solve_is_not_taken_for_a_solution():
    # qpsolvers hands back an x even when PIQP fails: the verdict must come from PIQP.
    polygons, durations, labels = crawl(1)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    qp = ComQp(structure, polygons, state(0.14, 0.0), None, MARGIN, labels)
    run = run_piqp(qp.problem(), PIQP_SETTINGS)
    assert not run.solution.found and run.status != "PIQP_SOLVED"
    assert run.x is None and run.solution.primal_residual() == np.inf
    assert run.solution.x is not None
    with pytest.raises(ComQpInfeasible):
        solve_com(qp)


def test_piqp_settings_exist_so_qpsolvers_does_not_drop_them():
    # qpsolvers silently skips unknown settings unless verbose; check each name.
    known = piqp.SparseSolver().settings
    for name in PIQP_SETTINGS:
        assert hasattr(known, name), name
