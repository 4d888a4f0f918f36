"""Tables 5 and 6 from hand-built summaries: means, paper columns, NaN, Markdown, files."""

from __future__ import annotations

import io
import math
import re

import numpy as np
import pandas as pd
import pytest

from paperrepro import paper
from paperrepro.report.tables import (
    finite_stats,
    markdown_table,
    mean_row,
    milestone_matrix,
    summary_values,
    t_ratio,
    table5,
    table5_markdown,
    table6,
    table6_markdown,
    walk_stats,
    walks_markdown,
    write_table,
)


def cell_counts(markdown: str) -> list[int]:
    """The number of cells of every table line (unescaped pipes less one)."""
    lines = [line for line in markdown.splitlines() if line.startswith("|")]
    return [line.replace("\\|", "").count("|") - 1 for line in lines]


@pytest.fixture
def walks(summary):
    cm = [
        summary("cm", 0, D_m=0.08, sim_time_s=28.0, compute_s=4.0),
        summary("cm", 1, D_m=0.10, sim_time_s=32.0, compute_s=6.0, status="time_limit"),
        summary("cm", 2, D_m=0.12, sim_time_s=36.0, compute_s=5.0),
    ]
    pm = [
        summary("pm", i, D_m=d, sim_time_s=s, compute_s=0.1)
        for i, (d, s) in enumerate(
            [(0.05, 16.0), (0.07, 20.0), (0.06, 20.0), (0.09, 24.0), (0.08, 20.0), (0.04, 20.0)]
        )
    ]
    return cm, pm


def test_table5_means_are_the_means_of_the_trials(walks):
    df = table5(*walks)
    assert list(df["trial"]) == [1, 2, 3, "mean", 1, 2, 3, 4, 5, 6, "mean"]
    cm = mean_row(df, "cm")
    assert cm["D_cm"] == pytest.approx(10.0)
    assert cm["T_paced_s"] == pytest.approx((32 + 38 + 41) / 3, abs=1e-4)
    assert cm["status"] == "2/3 reached"
    for method in ("cm", "pm"):
        trials = df[(df["method"] == method) & (df["trial"] != "mean")]
        numeric = ["D_cm", "T_wall_s", "T_paced_s", "compute_s", "sim_time_s", "cycles"]
        mean = mean_row(df, method)[numeric].astype(float)
        np.testing.assert_allclose(mean, trials[numeric].astype(float).mean(), atol=1e-4)
    assert mean_row(df, "pm")["D_cm"] == pytest.approx(6.5)
    assert cm["D_fresh_cm"] == pytest.approx(15.0) and cm["cycles_fresh"] == 6
    assert cm["T_paced_fresh_s"] == pytest.approx(cm["T_paced_s"] - 4.0, abs=1e-4)
    assert (cm["D_along_cm"], cm["D_across_cm"], cm["D_stance_cm"]) == pytest.approx((-10, 0, 10))
    assert set(df["stop_rule"]) == {"algorithm1"}
    assert t_ratio(df, "T_paced_s") == pytest.approx(37.0 / 20.1, abs=1e-3)


def test_table5_holds_the_papers_numbers_beside_ours(walks):
    df = table5(*walks)
    cm = df[(df["method"] == "cm") & (df["trial"] != "mean")]
    pm = df[(df["method"] == "pm") & (df["trial"] != "mean")]
    assert list(cm["paper_D_cm"]) == [9.2522, 1.0878, 10.4994]
    assert list(cm["paper_T_s"]) == [169.756, 273.166, 173.572]
    assert list(pm["paper_D_cm"])[:5] == list(paper.TABLE5_D_CM["pm"])
    assert math.isnan(pm["paper_T_s"].iloc[5])  # a sixth trial has no paper value
    assert mean_row(df, "cm")["paper_T_s"] == 189.782
    assert mean_row(df, "pm")["paper_D_cm"] == 7.1972
    assert set(pm["epochs"]) == {5000} and cm["epochs"].isna().all()


def test_table5_none_becomes_nan_and_means_skip_it(summary):
    cm = [summary("cm", 0, D_m=0.1), summary("cm", 1, D_m=None, sim_time_s=None, status="failed")]
    pm = [summary("pm", 0, D_m=0.05)]
    df = table5(cm, pm)
    assert math.isnan(df.loc[1, "D_cm"]) and math.isnan(df.loc[1, "T_paced_s"])
    assert mean_row(df, "cm")["D_cm"] == pytest.approx(10.0)
    assert mean_row(df, "cm")["T_wall_s"] == pytest.approx(5.0)  # both walls known
    markdown = table5_markdown(df)
    assert "n/a" in markdown


def test_table5_rejects_wrong_or_missing_walks(summary):
    with pytest.raises(ValueError, match="method"):
        table5([summary("pm")], [summary("pm")])
    with pytest.raises(ValueError, match="no cm walks"):
        table5([], [summary("pm")])


def test_table6_takes_the_relative_extremes(summary):
    pm = [
        summary(
            "pm", 0, pitch_rel_max=0.05, pitch_rel_min=-0.02, roll_rel_max=0.01, roll_rel_min=-0.03
        ),
        summary(
            "pm", 1, pitch_rel_max=0.03, pitch_rel_min=-0.04, roll_rel_max=0.02, roll_rel_min=None
        ),
    ]
    df = table6(pm)
    assert list(df["pitch_max"][:2]) == [0.05, 0.03]  # not the absolute 0.54
    assert list(df["roll_min"][:1]) == [-0.03] and math.isnan(df["roll_min"][1])
    extremes = df.iloc[-1]
    assert extremes["trial"] == "extremes"
    assert (extremes["pitch_max"], extremes["pitch_min"]) == (0.05, -0.04)
    assert (extremes["roll_max"], extremes["roll_min"]) == (0.02, -0.03)
    assert list(df["paper_pitch_max"][:2]) == [0.0468, 0.0466]
    assert extremes["paper_roll_min"] == -0.0433 and extremes["paper_pitch_max"] == 0.0554
    with pytest.raises(ValueError, match="method"):
        table6([summary("cm")])


def test_markdown_tables_have_consistent_columns(walks, has_row):
    cm, pm = walks
    for text in (
        table5_markdown(table5(cm, pm)),
        table6_markdown(table6(pm)),
        walks_markdown({"CM": cm, "PM": pm, "none": []}),
    ):
        counts = cell_counts(text)
        assert len(counts) >= 3 and len(set(counts)) == 1, counts
    t5 = table5_markdown(table5(cm, pm))
    assert cell_counts(t5)[0] == 21
    # D and cycles under the walks' rule, then where the fresh rule ends the same walks.
    assert has_row(t5, ["mean", "2/3 reached", "10.0000", "7.0", "15.0000", "6.0"])
    assert "stop rule (algorithm1)" in t5
    assert "paper 2.06" in t5 and f"paced {37.0 / 20.1:.3f}" in t5
    assert has_row(t5, ["6", "n/a", "n/a"])  # PM has a trial CM has not


def test_markdown_table_escapes_and_checks(has_row):
    text = markdown_table(["a", "b"], [["x|y", "1.5"], ["z", "n/a"]])
    assert re.fullmatch(r"\|:-+\|-+:\|", text.splitlines()[1])  # text left, numbers right
    assert has_row(text, ["x\\|y", "1.5"])
    assert cell_counts(text) == [2, 2, 2, 2]
    with pytest.raises(ValueError, match="rows \\[1\\]"):
        markdown_table(["a", "b"], [["1", "2"], ["3"]])


def test_walk_stats_and_milestone_matrix(summary):
    group = [
        summary("pm", 0, D_m=0.1, plan_ms_median=9.0),
        summary("pm", 1, D_m=None, status="fell", plan_ms_median=11.0),
        summary("pm", 2, D_m=0.2, plan_ms_median=None),
    ]
    stats = walk_stats(group)
    assert (stats["walks"], stats["reached"]) == (3, 2)
    assert stats["success"] == pytest.approx(2 / 3)
    assert stats["D_cm"] == pytest.approx(15.0)
    assert stats["plan_ms_median"] == pytest.approx(10.0)
    assert math.isnan(walk_stats([])["D_cm"])
    matrix = milestone_matrix([group, group[:1]], "D_m")
    np.testing.assert_array_equal(matrix, [[0.1, np.nan, 0.2], [0.1, np.nan, np.nan]])


def test_finite_stats_without_warnings():
    values = np.array([[1.0, np.nan, 3.0], [np.nan, np.nan, np.nan]])
    stats = finite_stats(values, axis=1)
    np.testing.assert_array_equal(stats["mean"], [2.0, np.nan])
    np.testing.assert_array_equal(stats["min"], [1.0, np.nan])
    np.testing.assert_array_equal(stats["max"], [3.0, np.nan])
    np.testing.assert_array_equal(stats["count"], [2, 0])
    assert math.isnan(finite_stats(np.zeros(0))["mean"])


def test_write_table_round_trips(walks, tmp_path):
    df = table5(*walks)
    write_table(df, tmp_path / "t" / "table5.csv", "# T5", tmp_path / "t" / "table5.md")
    back = pd.read_csv(io.StringIO((tmp_path / "t" / "table5.csv").read_text()))
    assert list(back.columns) == list(df.columns)
    np.testing.assert_allclose(back["D_cm"], df["D_cm"].astype(float))
    assert (tmp_path / "t" / "table5.md").read_text() == "# T5\n"


def test_table5_shows_t_paced_per_cycle(walks, has_row):
    cm, pm = walks
    df = table5(cm, pm)
    t5 = table5_markdown(df)
    mean = df[(df["method"] == "cm") & (df["trial"] == "mean")].iloc[0]
    per_cycle = f"{mean['T_paced_s'] / mean['cycles']:.4f}"
    header = [c.strip() for c in t5.split("\n\n")[1].splitlines()[0].strip("|").split("|")]
    column = header.index("CM T paced/cycle")
    assert header[column - 1] == "CM T paced" and header[column + 1] == "CM paper D"
    row = next(r for r in t5.splitlines() if r.startswith("| mean"))
    assert [c.strip() for c in row.strip("|").split("|")][column] == per_cycle
    assert "273.166 s" in t5 and "the control period sets" in t5


def test_mse_overall_squares_each_fold() -> None:
    from paperrepro.report.tables import mse_overall

    rmse = np.full((12, 2, 2), 0.1)
    rmse[:, 1] = [[0.1, 0.3]] * 12
    mse, sd = mse_overall(rmse)
    assert mse == pytest.approx([0.01, 0.05]) and sd == pytest.approx([0.0, 0.04])
    with pytest.raises(ValueError, match=r"rmse has shape \(3, 2\)"):
        mse_overall(np.ones((3, 2)))


def test_split_milestones_and_rmse_follow_the_workflows_order() -> None:
    from paperrepro.report.tables import rmse_by_milestone, split_milestones

    walks = [{"i": i} for i in range(6)]
    assert split_milestones(walks, 2) == [walks[:3], walks[3:]]
    with pytest.raises(ValueError, match="6 walks do not split into 4 milestones"):
        split_milestones(walks, 4)
    # joint-major: joint 0 at both milestones, then joint 1, ...
    metrics = [
        {"folds": [{"test_rmse_rad": 10 * j + m + f / 10} for f in range(4)]}
        for j in range(12)
        for m in range(2)
    ]
    rmse = rmse_by_milestone(metrics, 2)
    assert rmse.shape == (12, 2, 4)
    assert rmse[3, 1, 2] == pytest.approx(31.2)


def test_a_misspelt_summary_key_is_an_error_not_a_nan_column(walks, summary) -> None:
    cm, _ = walks
    np.testing.assert_array_equal(summary_values(cm, "D_m"), [0.08, 0.10, 0.12])
    with pytest.raises(ValueError, match=r"^key='D_cm': expected a walk summary field, one of"):
        summary_values(cm, "D_cm")
    with pytest.raises(ValueError, match=r"unknown keys \['d_m'\]"):
        summary("cm", 0, d_m=0.1)


def test_table5_gives_cms_t_under_both_miqp_solvers(walks, summary, has_row):
    cm, pm = walks
    scip = [summary("cm", 0, D_m=0.08, sim_time_s=28.0, compute_s=40.0)]
    df = table5(cm, pm, scip)
    row = mean_row(df, "cm_scip")
    assert row["T_paced_s"] == pytest.approx(68.0) and row["paper_T_s"] == pytest.approx(
        paper.TABLE5_MEAN_T_S["cm"]
    )
    assert t_ratio(df, "T_paced_s", "cm_scip") == pytest.approx(
        68.0 / mean_row(df, "pm")["T_paced_s"]
    )
    text = table5_markdown(df)
    assert "CM's T under both MIQP solvers" in text
    # Trial 1 under both solvers: the enumeration's 32 s paced beside SCIP's 68 s.
    cells = ["1", "8.0000", "7.0", "32.0000", "500.0", "8.0000", "7.0", "68.0000", "500.0"]
    assert has_row(text, cells), text
    assert "CM under SCIP: not walked" in table5_markdown(table5(cm, pm))


def test_saturation_milestone_is_where_the_curve_stays_within_the_band():
    from paperrepro.report.tables import saturation_milestone

    epochs = [100, 500, 1000, 2500, 5000, 7500, 10000]
    # The paper1 run's means: 500 is 11% above the least, 1000 on are within 4%.
    means = [0.02606, 0.02059, 0.01894, 0.01851, 0.01919, 0.01919, 0.01879]
    assert saturation_milestone(epochs, means) == 1000
    assert saturation_milestone(epochs, means, rel=0.15) == 500
    # A rise out of the band at 7500 leaves only the last milestone in it: no saturation shown.
    assert saturation_milestone(epochs, [*means[:5], 0.01990, 0.01879]) is None
    assert saturation_milestone(epochs, [*means[:6], 0.0200]) is None  # out of it at the end
    assert saturation_milestone([10, 25, 50, 100], [0.08, 0.05, 0.035, 0.03]) is None  # falling
    assert saturation_milestone([10, 25, 50], [0.03, 0.03, 0.03]) == 10  # flat from the start
    with pytest.raises(ValueError, match="expected one finite value per milestone"):
        saturation_milestone([10, 25], [0.03, float("nan")])
