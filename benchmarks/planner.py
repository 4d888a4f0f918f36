"""Planning time of the conventional method, against a dense rebuilt-every-time QP baseline.

States come from real closed-loop walks in PyBullet (which also give the physics real-time
factor). Each recorded state is re-planned by the planner (sparse QP rows prebuilt per
timing, MIQP enumeration with pruning, IK) and by a baseline that is the same planner given
another solve function (``CrawlPlanner(..., solve=dense_solve)``): every candidate's QP
assembled densely from scratch, row by row, as a direct transcription of Table 3 and
Eq. 10-11 would do, and solved by the same piqp. Both must choose the same
candidate. Times are per iteration (a cycle's plan / 4), each cycle's the median of
``--repeats`` (5) plans; ``--walks`` (3) takes the first walks of ``PAIRS``, and any further
arguments are config overrides. Last stdout line: JSON with the
medians over the cycles (``plan_ms_median``, ``baseline_ms_median``, their ``ratio``; the
deciding MIQP's QPs solved and assignments, ``qps_solved_median`` and ``candidates_median``;
every QP a plan solved, bounds' relaxations and the measured state's follow-up included,
``qp_count_median``), the physics' real-time factor, and the goals set when the planner was
built (``goal_plan_ms``, ``goal_physics_realtime_factor``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from qpsolvers import Problem, solve_problem

from paperrepro.apps.walk import WalkOptions, walk_once
from paperrepro.config import compose
from paperrepro.planning.com_qp import PIQP_SETTINGS, ComQp, ComQpInfeasible, ComSolution
from paperrepro.planning.planner import ITERATIONS_PER_CYCLE, CrawlPlanner
from paperrepro.planning.quintic import basis, cost_matrix
from paperrepro.planning.zmp import zmp_at_height
from paperrepro.robot.stance import Robot

PAIRS = [((0.0, 0.0), (0.0, -0.25)), ((0.0, 0.0), (0.8, 0.3)), ((0.5, -0.5), (-0.3, 0.2))]
REPEATS = 5


def dense_solve(qp: ComQp) -> ComSolution:
    """The same COM QP built densely from nothing, every time, and solved by the same piqp."""
    t0 = time.perf_counter()
    structure = qp.structure
    durations = structure.durations
    n = len(durations)
    nv = 12 * n
    h_com, g = structure.com_height_m, structure.gravity
    samples = structure.samples_per_segment
    start, end, margin = qp.start, qp.end, qp.margin
    P = np.zeros((nv, nv))
    rows, rhs = [], []

    def state_row(k: int, axis: int, t: float, d: int) -> np.ndarray:
        row = np.zeros(nv)
        row[axis * 6 * n + 6 * k : axis * 6 * n + 6 * k + 6] = basis(t, d)[0]
        return row

    for k, T in enumerate(durations):
        for axis in range(2):
            i = axis * 6 * n + 6 * k
            P[i : i + 6, i : i + 6] = 2 * cost_matrix(T)
    for axis in range(2):
        for d in range(3):
            rows.append(state_row(0, axis, 0.0, d))
            rhs.append(start[axis, d])
            if end is not None and not np.isnan(end[axis, d]):
                rows.append(state_row(n - 1, axis, durations[-1], d))
                rhs.append(end[axis, d])
            for k in range(n - 1):
                rows.append(state_row(k, axis, durations[k], d) - state_row(k + 1, axis, 0, d))
                rhs.append(0.0)
    G, h = [], []
    for k, T in enumerate(durations):
        for t in np.linspace(0.0, T, samples):
            zmp = zmp_at_height(basis(t, 0)[0], basis(t, 2)[0], h_com, g)
            for p, q, r in qp.halfplanes[k]:
                row = np.zeros(nv)
                row[6 * k : 6 * k + 6] = p * zmp
                row[6 * n + 6 * k : 6 * n + 6 * k + 6] = q * zmp
                G.append(row)
                h.append(-margin - r)
    problem = Problem(P, np.zeros(nv), np.array(G), np.array(h), np.array(rows), np.array(rhs))
    solution = solve_problem(problem, solver="piqp", **PIQP_SETTINGS)
    if not solution.found:
        raise ComQpInfeasible(
            "dense baseline: infeasible", segment=0, label=qp.labels[0], family="", status=""
        )
    z = solution.x
    coeffs = z.reshape(2, n, 6).transpose(1, 0, 2)
    return ComSolution(
        coeffs=coeffs,
        durations=np.asarray(durations),
        cost=float(0.5 * z @ P @ z),
        zmp_min_margin=float(np.min(np.array(h) + margin - np.array(G) @ z)),
        solve_time_s=time.perf_counter() - t0,
        status="PIQP_SOLVED",
        margin=margin,
        com_height_m=h_com,
        gravity=g,
        samples_per_segment=samples,
        continuity_residual=0.0,
        iterations=-1,
        primal_residual=solution.primal_residual(),
    )


def median_plan_s(planner: CrawlPlanner, state, goal, repeats: int) -> tuple[float, object]:
    pose = np.concatenate([state.base_pos, state.base_rpy])
    times, plan = [], None
    for _ in range(repeats):
        plan = planner.plan_cycle(pose, state.joints, state.base_lin_vel, state.feet, goal)
        times.append(plan.plan_s)
    return statistics.median(times), plan


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=len(PAIRS), help="the first N walks")
    parser.add_argument("--repeats", type=int, default=REPEATS, help="plans per cycle")
    parser.add_argument("overrides", nargs="*", help="config overrides, key=value")
    args = parser.parse_args(argv)
    if not (1 <= args.walks <= len(PAIRS)) or args.repeats < 1:
        parser.error(
            f"--walks={args.walks} --repeats={args.repeats}: expected 1 to {len(PAIRS)} walks "
            "and at least 1 repeat"
        )
    cfg = compose(args.overrides)
    states, sim_s, physics_s = [], 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for start, goal in PAIRS[: args.walks]:
            result = walk_once(WalkOptions("cm", start, goal, False), cfg, Path(tmp))
            if result.status != "reached":
                raise SystemExit(f"benchmark walk {start} -> {goal}: {result.status}")
            states += [(c.start, result.goal) for c in result.cycles]
            sim_s += result.sim_time_s
            physics_s += result.physics_s
    robot = Robot.from_config(cfg.robot, cfg.planner.gait)
    planner = CrawlPlanner(cfg.planner, robot, cfg.sim.gravity)
    baseline = CrawlPlanner(cfg.planner, robot, cfg.sim.gravity, solve=dense_solve)
    ours, base, solved, candidates, qp_count = [], [], [], [], []
    for state, goal in states:
        t_ours, plan = median_plan_s(planner, state, goal, args.repeats)
        t_base, plan_base = median_plan_s(baseline, state, goal, args.repeats)
        if plan.candidate != plan_base.candidate:
            raise SystemExit(f"baseline chose {plan_base.candidate}, planner {plan.candidate}")
        ours.append(t_ours / ITERATIONS_PER_CYCLE)
        base.append(t_base / ITERATIONS_PER_CYCLE)
        solved.append(plan.certificate.solved)
        candidates.append(plan.certificate.candidates)
        qp_count.append(plan.qp_count)
    plan_ms, base_ms = 1e3 * statistics.median(ours), 1e3 * statistics.median(base)
    rtf = sim_s / physics_s
    print(
        f"{len(states)} cycles from {args.walks} walk{'s' if args.walks > 1 else ''}: "
        f"planning {plan_ms:.2f} ms per iteration "
        f"(dense rebuilt baseline {base_ms:.2f} ms); per cycle (medians) the deciding MIQP "
        f"solved {statistics.median(solved):g} of its {statistics.median(candidates):g} "
        f"assignments' QPs, {statistics.median(qp_count):g} QPs in all; "
        f"physics {rtf:.1f}x real time"
    )
    print(
        json.dumps(
            {
                "benchmark": "planner",
                "cycles": len(states),
                "plan_ms_median": round(plan_ms, 3),
                "baseline_ms_median": round(base_ms, 3),
                "ratio": round(base_ms / plan_ms, 2),
                "qps_solved_median": statistics.median(solved),
                "candidates_median": statistics.median(candidates),
                "qp_count_median": statistics.median(qp_count),
                "physics_realtime_factor": round(rtf, 1),
                "goal_plan_ms": 10.0,
                "goal_physics_realtime_factor": 20.0,
            }
        )
    )


if __name__ == "__main__":
    main()
