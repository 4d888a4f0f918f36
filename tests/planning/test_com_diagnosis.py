"""Diagnosis of an infeasible COM QP: one-line errors naming the segment and the family."""

from __future__ import annotations

import numpy as np
import pytest
from com_cases import H_COM, HALF, MARGIN, REST, SHIFT, SWING, G, crawl, halfplanes, solve, state

from paperrepro.planning.com_qp import (
    FAMILY_CONTINUITY,
    FAMILY_START,
    FAMILY_TERMINAL,
    FAMILY_ZMP,
    ComQpInfeasible,
)
from paperrepro.planning.com_structure import com_qp_structure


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
        solve(structure, forward_only_polygons(-MARGIN), REST, None, MARGIN, labels)
    assert_one_line(info.value, "iteration 3 swing", FAMILY_ZMP)
    assert info.value.segment == 1
    # Control: 2 cm more room behind the start makes it feasible.
    solution = solve(structure, forward_only_polygons(-0.05), REST, None, MARGIN, labels)
    assert solution.zmp_min_margin >= MARGIN - 1e-8


def test_contradictory_terminal_velocity_names_the_terminal_state():
    polygons, durations, labels = crawl(4)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    end = state(0.08, -0.04, vx=5.0)
    with pytest.raises(ComQpInfeasible) as info:
        solve(structure, polygons, REST, end, MARGIN, labels)
    assert_one_line(info.value, "iteration 3 swing", FAMILY_TERMINAL)


def test_terminal_zmp_outside_last_polygon_names_the_terminal_state():
    polygons, durations, labels = crawl(2)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve(structure, polygons, REST, state(0.5, 0.0), MARGIN, labels)
    assert_one_line(info.value, "iteration 1 swing", FAMILY_TERMINAL)


def test_start_zmp_outside_first_polygon_names_the_start_state():
    polygons, durations, labels = crawl(1)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve(structure, polygons, state(0.14, 0.0), None, MARGIN, labels)
    assert_one_line(info.value, "iteration 0 shift", FAMILY_START)


def test_disjoint_consecutive_polygons_name_continuity():
    polygons, durations, labels = crawl(1)
    far = polygons[1].copy()
    far[:, 2] -= far[:, 0] * 1.0  # the swing triangle moved 1 m along +x
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve(structure, [polygons[0], far], REST, None, MARGIN, labels)
    assert_one_line(info.value, "iteration 0 swing", FAMILY_CONTINUITY)


def test_polygon_smaller_than_the_margin_names_the_zmp_family():
    polygons, durations, labels = crawl(1)
    tiny = halfplanes([(0.0, 0.0), (0.04, 0.0), (0.0, 0.04)])  # inradius 0.012 m < margin
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    with pytest.raises(ComQpInfeasible) as info:
        solve(structure, [polygons[0], tiny], REST, None, MARGIN, labels)
    assert_one_line(info.value, "iteration 0 swing", FAMILY_ZMP)
    assert "empty" in str(info.value)


def test_terminal_velocity_out_of_reach_with_a_free_end_position_names_the_terminal_state():
    # No fixed terminal ZMP to check analytically: only the variant without the terminal
    # rows (feasible) tells the terminal state apart from the ZMP rows.
    polygons, durations, labels = crawl(4)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    end = np.array([[np.nan, 5.0, 0.0], [np.nan, 0.0, 0.0]])
    with pytest.raises(ComQpInfeasible) as info:
        solve(structure, polygons, REST, end, MARGIN, labels)
    assert_one_line(info.value, "iteration 3 swing", FAMILY_TERMINAL)
    assert "feasible without the terminal state" in str(info.value)
