"""``paperrepro walk`` and its alias ``python -m paperrepro.walk``: one real walk each."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import pytest

from paperrepro.sim.walker import WalkStatus, WalkSummary

KEYS = {f.name for f in fields(WalkSummary)}  # every figure of the walk, in its JSON
CLOCKS = {"T_s", "compute_s", "physics_s", "other_s", "plan_ms_median"}
CLOCKS |= {"T_paced_s", "T_paced_fresh_s"}
WALK = ["method=cm", "start=[0,0]", "goal=[0,-0.25]"]


def _figures(stdout: str) -> dict:
    """The last stdout line's JSON object, its wall-clock fields left out."""
    figures = json.loads(stdout.strip().splitlines()[-1])
    return {k: v for k, v in figures.items() if k not in CLOCKS}


def test_walk_prints_progress_then_json_last_and_the_alias_walks_the_same(
    paperrepro, python_m, tmp_path: Path
) -> None:
    run = paperrepro("walk", *WALK, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    figures = json.loads(run.stdout.strip().splitlines()[-1])
    assert figures["status"] == "reached" and KEYS <= set(figures)
    lines = run.stderr.splitlines()
    assert lines[0] == "walk: method=cm start=[0.0, 0.0] goal=[0.0, -0.25]"
    cycles = [line for line in lines if line.startswith("cycle ")]
    assert len(cycles) == figures["cycles"] and cycles[0].startswith("cycle 1: S = (")
    assert lines[-1] == f"walk: {figures['status']}: {figures['reason']}"
    alias = python_m("paperrepro.walk", *WALK, cwd=tmp_path)
    assert alias.returncode == 0, alias.stderr
    assert _figures(alias.stdout) == _figures(run.stdout)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["method=xx"], "method='xx': expected one of 'cm'"),
        (["goal=[1]"], "goal=[1]: expected a list of 2 items"),
        (["eval.nope=1"], "unknown key 'eval.nope'"),
        (["gui"], "argument 'gui': expected KEY=VALUE"),
        (["method=pm", "epochs=3"], "epochs=3: expected a milestone of train.epochs"),
    ],
)
def test_bad_input_is_one_line_naming_the_command(paperrepro, tmp_path, args, expected) -> None:
    run = paperrepro("walk", *args, cwd=tmp_path)
    assert run.returncode == 2 and run.stdout == ""
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("paperrepro walk: ") and expected in lines[0]


def test_the_alias_names_itself_in_its_error_line(python_m, tmp_path: Path) -> None:
    run = python_m("paperrepro.walk", "method=xx", cwd=tmp_path)
    assert run.returncode == 2
    assert run.stderr.strip().startswith("paperrepro.walk: method='xx': expected one of 'cm'")


def test_pm_with_a_missing_model_is_one_line(python_m, tmp_path: Path) -> None:
    run = python_m("paperrepro.walk", "method=pm", f"models={tmp_path}", cwd=tmp_path)
    assert run.returncode == 2
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("paperrepro.walk: joint 0 (leg1_coxa): no model file ")
    assert "joint0/epochs400/fold0.keras" in last


def test_pm_prints_the_walks_json(python_m, tiny_results: Path) -> None:
    run = python_m(
        "paperrepro.walk",
        "method=pm",
        "profile=tiny",
        "epochs=4",
        f"models={tiny_results / 'models'}",
        "trial=1",
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["method"] == "pm" and summary["epochs"] == 4
    assert summary["status"] in set(WalkStatus) and summary["cycles"] >= 1


def test_help_lists_the_options_and_walks_nothing(paperrepro, python_m) -> None:
    for run in (paperrepro("walk", "-h"), python_m("paperrepro.walk", "--help")):
        assert run.returncode == 0 and run.stderr == ""
        assert run.stdout.startswith("Walk once: ``paperrepro walk method=cm|pm")
        for option in ("method", "start", "goal", "gui", "epochs", "trial", "models"):
            assert f"\n  {option} " in run.stdout
