"""The COM QP as a problem object: each piece (cost, equalities, ZMP inequalities) alone.

The pieces are checked on trajectories whose values are known independently: a single
polynomial split at the knots (continuous by construction) and random coefficients evaluated
with ``numpy.polyval``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from com_cases import H_COM, MARGIN, REST, SHIFT, SWING, G, crawl
from numpy.polynomial import Polynomial

from paperrepro.planning.com_qp import ComQp
from paperrepro.planning.com_structure import com_qp_structure

DURATIONS = (SHIFT, SWING, SHIFT, SWING)


def split(p: Polynomial, durations) -> np.ndarray:
    """``(n, 6)`` local coefficients ``[a5, ..., a0]`` of ``p`` on consecutive segments."""
    starts = np.concatenate(([0.0], np.cumsum(durations)[:-1]))
    return np.array([p(Polynomial([t0, 1.0])).coef[::-1] for t0 in starts])


def derivatives(p: Polynomial, t: float) -> np.ndarray:
    return np.array([p.deriv(d)(t) if d else p(t) for d in range(3)])


@pytest.fixture(scope="module")
def spline():
    """A C-infinity trajectory (one quintic per axis) and its decision vector."""
    px = Polynomial([0.01, 0.05, -0.02, 0.03, -0.01, 0.002])
    py = Polynomial([-0.02, 0.0, 0.04, -0.01, 0.003, -0.0004])
    z = np.concatenate([split(px, DURATIONS).ravel(), split(py, DURATIONS).ravel()])
    total = sum(DURATIONS)
    start = np.vstack([derivatives(px, 0.0), derivatives(py, 0.0)])
    end = np.vstack([derivatives(px, total), derivatives(py, total)])
    return z, start, end


def problem(polygons=None, start=REST, end=None, margin=MARGIN, labels=None, samples=9):
    if polygons is None:
        polygons = crawl(2)[0]
    structure = com_qp_structure(DURATIONS, samples, com_height_m=H_COM, gravity=G)
    return ComQp(structure, polygons, start, end, margin, labels)


def test_equalities_hold_exactly_for_a_trajectory_continuous_at_the_knots(spline):
    z, start, end = spline
    qp = problem(start=start, end=end)
    A, b = qp.equalities()
    assert A.shape == (6 + 6 * 3 + 6, 48)
    np.testing.assert_allclose(A @ z, b, atol=1e-12)
    # Changing segment 2's x velocity coefficient a1 breaks the x velocity row of the knot
    # before it and the x position and velocity rows of the knot after it, nothing else.
    kinked = z.copy()
    kinked[6 * 2 + 4] += 1e-3
    residual = np.abs(A @ kinked - b)
    assert np.flatnonzero(residual > 1e-9).tolist() == [6 + 6 + 1, 6 + 12, 6 + 12 + 1]


def test_free_terminal_components_drop_their_rows(spline):
    z, start, end = spline
    partial = end.copy()
    partial[:, 0] = np.nan  # position free, velocity and acceleration given
    A, b = problem(start=start, end=partial).equalities()
    assert A.shape[0] == 6 + 6 * 3 + 4
    np.testing.assert_allclose(A @ z, b, atol=1e-12)
    for qp in (problem(start=start, end=None), problem(start=start, end=np.full((2, 3), np.nan))):
        assert qp.equalities()[0].shape[0] == 6 + 6 * 3
    assert problem(start=start, end=end).equalities(include_end=False)[0].shape[0] == 24


def test_zmp_rows_are_each_half_plane_at_each_sample_shrunk_by_the_margin():
    polygons = crawl(2)[0]
    qp = problem(polygons)
    c = np.random.default_rng(5).normal(scale=0.05, size=(4, 2, 6))
    z = c.transpose(1, 0, 2).ravel()
    G_, h = qp.zmp_inequalities()
    expected = []
    for k, H in enumerate(polygons):
        t = qp.structure.sample_times[k]
        zmp = [
            np.polyval(c[k, a], t) - H_COM / G * np.polyval(np.polyder(c[k, a], 2), t)
            for a in range(2)
        ]
        expected.append((H[:, :1] * zmp[0] + H[:, 1:2] * zmp[1] + H[:, 2:]).ravel())
    expected = np.concatenate(expected)  # p x_zmp + q y_zmp + r, half-plane by half-plane
    assert G_.shape == (sum(len(H) for H in polygons) * 9, 48)
    np.testing.assert_allclose(G_ @ z - h, expected + MARGIN, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(qp.zmp_distances(z), -expected, rtol=1e-12, atol=1e-12)
    # One segment's rows alone are that segment's slice.
    G1, h1 = qp.zmp_inequalities([1])
    first = len(polygons[0]) * 9
    np.testing.assert_allclose(G1 @ z - h1, (G_ @ z - h)[first : first + len(polygons[1]) * 9])
    assert qp.zmp_inequalities([])[0].shape == (0, 48)


def test_problem_assembles_the_pieces():
    qp = problem(end=np.zeros((2, 3)))
    P, q = qp.cost()
    assert P is qp.structure.P and not q.any()
    full = qp.problem()
    A, b = qp.equalities()
    G_, h = qp.zmp_inequalities()
    assert full.P is P and full.G is G_ and (full.A != A).nnz == 0
    np.testing.assert_array_equal(full.h, h)
    np.testing.assert_array_equal(full.b, b)
    # The diagnosis' variants: no ZMP rows gives no inequalities at all, no terminal rows.
    variant = qp.problem([], include_end=False)
    assert variant.G is None and variant.h is None and variant.A.shape == (24, 48)


def test_problem_is_frozen_and_normalises_its_inputs():
    qp = problem(labels=["iteration 1\nshift", "b", "c", "d"])
    assert qp.labels == ("iteration 1 shift", "b", "c", "d")
    assert problem().labels == ("segment 0", "segment 1", "segment 2", "segment 3")
    assert qp.margin == MARGIN and isinstance(qp.halfplanes, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        qp.margin = 0.0


def test_inputs_are_validated_with_clear_messages():
    polygons = crawl(2)[0]
    with pytest.raises(ValueError, match="one \\(m_k, 3\\) array per segment"):
        problem(polygons[:1])
    with pytest.raises(ValueError, match="normalised"):
        problem([polygons[0] * 2.0, *polygons[1:]])
    with pytest.raises(ValueError, match="start must have shape \\(2, 3\\)"):
        problem(start=np.zeros(6))
    with pytest.raises(ValueError, match="end must be finite or NaN"):
        problem(end=np.full((2, 3), np.inf))
    with pytest.raises(ValueError, match="margin must be a finite distance"):
        problem(margin=-0.01)
    with pytest.raises(ValueError, match="one label per segment"):
        problem(labels=["only one"])
    with pytest.raises(ValueError, match="structure must be a ComQpStructure"):
        ComQp(None, polygons, REST, None, MARGIN)
