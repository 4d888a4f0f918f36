"""The learnability floor on data whose floor is known: an exact function of G - S, noise
independent of the inputs, near copies within a run, and first cycles that differ."""

from __future__ import annotations

import numpy as np
import pytest

from paperrepro.experiments.floor import learnability_floor


def _inputs(n: int, rng: np.random.Generator) -> np.ndarray:
    start = rng.uniform(-1.0, 1.0, (n, 2))
    return np.column_stack([start, start + rng.uniform(-0.5, 0.5, (n, 2))])


def _smooth(x: np.ndarray, samples: int = 20, joints: int = 3) -> np.ndarray:
    """Targets (n, samples, joints) that depend on G - S alone, smoothly (rad)."""
    d = x[:, 2:] - x[:, :2]
    t = np.linspace(0.0, 1.0, samples)
    phase = np.arange(1, joints + 1)
    return np.sin(3 * d[:, :1, None] * phase + t[None, :, None]) * np.cos(2 * d[:, 1:, None])


def test_a_function_of_g_minus_s_has_a_floor_that_shrinks_with_density() -> None:
    rng = np.random.default_rng(0)
    floors = []
    for n in (100, 400, 1600):
        x = _inputs(n, rng)
        floor = learnability_floor(x, _smooth(x), np.arange(n), np.zeros(n, dtype=bool))
        floors.append(floor.rmse_rad)
        assert floor.neighbours == 5 and floor.rmse_rad < floor.mean_rmse_rad / 3
    # k-NN's bias on a smooth 2-D function scales with the neighbour distance, ~ n^-1/2.
    assert floors[1] < 0.65 * floors[0] and floors[2] < 0.65 * floors[1]
    assert floors[2] < 0.05


def test_targets_independent_of_the_inputs_give_about_their_spread() -> None:
    rng = np.random.default_rng(1)
    n, sigma, k = 1500, 0.2, 5
    x = _inputs(n, rng)
    y = rng.normal(0.0, sigma, (n, 30, 2))
    floor = learnability_floor(x, y, np.arange(n) // 3, np.arange(n) % 3 == 0, k=k)
    # The mean of k independent draws misses a new one by sigma * sqrt(1 + 1/k).
    assert floor.rmse_rad == pytest.approx(sigma * np.sqrt(1 + 1 / k), rel=0.03)
    assert floor.mean_rmse_rad == pytest.approx(sigma, rel=0.03)
    assert floor.first_rmse_rad == pytest.approx(floor.later_rmse_rad, rel=0.05)


def test_only_other_runs_count_as_neighbours() -> None:
    rng = np.random.default_rng(2)
    n, sigma = 600, 0.1
    x = np.repeat(_inputs(n // 2, rng), 2, axis=0)  # each run: one cycle, twice
    y = np.repeat(rng.normal(0.0, sigma, (n // 2, 10, 2)), 2, axis=0)
    run = np.arange(n) // 2
    floor = learnability_floor(x, y, run, np.arange(n) % 2 == 0, k=1)
    # With its own run's copy allowed as a neighbour the error would be 0.
    assert floor.rmse_rad == pytest.approx(sigma * np.sqrt(2), rel=0.1)
    assert learnability_floor(x, y, np.arange(n), run < 0, k=1).rmse_rad == 0.0


def test_first_and_later_cycles_and_groups_are_measured_apart() -> None:
    rng = np.random.default_rng(3)
    n = 1200
    x = _inputs(n, rng)
    first = np.arange(n) % 4 == 0
    y = _smooth(x)
    y[first] += rng.normal(0.0, 0.3, (first.sum(), 1, 1))  # first cycles start elsewhere
    group = np.where(first, "first", "later")
    floor = learnability_floor(x, y, np.arange(n) // 4, first, group)
    assert floor.first_rmse_rad > 0.25 and floor.later_rmse_rad < 0.15
    assert floor.by_group == {"first": floor.first_rmse_rad, "later": floor.later_rmse_rad}
    total = np.sqrt(
        (first.sum() * floor.first_rmse_rad**2 + (~first).sum() * floor.later_rmse_rad**2) / n
    )
    assert floor.rmse_rad == pytest.approx(total, rel=1e-12)


def test_a_hand_computed_case() -> None:
    # Three runs of one cycle on a line; k = 1: each is predicted by its nearest other.
    x = np.array([[0, 0, 0.0, 0], [0, 0, 1.0, 0], [0, 0, 3.0, 0]])
    y = np.array([0.0, 1.0, 5.0])[:, None, None]
    floor = learnability_floor(x, y, np.array([7, 8, 9]), np.array([True, False, False]), k=1)
    # Predictions 1, 0, 1: errors 1, 1, 4.
    assert floor.rmse_rad == pytest.approx(np.sqrt(18 / 3))
    assert floor.first_rmse_rad == pytest.approx(1.0)
    assert floor.later_rmse_rad == pytest.approx(np.sqrt(17 / 2))
    # Mean of the other two: 3, 2.5, 0.5; errors 3, 1.5, 4.5.
    assert floor.mean_rmse_rad == pytest.approx(np.sqrt((9 + 2.25 + 20.25) / 3))
    # k larger than the other runs' cycles: lowered to what exists.
    assert learnability_floor(x, y, np.array([7, 8, 9]), np.zeros(3, bool)).neighbours == 2


def test_one_run_has_no_floor_and_bad_shapes_are_one_line() -> None:
    x, y = np.zeros((3, 4)), np.zeros((3, 5, 2))
    floor = learnability_floor(x, y, np.zeros(3, int), np.zeros(3, bool))
    assert floor.rmse_rad is None and floor.neighbours == 0 and floor.by_group == {}
    with pytest.raises(ValueError, match=r"X \(3, 3\).*expected \(n, 4\)"):
        learnability_floor(np.zeros((3, 3)), y, np.arange(3), np.zeros(3, bool))
    with pytest.raises(ValueError, match=r"run \(2,\)"):
        learnability_floor(x, y, np.arange(2), np.zeros(3, bool))
    with pytest.raises(ValueError, match=r"group \(2,\): expected \(3,\)"):
        learnability_floor(x, y, np.arange(3), np.zeros(3, bool), np.arange(2))
    with pytest.raises(ValueError, match="k=0: expected at least 1"):
        learnability_floor(x, y, np.arange(3), np.zeros(3, bool), k=0)


def test_near_pairs_by_hand() -> None:
    # Four cycles on a line at G - S = 0, 0.004, 0.02, 0.026 m; runs 1, 2, 2, 3; groups
    # a, a, b, a. Pairs within 0.01 m: (0, 1) and (2, 3); (1, 2) is 0.016 m apart.
    x = np.zeros((4, 4))
    x[:, 2] = [0.0, 0.004, 0.02, 0.026]
    y = np.array([0.0, 0.2, 1.0, 1.6])[:, None, None]
    floor = learnability_floor(
        x, y, np.array([1, 2, 2, 3]), np.zeros(4, bool), np.array(list("aaba")), k=1
    )
    assert floor.pair_radius_m == 0.01 and floor.pairs == 2
    # Differences 0.2 and 0.6: sqrt(((0.04 + 0.36) / 2) / 2) = sqrt(0.1).
    assert floor.pairs_rmse_rad == pytest.approx(np.sqrt(0.1))
    assert floor.pairs_same_group == 1
    assert floor.pairs_same_group_rmse_rad == pytest.approx(np.sqrt(0.04 / 2))
    # Two cycles of one run are never a pair; a wider radius takes (0, 2) and (1, 3) in too.
    assert learnability_floor(x, y, np.array([1, 1, 2, 2]), np.zeros(4, bool)).pairs == 0
    wide = learnability_floor(x, y, np.array([1, 2, 2, 3]), np.zeros(4, bool), pair_radius_m=0.025)
    assert wide.pairs == 4 and wide.pairs_same_group == 4  # (1, 2) is one run's; no groups
    none = learnability_floor(x, y, np.arange(4), np.zeros(4, bool), pair_radius_m=0.001)
    assert none.pairs == 0 and none.pairs_rmse_rad is None
    with pytest.raises(ValueError, match=r"pair_radius_m=0\.0: expected a distance above 0 m"):
        learnability_floor(x, y, np.arange(4), np.zeros(4, bool), pair_radius_m=0.0)


def test_near_pairs_measure_the_spread_where_neighbours_smear_a_jump() -> None:
    rng = np.random.default_rng(5)
    n, sigma = 3000, 0.02
    x = _inputs(n, rng)
    d = x[:, 2:] - x[:, :2]
    side = d[:, 0] > 0.1 * np.sin(5 * d[:, 1])  # a curved border across the inputs
    y = 0.2 * _smooth(x) + np.where(side, 0.5, 0.0)[:, None, None]  # a jump of 0.5 rad there
    y = y + rng.normal(0.0, sigma, y.shape)  # and a spread of sigma at every input
    run = np.arange(n) // 2
    floor = learnability_floor(x, y, run, np.arange(n) % 2 == 0, np.where(side, "b", "a"))
    # Five neighbours across the border miss by a share of the jump: far above sigma.
    assert floor.rmse_rad > 2 * sigma
    # Pairs within 1 cm on the same side differ by the spread (and a little by the slope).
    assert floor.pairs_same_group > 1000
    assert floor.pairs_same_group_rmse_rad == pytest.approx(sigma, rel=0.1)
    assert floor.pairs > floor.pairs_same_group  # a few pairs straddle the border
    assert floor.pairs_rmse_rad > floor.pairs_same_group_rmse_rad
