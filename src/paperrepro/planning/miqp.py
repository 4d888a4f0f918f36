"""Exact mixed-integer QP by enumeration of the discrete assignments, with pruning.

The footstep MIQP of a cycle has one-hot binary variables z_c over the candidates c (each
a combination of discrete choices: stride, shift-phase length); with z_c = 1 the
continuous part is candidate c's COM QP. So

    min_{z, x}  sum_c z_c (J_c(x) + progress_c)   s.t.  sum_c z_c = 1, x feasible for c

is solved exactly by solving each candidate's QP, in order of a lower bound on its
objective, and skipping (pruning) every candidate whose bound cannot beat the best found.
The result carries a certificate: how many QPs were solved, found infeasible, or pruned,
and the best and runner-up objective values.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

C = TypeVar("C")  # a candidate (a discrete assignment)
R = TypeVar("R")  # a candidate's solution


class Infeasible(Exception):
    """Raised by a candidate's solve when its constraints have no solution."""


@dataclass(frozen=True)
class Certificate:
    """Why the returned optimum is optimal among all discrete assignments."""

    candidates: int
    solved: int
    infeasible: int
    pruned: int
    best_objective: float
    runner_up_objective: float  # inf when no other assignment was feasible and solved
    smallest_pruned_bound: float  # inf when nothing was pruned; >= best_objective


@dataclass(frozen=True)
class MiqpResult(Generic[C, R]):
    candidate: C
    solution: R
    objective: float
    certificate: Certificate
    infeasible_reasons: tuple[str, ...]


def enumerate_miqp(
    candidates: Sequence[C],
    lower_bound: Callable[[C], float],
    solve: Callable[[C], tuple[R, float]],
    prune: bool = True,
    refine: Callable[[C], float] | None = None,
) -> MiqpResult[C, R]:
    """Minimise over ``candidates``; ``solve(c)`` returns (solution, objective) or raises.

    ``lower_bound(c)`` must not exceed the objective ``solve(c)`` would return; candidates
    are visited in its order. ``refine(c)``, when given, is a tighter (costlier) bound, asked
    only of a candidate that ``lower_bound`` did not prune; it may raise :class:`Infeasible`
    (e.g. an infeasible relaxation). With ``prune=False`` every candidate is solved (brute
    force, for checking). Raises :class:`Infeasible` listing the reasons when no candidate is
    feasible.
    """
    if not candidates:
        raise ValueError("candidates is empty: expected at least one discrete assignment")
    order = sorted(range(len(candidates)), key=lambda i: (lower_bound(candidates[i]), i))
    best: tuple[float, int, R] | None = None
    objectives: list[float] = []
    reasons: list[str] = []
    pruned_bounds: list[float] = []
    for i in order:
        bound = lower_bound(candidates[i])
        if prune and best is not None and bound >= best[0]:
            pruned_bounds.append(bound)
            continue
        try:
            if refine is not None:
                bound = max(bound, refine(candidates[i]))
                if prune and best is not None and bound >= best[0]:
                    pruned_bounds.append(bound)
                    continue
            solution, objective = solve(candidates[i])
        except Infeasible as exc:
            reasons.append(str(exc))
            continue
        if objective < bound - 1e-9 * max(1.0, abs(bound)):
            raise ValueError(
                f"candidate {candidates[i]!r}: objective {objective:.6g} below its lower "
                f"bound {bound:.6g}; the bound is not valid"
            )
        objectives.append(objective)
        if best is None or objective < best[0]:
            best = (objective, i, solution)
    if best is None:
        raise Infeasible(
            f"all {len(candidates)} discrete assignments are infeasible; first: {reasons[0]}"
        )
    others = sorted(objectives)[1:]
    certificate = Certificate(
        candidates=len(candidates),
        solved=len(objectives),
        infeasible=len(reasons),
        pruned=len(pruned_bounds),
        best_objective=best[0],
        runner_up_objective=others[0] if others else math.inf,
        smallest_pruned_bound=min(pruned_bounds, default=math.inf),
    )
    return MiqpResult(candidates[best[1]], best[2], best[0], certificate, tuple(reasons))
