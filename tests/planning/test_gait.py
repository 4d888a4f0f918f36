"""Crawl gait: leg order and the swing-foot path."""

from __future__ import annotations

import numpy as np
import pytest

from paperrepro.planning.gait import crawl_order, smoothstep, swing_trajectory
from paperrepro.robot.model import RobotModel


@pytest.mark.parametrize(
    ("direction", "expected"),
    [
        ((1.0, 0.0), (0, 1, 3, 2)),  # +x: left is +y; rear-left 1, front-left 2, ...
        ((-1.0, 0.0), (2, 3, 1, 0)),
        ((0.0, -1.0), (1, 2, 0, 3)),
        ((0.0, 1.0), (3, 0, 2, 1)),
    ],
)
def test_crawl_order_is_the_lateral_sequence(model: RobotModel, direction, expected) -> None:
    assert crawl_order(np.array(direction), model.hips[:, :2]) == expected


def test_crawl_order_swings_every_leg_once_in_any_direction(model: RobotModel) -> None:
    for angle in np.linspace(-np.pi, np.pi, 73):
        order = crawl_order(np.array([np.cos(angle), np.sin(angle)]), model.hips[:, :2])
        assert sorted(order) == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="non-zero"):
        crawl_order(np.zeros(2), model.hips[:, :2])


def test_swing_path_lifts_moves_and_touches_down() -> None:
    a, b = np.array([0.0, 0.0, 0.015]), np.array([0.1, -0.05, 0.015])
    path = swing_trajectory(a, b, 40, 0.04)
    assert path.shape == (40, 3)
    np.testing.assert_allclose(path[-1], b, atol=1e-12)
    assert path[19, 2] == pytest.approx(0.015 + 0.04, abs=1e-3)  # apex at mid-swing
    assert np.all(path[:-1, 2] > 0.015)  # off the ground until touch-down
    steps = np.linalg.norm(np.diff(np.vstack([a, path]), axis=0), axis=1)
    assert steps[0] < steps[20] and steps[-1] < steps[20]  # leaves and lands slowly
    np.testing.assert_allclose(smoothstep(np.array([0.0, 0.5, 1.0])), [0.0, 0.5, 1.0])
