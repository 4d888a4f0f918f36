"""Exact MIQP by enumeration: pruning never changes the optimum."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from paperrepro.planning.miqp import Infeasible, enumerate_miqp


def test_pruned_enumeration_equals_brute_force_on_random_problems() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(1, 12))
        bounds = rng.uniform(0, 5, n)
        extra = rng.uniform(0, 3, n)
        infeasible = rng.random(n) < 0.2

        def solve(i: int, bounds=bounds, extra=extra, infeasible=infeasible):
            if infeasible[i]:
                raise Infeasible(f"candidate {i}")
            return f"x{i}", float(bounds[i] + extra[i])

        def bound(i: int, bounds=bounds) -> float:
            return float(bounds[i])

        if infeasible.all():
            with pytest.raises(Infeasible, match="all"):
                enumerate_miqp(list(range(n)), bound, solve)
            continue
        fast = enumerate_miqp(list(range(n)), bound, solve)
        slow = enumerate_miqp(list(range(n)), bound, solve, prune=False)
        feasible = [bounds[i] + extra[i] for i in range(n) if not infeasible[i]]
        assert fast.objective == slow.objective == min(feasible)
        assert fast.candidate == slow.candidate
        cert = fast.certificate
        assert cert.solved + cert.infeasible + cert.pruned == n
        assert cert.smallest_pruned_bound >= cert.best_objective
        assert slow.certificate.pruned == 0
        assert slow.certificate.runner_up_objective == (
            sorted(feasible)[1] if len(feasible) > 1 else math.inf
        )


def test_an_invalid_bound_is_refused() -> None:
    with pytest.raises(ValueError, match="lower bound"):
        enumerate_miqp([0, 1], lambda i: 10.0, lambda i: (None, 1.0))


def test_small_mixed_integer_qp_by_enumeration() -> None:
    """min (x - a)^2 + (y - b)^2 over y in a discrete set and x in [lo, hi]: closed form."""
    a, b = 0.3, 1.7
    choices = list(itertools.product([0.0, 1.0, 2.0], [(-1.0, 0.0), (0.0, 1.0)]))

    def solve(c):
        y, (lo, hi) = c
        x = min(max(a, lo), hi)
        return x, (x - a) ** 2 + (y - b) ** 2

    result = enumerate_miqp(choices, lambda c: (c[0] - b) ** 2, solve)
    assert result.candidate == (2.0, (0.0, 1.0)) and result.solution == pytest.approx(a)
    assert result.objective == pytest.approx(0.09)
