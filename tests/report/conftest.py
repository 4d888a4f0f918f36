"""Hand-built walk summaries and records for the reporting tests."""

from __future__ import annotations

import re

import numpy as np
import pytest

from paperrepro.robot.model import N_JOINTS
from paperrepro.sim.records import RecordSummary, WalkRecord


def make_summary(
    method: str = "cm",
    index: int = 0,
    *,
    D_m: float | None = 0.08,
    sim_time_s: float | None = 28.0,
    compute_s: float | None = 3.5,
    physics_s: float | None = 1.2,
    other_s: float | None = 0.3,
    status: str = "reached",
    epochs: int | None = None,
    **changes,
) -> RecordSummary:
    """One walk summary as a walk record holds it (D in m, times in s, angles in rad)."""
    parts = (compute_s, physics_s, other_s)
    wall = None if None in parts else round(sum(parts), 4)
    paced = None if None in (sim_time_s, compute_s) else round(sim_time_s + compute_s, 4)
    summary = {
        "method": method,
        "epochs": (epochs or 5000) if method == "pm" else None,
        "set": "trials",
        "index": index,
        "perturbation": {},
        "status": status,
        "reason": "|G - S| = 0.1400 m < 0.15 m" if status == "reached" else "test",
        "start": [0.0, 0.0],
        "goal": [0.0, -0.25],
        "final": [0.01, -0.17],
        "stop_rule": "algorithm1",
        "D_m": D_m,
        "D_along_m": None if D_m is None else -D_m,
        "D_across_m": None if D_m is None else 0.0,
        "D_stance_m": D_m,
        # The fresh rule's end: one cycle and 4 s earlier, 5 cm further from the goal.
        "D_fresh_m": None if D_m is None else round(D_m + 0.05, 5),
        "cycles_fresh": 6,
        "sim_time_fresh_s": None if sim_time_s is None else sim_time_s - 4.0,
        "T_paced_fresh_s": None if paced is None else round(paced - 4.0, 4),
        "T_s": wall,
        "compute_s": compute_s,
        "physics_s": physics_s,
        "other_s": other_s,
        "sim_time_s": sim_time_s,
        "T_paced_s": paced,
        "cycles": 7,
        "plan_ms_median": 500.0 if method == "cm" else 10.0,
        "roll_min": -0.51,
        "roll_max": 0.52,
        "pitch_min": -0.53,
        "pitch_max": 0.54,
        "roll_rel_min": -0.031,
        "roll_rel_max": 0.022,
        "pitch_rel_min": -0.033,
        "pitch_rel_max": 0.044,
        "cop_inside_fraction": 0.97,
    }
    summary.update(changes)
    return RecordSummary.from_dict(summary)


def make_record(method: str, n: int, samples_per_cycle: int = 240, epochs: int | None = None):
    """A walk record of ``n`` samples at 60 Hz with smooth commanded and lagging measured angles."""
    t = np.arange(1, n + 1) / 60.0
    phase = np.arange(N_JOINTS) * 0.3
    commanded = 0.4 * np.sin(2 * np.pi * t[:, None] / 4.0 + phase)
    starts = np.arange(0, n, samples_per_cycle)
    return WalkRecord(
        summary=make_summary(method, epochs=epochs),
        t_s=t,
        base_pose=np.zeros((n, 6)),
        commanded=commanded,
        measured=np.roll(commanded, 3, axis=0) * 0.95,
        cycle_start=starts,
        cycle_compute_s=np.full(len(starts), 0.01),
        rpy0=np.zeros(3),
    )


@pytest.fixture
def summary():
    return make_summary


@pytest.fixture
def record():
    return make_record


def markdown_rows(text: str) -> list[list[str]]:
    """The cells of every row of the Markdown tables in ``text`` (separator rows left out)."""
    rows = []
    for line in text.splitlines():
        if line.startswith("|") and not set(line) <= set("|-: "):
            rows.append([cell.strip() for cell in re.split(r"(?<!\\)\|", line)[1:-1]])
    return rows


@pytest.fixture
def has_row():
    """``has_row(text, cells)``: some table row of ``text`` begins with ``cells``."""

    def check(text: str, cells: list[str]) -> bool:
        return any(row[: len(cells)] == cells for row in markdown_rows(text))

    return check
