"""``paperrepro campaign``: seeded pairs walked in parallel worlds, one line per walk."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from paperrepro.apps.campaign import run_pairs, summarise
from paperrepro.experiments.pairs import random_pairs


def test_two_walks_in_two_worlds_one_line_each_and_the_summary_last(
    paperrepro, tmp_path: Path
) -> None:
    args = ["pairs=2", "seed=1", "max_distance=0.4", "processes=2"]
    run = paperrepro("campaign", *args, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["walks"] == 2 and summary["reached"] == 2
    assert summary["cop_inside_fraction_min"] >= 0.99
    assert summary["min_distance"] == 0.2 and summary["max_distance"] == 0.4  # metres
    lines = run.stderr.splitlines()  # the workers' per-cycle lines stay out
    assert [line[:15] for line in lines] == ["  0 reached    ", "  1 reached    "]
    walks = run_pairs([], random_pairs(2, 1, 0.2, 0.4), processes=1)  # in this process
    assert {k: v for k, v in summarise(walks).items() if k.startswith("cop")} == {
        k: v for k, v in summary.items() if k.startswith("cop")
    }


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["pairs=x"], "pairs='x': expected an integer"),
        (["pairs=0"], "pairs=0: expected an integer in [1, 100000]"),
        (["min_cm=20"], "unknown key 'min_cm'"),
        (
            ["min_distance=0.5", "max_distance=0.3"],
            "min_distance=0.5: expected at most max_distance=0.3",
        ),
        (["seed"], "argument 'seed': expected KEY=VALUE"),
    ],
)
def test_bad_input_is_one_line_before_any_walk(paperrepro, tmp_path, args, expected) -> None:
    run = paperrepro("campaign", *args, cwd=tmp_path)
    assert run.returncode == 2 and run.stdout == ""
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("paperrepro campaign: "), run.stderr
    assert expected in lines[0]


def test_help_lists_the_options_in_metres(paperrepro) -> None:
    run = paperrepro("campaign", "-h")
    assert run.returncode == 0 and run.stderr == ""
    assert "  min_distance  smallest start-goal distance (m) (default 0.2)" in run.stdout
