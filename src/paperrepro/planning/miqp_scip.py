"""A cycle's MIQP solved by a general mixed-integer solver: SCIP through PySCIPOpt.

The same problem as the exact enumeration (:class:`~paperrepro.planning.cycle_miqp.CycleMiqp`)
written as one MIQP:

- binaries ``x[i, k, o]``: layout i (leg order and stride) and lift-off option o for leg
  step k, one per step
  (``sum_{i,o} x[i, k, o] = 1``), the same layout for every step (``sum_o x[i, k, o]`` equal
  over k), and under ``shared`` timing the same option too;
- the spline coefficients (shared by all assignments: one knot grid), scaled per segment to
  local time in [0, 1] so that every coefficient is in metres (the raw ones reach 1e5 on a
  1/12 s segment, beyond a MIP solver's tolerances);
- the start, continuity and end rows (the end state is linear in the layout's binaries);
- each segment's ZMP rows of each layout and polygon, switched on by the binaries that
  select that polygon, off by a big-M computed per row from a box every ZMP sample is
  kept in (the box around all candidate polygons, so it cuts off nothing feasible);
- the objective: the COM cost ``0.5 z^T P z`` through an epigraph variable, plus the swing
  and progress terms, linear in the binaries.

SCIP's solution gives the assignment and the spline directly (the planner walks it). The
cross-check test compares its objective with the enumeration's.
"""

from __future__ import annotations

import math
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from paperrepro.planning import miqp
from paperrepro.planning.com_solve import solution_of
from paperrepro.planning.cycle_miqp import Assignment, CycleMiqp
from paperrepro.planning.quintic import N_COEFFS

__all__ = ["SCIP_SETTINGS", "solve"]

#: SCIP parameters: optimality proven to 1e-9 relative; rows met to 1e-8 (scaled units, m).
SCIP_SETTINGS: dict[str, float | int] = {
    "limits/gap": 1e-9,
    "limits/absgap": 1e-12,
    "numerics/feastol": 1e-9,
    "numerics/dualfeastol": 1e-8,
    "display/verblevel": 0,
    # Two heuristics and the restart after presolve cost most of the time on these models
    # (35 s against 6 s on one cycle) and found nothing the NLP heuristic did not; with them
    # SCIP 10 also aborted with a corrupted heap on recorded cycles.
    "heuristics/intshifting/freq": -1,
    "heuristics/mpec/freq": -1,
    "presolving/maxrestarts": 0,
    "randomization/randomseedshift": 0,
}


def _scaling(problem: CycleMiqp) -> np.ndarray:
    """``(12 n,)`` factors d with z = d * w: coefficient a_p of t^p is w_p / T^p."""
    T = np.asarray(problem.structure.durations)
    powers = np.arange(N_COEFFS - 1, -1, -1)  # [a5, ..., a0]
    per_axis = (T[:, None] ** -powers[None, :]).ravel()
    return np.concatenate([per_axis, per_axis])


def _rows(model, w, A: sp.csr_matrix, rhs: np.ndarray, sense: str, extra=None) -> None:
    """Add rows ``A w (sense) rhs + extra[r]`` (``extra`` a list of linear expressions)."""
    from pyscipopt import quicksum

    A = sp.csr_matrix(A)
    for r in range(A.shape[0]):
        lo, hi = A.indptr[r], A.indptr[r + 1]
        lhs = quicksum(
            float(v) * w[int(c)] for c, v in zip(A.indices[lo:hi], A.data[lo:hi], strict=True)
        )
        right = float(rhs[r]) + (extra[r] if extra is not None else 0.0)
        if sense == "==":
            model.addCons(lhs == right)
        else:
            model.addCons(lhs <= right)


def solve(problem: CycleMiqp, *, time_limit_s: float = 600.0):
    """Solve ``problem`` with SCIP: ``(assignment, ComSolution, Certificate)``.

    SCIP runs in a fresh Python process per solve (``python -m`` this module). PySCIPOpt is
    known to corrupt the heap over many models in one process (its issue 985), and SCIP
    aborted here with a corrupted heap before two of its heuristics were turned off: a
    child's heap dies with the child. Starting it cost 0.4 s (its imports), small beside
    SCIP's seconds; ``ComSolution.solve_time_s`` is
    SCIP's own, the planner's times include the spawn. The certificate's ``solved`` is SCIP's
    branch-and-bound node count. Raises :class:`~paperrepro.planning.miqp.Infeasible` when
    SCIP proves the MIQP infeasible or finds no solution within ``time_limit_s``.
    """
    with tempfile.TemporaryDirectory() as tmp:
        job, result = Path(tmp) / "problem.pkl", Path(tmp) / "result.pkl"
        job.write_bytes(pickle.dumps((problem, time_limit_s)))
        # A module run, not multiprocessing: a spawned child would re-run the caller's main
        # module (a Snakemake script, say). SCIP's messages go to this process's stderr.
        child = subprocess.run(
            [sys.executable, "-m", __name__, str(job), str(result)],
            capture_output=True,
            text=True,
            check=False,
        )
        sys.stderr.write(child.stdout + child.stderr)
        if child.returncode != 0 or not result.exists():
            raise RuntimeError(
                f"SCIP's process ended with status {child.returncode}: expected a solution "
                "or a reason (its messages are above, on stderr)"
            )
        outcome = pickle.loads(result.read_bytes())
    if isinstance(outcome, str):
        raise miqp.Infeasible(outcome)
    assignment, z, seconds, status, objective, nodes = outcome
    solution = _solution(problem, assignment, z, seconds, status)
    certificate = miqp.Certificate(
        candidates=len(problem.assignments()),
        solved=nodes,
        infeasible=0,
        pruned=0,
        best_objective=objective,
        runner_up_objective=math.inf,
        smallest_pruned_bound=math.inf,
    )
    return assignment, solution, certificate


def _solve_here(problem: CycleMiqp, time_limit_s: float):
    """In this process: ``(assignment, z, seconds, status, objective, nodes)``, or the reason
    (a string) when there is no assignment."""
    from pyscipopt import Model, quicksum

    t0 = time.perf_counter()
    s = problem.structure
    n_str, n_steps, n_opt = problem.swing.shape
    d = _scaling(problem)
    D = sp.diags(d)
    model = Model("cycle")
    for key, value in SCIP_SETTINGS.items():
        model.setParam(key, value)
    model.setParam("limits/time", float(time_limit_s))
    nv = s.n_variables
    w = [model.addVar(f"w{j}", lb=None, ub=None) for j in range(nv)]
    x = {
        (i, k, o): model.addVar(f"x{i}_{k}_{o}", vtype="B")
        for i in range(n_str)
        for k in range(n_steps)
        for o in range(n_opt)
    }
    layout_on = [quicksum(x[i, 0, o] for o in range(n_opt)) for i in range(n_str)]
    for k in range(n_steps):
        model.addCons(quicksum(x[i, k, o] for i in range(n_str) for o in range(n_opt)) == 1)
        for i in range(n_str):
            if k:
                model.addCons(quicksum(x[i, k, o] for o in range(n_opt)) == layout_on[i])
                if problem.shared:
                    for o in range(n_opt):
                        model.addCons(x[i, k, o] == x[i, 0, o])

    # Start and continuity rows, then the end state (linear in the stride's binaries).
    _rows(model, w, s.A_start @ D, problem.start.ravel(), "==")
    if s.A_continuity.shape[0]:
        _rows(model, w, s.A_continuity @ D, np.zeros(s.A_continuity.shape[0]), "==")
    ends = np.array([e.ravel() for e in problem.ends])  # (n_str, 6), NaN = free
    keep = np.flatnonzero(~np.isnan(ends[0]))
    if keep.size:
        extra = [quicksum(float(ends[i, r]) * layout_on[i] for i in range(n_str)) for r in keep]
        _rows(model, w, (s.A_end @ D)[keep], np.zeros(keep.size), "==", extra)

    # Every ZMP sample in the box around all candidate polygons (cuts off nothing feasible).
    zx = s.zmp_rows  # (n_seg, S, 6): one axis' ZMP at the check samples
    vertices = _polygon_box(problem)
    (x_lo, y_lo), (x_hi, y_hi) = vertices
    n_seg = s.n_segments
    for axis, (lo, hi) in enumerate(((x_lo, x_hi), (y_lo, y_hi))):
        rows = []
        for j in range(n_seg):
            for t in range(s.samples_per_segment):
                row = np.zeros(nv)
                start = axis * N_COEFFS * n_seg + N_COEFFS * j
                row[start : start + N_COEFFS] = zx[j, t]
                rows.append(row)
        A = sp.csr_matrix(np.array(rows)) @ D
        _rows(model, w, A, np.full(A.shape[0], hi), "<=")
        _rows(model, w, -A, np.full(A.shape[0], -lo), "<=")

    # Each (layout, segment, polygon): its rows on when the binaries select it.
    corners = np.array([[x_lo, y_lo], [x_lo, y_hi], [x_hi, y_lo], [x_hi, y_hi]])
    for i in range(n_str):
        for j, seg in enumerate(problem.segments):
            options = {True: [], False: []}
            for o, shift in enumerate(problem.shift_options):
                options[seg.four_legged(shift)].append(o)
            for four, chosen in options.items():
                if not chosen:
                    continue
                H = (problem.four_legged if four else problem.three_legged)[i][j]
                on = quicksum(x[i, seg.step, o] for o in chosen)
                G, h = _segment_rows(problem, j, H)
                # Largest row value anywhere in the box: the big-M that switches it off.
                reach = corners @ H[:, :2].T + H[:, 2] + problem.margin  # (4, m)
                big = np.repeat(np.maximum(reach.max(axis=0), 0.0), s.samples_per_segment)
                extra = [float(big[r]) * (1 - on) for r in range(G.shape[0])]
                _rows(model, w, G @ D, h, "<=", extra)

    # Objective: epigraph of the COM cost, plus the swing and progress terms.
    # P is block diagonal (one 6 x 6 block per axis and segment): one epigraph variable per
    # block, so that SCIP's outer approximation converges block by block.
    P = (D @ s.P @ D).tocsr()
    costs = []
    for b in range(2 * s.n_segments):
        idx = range(N_COEFFS * b, N_COEFFS * (b + 1))
        block = P[N_COEFFS * b : N_COEFFS * (b + 1), N_COEFFS * b : N_COEFFS * (b + 1)].toarray()
        t = model.addVar(f"cost{b}", lb=0.0, ub=None)
        quad = quicksum(
            0.5 * float(block[r, c]) * w[i] * w[j]
            for r, i in enumerate(idx)
            for c, j in enumerate(idx)
            if block[r, c] != 0.0
        )
        model.addCons(quad <= t)
        costs.append(t)
    cost = quicksum(costs)
    linear = quicksum(
        float(problem.swing[i, k, o]) * x[i, k, o]
        for i in range(n_str)
        for k in range(n_steps)
        for o in range(n_opt)
    ) + quicksum(float(problem.progress[i]) * layout_on[i] for i in range(n_str))
    model.setObjective(cost + linear, "minimize")
    model.optimize()
    status = model.getStatus()
    if model.getNSols() == 0 or status == "infeasible":
        return f"SCIP found no assignment ({status})"
    best = model.getBestSol()
    chosen = [(i, k, o) for (i, k, o), var in x.items() if model.getSolVal(best, var) > 0.5]
    layout = chosen[0][0]
    shifts = tuple(problem.shift_options[o] for _, k, o in sorted(chosen, key=lambda c: c[1]))
    z = d * np.array([model.getSolVal(best, v) for v in w])
    return (
        Assignment(layout, shifts),
        z,
        time.perf_counter() - t0,
        status,
        float(model.getObjVal()),
        int(model.getNNodes()),
    )


def _polygon_box(problem: CycleMiqp) -> tuple[tuple[float, float], tuple[float, float]]:
    """Lower and upper (x, y) corners (m) of a box holding every candidate polygon: its
    vertices are where consecutive half-plane lines meet; padded by 1 cm."""
    points = []
    for polygons in (*problem.four_legged, *problem.three_legged):
        for H in polygons:
            m = H.shape[0]
            for a in range(m):
                b = (a + 1) % m
                M = H[[a, b], :2]
                if abs(np.linalg.det(M)) > 1e-12:
                    points.append(np.linalg.solve(M, -H[[a, b], 2]))
    pts = np.array(points)
    lo, hi = pts.min(axis=0) - 0.01, pts.max(axis=0) + 0.01
    return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))


def _segment_rows(problem: CycleMiqp, j: int, H: np.ndarray):
    """ZMP rows ``G z <= h`` of segment j under half-planes ``H``, as :class:`ComQp` builds."""
    s = problem.structure
    n, S, nv = s.n_segments, s.samples_per_segment, s.n_variables
    Z = s.zmp_rows[j]  # (S, 6)
    rows = []
    for p, q, _ in H:
        block = np.zeros((S, nv))
        block[:, N_COEFFS * j : N_COEFFS * (j + 1)] = p * Z
        block[:, N_COEFFS * n + N_COEFFS * j : N_COEFFS * n + N_COEFFS * (j + 1)] = q * Z
        rows.append(block)
    G = sp.csr_matrix(np.vstack(rows))
    h = np.repeat(-problem.margin - H[:, 2], S)
    return G, h


def _solution(problem: CycleMiqp, a: Assignment, z: np.ndarray, elapsed: float, status: str):
    qp = problem.qp(a)
    A, b = qp.equalities()
    G, h = qp.zmp_inequalities()
    primal = max(float(np.max(np.abs(A @ z - b))), float(np.max(G @ z - h, initial=0.0)))
    return solution_of(qp, z, elapsed, f"SCIP_{status.upper()}", -1, primal)


if __name__ == "__main__":  # a child of solve(): problem in, outcome out, as pickles
    _problem, _limit = pickle.loads(Path(sys.argv[1]).read_bytes())
    Path(sys.argv[2]).write_bytes(pickle.dumps(_solve_here(_problem, _limit)))
