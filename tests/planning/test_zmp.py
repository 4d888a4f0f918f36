"""ZMP of Eq. 10, support polygons as half-planes, and signed margins."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from paperrepro.planning.zmp import (
    DegeneratePolygonError,
    signed_margin,
    support_polygon,
    zmp,
    zmp_at_height,
)

G = 9.81


def test_zmp_of_constant_velocity_motion_is_the_com() -> None:
    t = np.linspace(0, 2, 50)[:, None]
    position = np.array([0.1, -0.2, 0.15]) + t * np.array([0.05, 0.03, 0.0])
    np.testing.assert_allclose(zmp(position, np.zeros_like(position), G), position[:, :2])


def test_zmp_shifts_against_acceleration() -> None:
    position = np.array([[0.0, 0.0, 0.15]])
    acceleration = np.array([[1.0, -2.0, 0.0]])
    np.testing.assert_allclose(zmp(position, acceleration, G), [[-0.15 / G, 0.30 / G]])
    # Vertical acceleration scales the lever: z xdd / (zdd + g).
    np.testing.assert_allclose(
        zmp(position, np.array([[1.0, 0.0, G]]), G), [[-0.15 / (2 * G), 0.0]]
    )
    with pytest.raises(ValueError, match="leave the ground"):
        zmp(position, np.array([[0.0, 0.0, -2 * G]]), G)


@settings(max_examples=50, deadline=None)
@given(
    st.floats(0.05, 0.5),
    st.lists(st.floats(-5.0, 5.0), min_size=4, max_size=4),
)
def test_constant_height_zmp_is_equation_10_without_vertical_acceleration(h, xa) -> None:
    position = np.array([xa[0], xa[1], h])
    acceleration = np.array([xa[2], xa[3], 0.0])
    # The same floating-point operations, so equal bit for bit, not just close.
    assert np.array_equal(
        zmp_at_height(position[:2], acceleration[:2], h, G), zmp(position, acceleration, G)
    )
    np.testing.assert_allclose(
        zmp_at_height(position[:2], acceleration[:2], h, G), position[:2] - h / G * acceleration[:2]
    )


def test_constant_height_zmp_broadcasts_over_samples() -> None:
    xy = np.array([[0.1, 0.2], [0.3, -0.1], [0.0, 0.0]])
    acc = np.array([[1.0, 0.0], [0.0, -G], [0.5, 0.5]])
    expected = np.array([[0.1 - 0.15 / G, 0.2], [0.3, -0.1 + 0.15], [-0.075 / G, -0.075 / G]])
    np.testing.assert_allclose(zmp_at_height(xy, acc, 0.15, G), expected, rtol=1e-14)


SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_square_halfplanes_are_unit_outward_normals() -> None:
    poly = support_polygon(SQUARE[[2, 0, 3, 1]])  # any order
    assert poly.area == pytest.approx(1.0)
    np.testing.assert_allclose(np.linalg.norm(poly.halfplanes[:, :2], axis=1), 1.0)
    # p x + q y + r <= 0 inside: the centre satisfies every row, by 0.5.
    np.testing.assert_allclose(poly.halfplanes @ [0.5, 0.5, 1.0], -0.5)


@pytest.mark.parametrize(
    ("point", "margin"),
    [
        ((0.5, 0.5), 0.5),
        ((0.1, 0.5), 0.1),
        ((0.5, 0.97), 0.03),
        ((1.0, 0.3), 0.0),
        ((2.0, 0.5), -1.0),
        ((-0.3, 0.5), -0.3),
        ((2.0, 2.0), -np.sqrt(2.0)),  # beyond a corner: Euclidean distance to it
    ],
)
def test_margins_of_known_points(point, margin) -> None:
    assert signed_margin(np.array(point), support_polygon(SQUARE)) == pytest.approx(margin)


def test_triangle_and_interior_fourth_foot() -> None:
    triangle = np.array([[0.0, 0.0], [0.4, 0.0], [0.0, 0.3]])
    poly = support_polygon(triangle[::-1])
    assert len(poly.vertices) == 3 and poly.area == pytest.approx(0.06)
    # Inscribed-circle centre of the 3-4-5 triangle: radius (a + b - c) / 2 = 0.1.
    assert signed_margin(np.array([0.1, 0.1]), poly) == pytest.approx(0.1)
    four = np.vstack([triangle, [0.1, 0.1]])
    assert len(support_polygon(four).vertices) == 3


def test_degenerate_feet_are_refused() -> None:
    with pytest.raises(DegeneratePolygonError, match="collinear"):
        support_polygon(np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2]]))
    with pytest.raises(ValueError, match=r"expected \(3, 2\) or \(4, 2\)"):
        support_polygon(np.zeros((2, 2)))


@settings(max_examples=100, deadline=None)
@given(
    feet=st.lists(
        st.tuples(st.floats(-1, 1, allow_nan=False), st.floats(-1, 1, allow_nan=False)),
        min_size=4,
        max_size=4,
    ),
    point=st.tuples(st.floats(-2, 2, allow_nan=False), st.floats(-2, 2, allow_nan=False)),
)
def test_margin_sign_agrees_with_the_halfplanes(feet, point) -> None:
    try:
        poly = support_polygon(np.array(feet))
    except DegeneratePolygonError:
        return
    p = np.array(point)
    inside = bool(np.all(poly.halfplanes @ np.r_[p, 1.0] <= 0))
    margin = float(signed_margin(p, poly))
    assert (margin >= 0) == inside or abs(margin) < 1e-9
    # Inside, the margin is the distance to the nearest vertex-to-vertex edge or less.
    if inside:
        assert margin <= np.min(np.linalg.norm(poly.vertices - p, axis=1)) + 1e-12
