"""tools/compare_results.py: what it must tell apart (computed values) and what not (clocks)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "compare_results.py"
spec = importlib.util.spec_from_file_location("compare_results", TOOL)
compare_results = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_results)


def write_outputs(root: Path, *, d_m: float, wall_s: float, line_d: str, line_t: str) -> None:
    (root / "runs").mkdir(parents=True)
    summary = json.dumps({"D_m": d_m, "T_s": wall_s, "status": "reached"})
    arrays = {"S": np.array([1.0, d_m]), "plan_s": np.array([wall_s])}
    np.savez(root / "runs" / "0.npz", summary=np.array(summary), **arrays)
    metrics = {"folds": [{"test_rmse_rad": 0.1}], "wall_seconds": wall_s}
    (root / "metrics.json").write_text(json.dumps(metrics))
    (root / "report.md").write_text(f"# report\n{line_d}\n{line_t}\n")
    (root / "table.csv").write_text(f"trial,D_cm,T_wall_s\n1,{d_m},{wall_s}\n")


def test_identical_but_for_the_clocks(tmp_path: Path) -> None:
    write_outputs(tmp_path / "a", d_m=0.1, wall_s=1.0, line_d="D 10 cm", line_t="T wall 1 s")
    write_outputs(tmp_path / "b", d_m=0.1, wall_s=2.5, line_d="D 10 cm", line_t="T wall 2.5 s")
    problems, counts = compare_results.compare(tmp_path / "a", tmp_path / "b")
    assert problems == []
    assert counts[".npz"] == counts[".json"] == counts[".md"] == counts[".csv"] == 1


@pytest.mark.parametrize(
    ("changed", "where"),
    [
        ({"d_m": 0.2}, "runs/0.npz"),
        ({"line_d": "D 11 cm"}, "report.md"),
    ],
)
def test_a_computed_value_that_changed_is_a_difference(tmp_path: Path, changed, where) -> None:
    base = {"d_m": 0.1, "wall_s": 1.0, "line_d": "D 10 cm", "line_t": "T wall 1 s"}
    write_outputs(tmp_path / "a", **base)
    write_outputs(tmp_path / "b", **{**base, **changed})
    problems, _ = compare_results.compare(tmp_path / "a", tmp_path / "b")
    assert problems and all(p.startswith(where) or "csv" in p for p in problems)
    assert compare_results.main([str(tmp_path / "a"), str(tmp_path / "b")]) == 1


def test_a_missing_output_is_a_difference(tmp_path: Path) -> None:
    base = {"d_m": 0.1, "wall_s": 1.0, "line_d": "D", "line_t": "T"}
    write_outputs(tmp_path / "a", **base)
    write_outputs(tmp_path / "b", **base)
    (tmp_path / "b" / "metrics.json").unlink()
    problems, _ = compare_results.compare(tmp_path / "a", tmp_path / "b")
    assert problems == ["metrics.json: missing from new"]


def test_markdown_tables_compare_by_cells_not_padding(tmp_path: Path) -> None:
    tables = {
        "a": "| x | D |\n|---|---:|\n| 1 | 2.5 |\n",
        "b": "| x   |   D |\n|:----|----:|\n| 1   | 2.5 |\n",
    }
    for name, table in tables.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "t.md").write_text(table)
    assert compare_results.compare(tmp_path / "a", tmp_path / "b")[0] == []
    (tmp_path / "b" / "t.md").write_text("| x   |   D |\n|:----|----:|\n| 1   | 2.6 |\n")
    assert compare_results.compare(tmp_path / "a", tmp_path / "b")[0] != []


def test_a_table_column_headed_by_a_time_is_left_out(tmp_path: Path) -> None:
    for name, wall in (("a", "0.16"), ("b", "0.13")):
        (tmp_path / name).mkdir()
        text = f"| trial | D | T wall |\n|---|---:|---:|\n| 1 | 14.8 | {wall} |\n"
        (tmp_path / name / "t.md").write_text(text)
    assert compare_results.compare(tmp_path / "a", tmp_path / "b")[0] == []
    (tmp_path / "b" / "t.md").write_text(
        "| trial | D | T wall |\n|---|---:|---:|\n| 1 | 9.0 | 0.13 |\n"
    )
    assert compare_results.compare(tmp_path / "a", tmp_path / "b")[0] != []
