"""Solving one COM QP with PIQP through qpsolvers: the planner's default solve function.

:func:`solve_com` takes a :class:`~paperrepro.planning.com_qp.ComQp` and returns a
:class:`~paperrepro.planning.com_qp.ComSolution`; any function of that shape can replace it
(``CrawlPlanner(cfg, solve=...)``, e.g. the dense baseline of ``benchmarks/planner.py``).
PIQP's verdict is checked (qpsolvers returns an ``x`` on failure too), and the solution's
feasibility with qpsolvers' own :meth:`qpsolvers.Solution.primal_residual`; its optimality
(``dual_residual()``, ``duality_gap()``) is left to the tests, as it costs about 2% of a QP
solve and PIQP's own stopping rule already bounds it. A failure is diagnosed
(:mod:`paperrepro.planning.com_diagnosis`).
"""

from __future__ import annotations

import time

import numpy as np

from paperrepro.planning.com_diagnosis import diagnose
from paperrepro.planning.com_qp import (
    PIQP_SETTINGS,
    ComQp,
    ComQpSolverError,
    ComSolution,
    run_piqp,
)
from paperrepro.planning.com_structure import readonly
from paperrepro.planning.quintic import N_COEFFS

__all__ = ["PRIMAL_RESIDUAL_MAX", "solution_of", "solve_com"]

#: Largest primal residual (equality mismatch or ZMP row excess, in the rows' units: m, m/s,
#: m/s^2) accepted of a solution PIQP reports as solved.
PRIMAL_RESIDUAL_MAX = 1e-8


def solve_com(qp: ComQp) -> ComSolution:
    """Solve the minimum-acceleration COM QP of one candidate with PIQP.

    Raises
    ------
    ComQpInfeasible
        The constraints cannot be met; the one-line message names the
        segment label and the constraint family responsible.
    ComQpSolverError
        PIQP failed but no constraint family could be shown infeasible, or its solution
        violates the constraints by more than :data:`PRIMAL_RESIDUAL_MAX`.
    """
    t0 = time.perf_counter()
    run = run_piqp(qp.problem(), PIQP_SETTINGS)
    elapsed = time.perf_counter() - t0
    if run.x is None:
        diagnose(qp, run.status)
    z = run.x
    primal = run.solution.primal_residual()
    if primal > PRIMAL_RESIDUAL_MAX:
        raise ComQpSolverError(
            f"PIQP reported {run.status} but the solution violates the constraints: primal "
            f"residual {primal:.3g} (expected <= {PRIMAL_RESIDUAL_MAX:g})"
        )
    return solution_of(qp, z, elapsed, run.status, run.iterations, float(primal))


def solution_of(
    qp: ComQp, z: np.ndarray, elapsed: float, status: str, iterations: int, primal: float
) -> ComSolution:
    """The :class:`ComSolution` of ``qp`` for the decision vector ``z`` (``12 n_seg``), found
    in ``elapsed`` s by a solver reporting ``status`` after ``iterations``, with its primal
    residual."""
    structure = qp.structure
    n = structure.n_segments
    coeffs = z.reshape(2, n, N_COEFFS).transpose(1, 0, 2)
    cont = structure.A_continuity @ z
    return ComSolution(
        coeffs=readonly(coeffs),
        durations=readonly(np.asarray(structure.durations)),
        cost=float(0.5 * z @ (structure.P @ z)),
        zmp_min_margin=float(np.min(qp.zmp_distances(z))),
        solve_time_s=elapsed,
        status=status,
        margin=qp.margin,
        com_height_m=structure.com_height_m,
        gravity=structure.gravity,
        samples_per_segment=structure.samples_per_segment,
        continuity_residual=float(np.max(np.abs(cont))) if cont.size else 0.0,
        iterations=iterations,
        primal_residual=primal,
    )
