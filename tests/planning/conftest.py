"""Fixtures of the COM QP tests."""

from __future__ import annotations

import pytest
from com_cases import CRAWL_END, H_COM, MARGIN, REST, G, crawl, solve

from paperrepro.planning.com_structure import com_qp_structure


@pytest.fixture(scope="session")
def crawl_solution():
    """Four crawl iterations (eight segments) from rest to ``CRAWL_END``: structure, half-planes
    and the solution."""
    polygons, durations, labels = crawl(4)
    structure = com_qp_structure(durations, None, com_height_m=H_COM, gravity=G)
    return structure, polygons, solve(structure, polygons, REST, CRAWL_END, MARGIN, labels)
