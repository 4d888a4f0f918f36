"""The report: the verdict rule, the comparison rows and what the page must contain."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from paperrepro import paper
from paperrepro.report.report import (
    Comparison,
    FigureLinks,
    ReportInputs,
    best_milestone,
    build_report,
    comparisons,
    judge,
    tied_milestones,
    tolerance_statement,
    verdict,
    write_report,
)
from paperrepro.report.tables import table5, table6

FIGURES = FigureLinks(
    fig3="figures/fig3.png",
    fig6="figures/fig6.png",
    fig7="figures/fig7.png",
    fig8="figures/fig8.png",
    fig9="figures/fig9.png",
    gif="figures/walk.gif",
)


@pytest.mark.parametrize(
    ("ours", "paper_value", "expected"),
    [
        (12.0, 8.0, "match"),  # at the upper boundary
        (4.0, 8.0, "match"),  # at the lower boundary
        (12.0001, 8.0, "differs"),
        (3.9999, 8.0, "differs"),
        (7.9738 * 1.5, 7.9738, "match"),  # the boundary through floating-point rounding
        (-0.06, -0.04, "match"),  # negative paper values: |paper| sets the bound
        (-0.0601, -0.04, "differs"),
        (None, 8.0, "n/a"),
        (math.nan, 8.0, "n/a"),
        (math.inf, 8.0, "n/a"),
    ],
)
def test_verdict(ours, paper_value, expected):
    assert verdict(ours, paper_value, 0.5) == expected


def test_judge_rules():
    assert judge(Comparison("e", 5000, 5000, rule="exact"), 0.5) == "match"
    assert judge(Comparison("e", 5000, 2500, rule="exact"), 0.5) == "differs"  # 50%, still not
    assert judge(Comparison("e", 5000, None, rule="exact"), 0.5) == "n/a"
    assert judge(Comparison("w", 189.782, 20.0, rule="reference"), 0.5) == "not judged"
    assert judge(Comparison("d", 10.0, 10.0), 0.0) == "match"


def test_best_milestone_skips_nan():
    values = np.array([[0.1, 0.12], [np.nan, 0.05], [np.nan, np.nan]])
    assert best_milestone([100, 500, 1000], values) == (500, 0.05)
    assert best_milestone([100], np.full((1, 3), np.nan)) == (None, None)


def test_best_milestone_by_another_quantity_with_ties():
    # The least of `by` decides; the value returned is `values`' mean there.
    values = np.array([[9.0, 9.2], [8.0, 8.2], [7.0, 7.2]])
    by = np.array([[3.0, 3.0], [2.0, 2.0], [2.0, 2.0 + 6e-5]])  # means 3, 2 and 2.00003
    assert best_milestone([100, 500, 1000], values, by=by) == (500, pytest.approx(8.1))
    # Within the tie the fewest epochs win, whatever the order of the milestones.
    assert tied_milestones([1000, 500, 100], by[::-1], tie=5e-5) == [500, 1000]
    assert best_milestone([1000, 500, 100], values[::-1], by=by[::-1], tie=5e-5) == (
        500,
        pytest.approx(8.1),
    )
    # Outside the tie the least alone.
    assert tied_milestones([100, 500, 1000], by, tie=1e-5) == [500]
    assert tied_milestones([100], np.full((1, 2), np.nan)) == []


def test_fig8_best_epochs_are_decided_by_the_simulated_time(inputs, summary):
    # 200 and 5000 epochs walk the same simulated time; 5000's inference took less on the
    # clock, so its T paced is the least, but the clock does not decide: the fewest epochs do.
    pm_walks = [
        [summary("pm", i, epochs=e, sim_time_s=s, compute_s=c) for i in range(3)]
        for e, s, c in ((50, 40.0, 0.1), (200, 24.0, 0.3), (5000, 24.0, 0.1))
    ]
    rows = rows_by_quantity(dataclasses.replace(inputs, pm_walks=pm_walks))
    best = rows["Fig. 8: best epochs (least mean T paced, its simulated time deciding)"]
    assert best.ours == 200
    assert "tied in simulated time: 200, 5000" in best.note
    assert rows["Fig. 8: mean T paced at the best epochs (s)"].ours == pytest.approx(24.3)
    # Without the tie the note says nothing of one.
    pm_walks[2] = [summary("pm", i, epochs=5000, sim_time_s=20.0) for i in range(3)]
    best = rows_by_quantity(dataclasses.replace(inputs, pm_walks=pm_walks))[
        "Fig. 8: best epochs (least mean T paced, its simulated time deciding)"
    ]
    assert best.ours == 5000 and "tied" not in best.note


@pytest.fixture
def inputs(summary):
    epochs = (50, 200, 5000)
    cm = [
        summary("cm", i, D_m=d, sim_time_s=28.0, compute_s=4.0)
        for i, d in enumerate([0.08, 0.10, 0.12])
    ]
    pm_walks = [
        [summary("pm", i, epochs=e, D_m=d, sim_time_s=s, compute_s=0.1) for i in range(3)]
        for e, d, s in ((50, 0.20, 40.0), (200, 0.06, 24.0), (5000, 0.07, 30.0))
    ]
    rmse = np.full((12, 3, 4), 0.01)
    rmse[:, -1] = 0.006
    heldout_cm = [summary("cm", i, plan_ms_median=500.0) for i in range(3)]
    heldout_pm = [
        summary("pm", 0, plan_ms_median=9.0),
        summary("pm", 1, plan_ms_median=10.0),
        summary("pm", 2, status="fell", plan_ms_median=11.0),
    ]
    return ReportInputs(
        exp="tiny",
        profile="tiny",
        relative_tolerance=0.5,
        dataset={
            "runs": 200,
            "runs_by_status": {"reached": 200},
            "iterations": 5164,
            "cycles_kept": 1291,
            "cycles_dropped": 0,
            "paper": {"runs": 400, "cycles": 2508},
        },
        epochs=epochs,
        rmse=rmse,
        table5=table5(cm, pm_walks[2]),
        table6=table6(pm_walks[2]),
        pm_walks=pm_walks,
        cm_walks=cm,
        heldout_cm=heldout_cm,
        heldout_pm=heldout_pm,
        table5_epochs=5000,
        figures=FIGURES,
        decisions_link="../../docs/decisions.md",
    )


def rows_by_quantity(inputs) -> dict[str, Comparison]:
    return {row.quantity: row for row in comparisons(inputs)}


def test_comparisons_take_our_numbers(inputs):
    rows = rows_by_quantity(inputs)
    assert rows["Dataset: cycles"].ours == 1291
    assert rows["Table 5: CM mean D (cm)"].ours == pytest.approx(10.0)
    assert rows["Table 5: CM mean T, paced (s)"].ours == pytest.approx(32.0)
    assert rows["Table 5: PM mean T, paced (s)"].ours == pytest.approx(30.1)
    assert rows["Table 5: CM/PM ratio of mean T, paced"].ours == pytest.approx(32.0 / 30.1)
    assert rows["Table 6: pitch max, largest of the trials (rad)"].ours == 0.044
    assert rows["Fig. 7: best epochs (least mean D)"].ours == 200
    assert rows["Fig. 7: mean D at the best epochs (cm)"].ours == pytest.approx(6.0)
    assert rows["Fig. 8: mean T paced at the best epochs (s)"].ours == pytest.approx(24.1)
    verdicts = {q: judge(r, 0.5) for q, r in rows.items()}
    assert verdicts["Table 5: CM mean D (cm)"] == "match"  # 10.0 vs 7.9738
    assert verdicts["Table 5: CM mean T, paced (s)"] == "differs"  # 32 vs 189.782
    assert verdicts["Table 5: CM mean T, wall (s)"] == "not judged"
    # The fresh stop rule's end of the same walks: shown, not judged.
    assert rows["Table 5: CM mean D, fresh rule (cm)"].ours == pytest.approx(15.0)
    assert rows["Table 5: PM mean T paced, fresh rule (s)"].ours == pytest.approx(26.1)
    assert verdicts["Table 5: CM mean D, fresh rule (cm)"] == "not judged"
    assert "stop rule algorithm1" in rows["Table 5: CM mean D (cm)"].note
    assert verdicts["Fig. 7: best epochs (least mean D)"] == "differs"
    assert verdicts["Dataset: cycles"] == "match"  # 1291 vs 2508: within 50%


MSE_READING = "Fig. 6: held-out MSE at saturation (rad², reading 'MSE 0.005 rad²')"
MSE_READING_RMSE = "Fig. 6: held-out RMSE at saturation (rad, reading 'MSE 0.005 rad²')"
RMSE_READING = "Fig. 6: held-out RMSE at saturation (rad, reading 'RMSE 0.005 rad')"


def test_fig6_is_judged_under_both_readings(inputs):
    # Folds of RMSE 0.05 and 0.09 rad: mean RMSE 0.07 rad, mean MSE 0.0053 rad^2 (not 0.07^2).
    rmse = np.full((12, 3, 4), 0.01)
    rmse[:, -1] = [0.05, 0.09, 0.05, 0.09]
    rows = rows_by_quantity(dataclasses.replace(inputs, rmse=rmse))
    mse, mse_rmse, root = rows[MSE_READING], rows[MSE_READING_RMSE], rows[RMSE_READING]
    assert (mse.paper, mse.ours) == (0.005, pytest.approx((0.05**2 + 0.09**2) / 2))
    assert (mse_rmse.paper, mse_rmse.ours) == (pytest.approx(0.0707107), pytest.approx(0.07))
    assert (root.paper, root.ours) == (0.005, pytest.approx(0.07))
    verdicts = [judge(r, 0.1) for r in (mse, mse_rmse, root)]
    assert verdicts == ["match", "not judged", "differs"]
    # Models at an RMSE of 0.005 rad match the root reading and differ from the MSE one.
    close = rows_by_quantity(dataclasses.replace(inputs, rmse=np.full((12, 3, 4), 0.005)))
    assert [judge(close[q], 0.1) for q in (MSE_READING, RMSE_READING)] == ["differs", "match"]


def test_report_states_our_assumptions_and_the_papers_conflicts(inputs, has_row):
    text = build_report(inputs)
    assert "our assumption is a walk timed at real time" in text
    assert "measured in Gazebo" not in text
    assert "CM trial 2 took 273.166 s, over its own 250 s limit" in text
    assert "relative to the settled orientation the walk starts from is our choice" in text
    assert "text quotes pitch -0.0308..0.0554 and roll -0.0433..0.0242 rad" in text
    assert "table (extremes pitch -0.0356..0.0554, roll -0.0433..0.026 rad)" in text
    # Training: MSE and RMSE per milestone, and both readings spelt out.
    assert has_row(text, ["5000", "0.000036", "0.000000", "0.00600", "0.00000"])
    assert "an MSE of 0.005 rad² (RMSE 0.0707 rad)" in text
    assert "an RMSE of 0.005 rad (MSE 2.5e-05 rad²)" in text


def test_best_epochs_are_not_judged_without_the_papers_milestone(inputs):
    fewer = dataclasses.replace(
        inputs,
        epochs=(50, 200),
        rmse=inputs.rmse[:, :2],
        pm_walks=inputs.pm_walks[:2],
        table5_epochs=200,
    )
    row = rows_by_quantity(fewer)["Fig. 7: best epochs (least mean D)"]
    assert (row.rule, judge(row, 0.5)) == ("reference", "not judged")
    assert "5000 not among them" in row.note


def test_inputs_are_checked(inputs):
    with pytest.raises(ValueError, match=r"rmse has shape \(12, 2, 4\): expected \(12, 3, folds\)"):
        dataclasses.replace(inputs, rmse=inputs.rmse[:, :2])
    with pytest.raises(ValueError, match="table5_epochs 100"):
        dataclasses.replace(inputs, table5_epochs=100)


def test_report_contains_the_papers_numbers_rule_and_links(inputs, tmp_path, has_row):
    text = build_report(inputs)
    assert tolerance_statement(0.5) in text
    assert "`|ours - paper| <= 0.5 * |paper|`" in text
    for value in (*paper.TABLE5_MEAN_D_CM.values(), *paper.TABLE5_MEAN_T_S.values()):
        assert f"{value:g}" in text, value
    for value in ("2508", "0.005", "2.06", "7.197", "91.986", "0.0554", "-0.0433"):
        assert value in text, value
    for link in dataclasses.astuple(FIGURES):
        assert f"]({link})" in text, link
    assert "](../../docs/decisions.md)" in text
    # Table 5 and 6 embedded, with the comparison table's verdicts.
    assert has_row(text, ["mean", "3/3 reached", "10.0000"])
    assert has_row(text, ["extremes"])
    assert "**Algorithm 1's stop rule.** The walks stop by `algorithm1`." in text
    assert "CM D 10.00 cm after 7.0 cycles, T paced 32.0 s (fresh: D 15.00 cm, 6.0 cycles" in text
    assert has_row(text, ["Table 5: CM mean D (cm)", "7.9738", "10", "+2.026 (x1.25)", "match"])
    # Held-out: success rate and compute ratio.
    assert has_row(text, ["PM 5000 epochs", "3", "2 (67%)"])
    assert "CM/PM = 50.0" in text
    path = tmp_path / "report.md"
    write_report(path, text)
    assert path.read_text() == text


def test_fresh_walks_have_no_second_reading(inputs, summary):
    def fresh(walks):
        return [dataclasses.replace(w, stop_rule="fresh") for w in walks]

    walks = dataclasses.replace(inputs, table5=table5(fresh(inputs.cm_walks), inputs.pm_walks[2]))
    rows = rows_by_quantity(walks)
    assert "Table 5: CM mean D, fresh rule (cm)" not in rows
    assert "Table 5: PM mean D, fresh rule (cm)" in rows
    assert "The walks stop by `algorithm1+fresh`." in build_report(walks)


def test_report_with_failed_walks(inputs, summary, has_row):
    failed = [
        summary(
            "pm", i, D_m=None, sim_time_s=None, compute_s=None, status="failed", plan_ms_median=None
        )
        for i in range(3)
    ]
    worse = dataclasses.replace(
        inputs,
        pm_walks=[failed, failed, failed],
        table5=table5(inputs.cm_walks, failed),
        table6=table6(failed),
        heldout_pm=failed,
    )
    text = build_report(worse)
    rows = rows_by_quantity(worse)
    assert judge(rows["Table 5: PM mean D (cm)"], 0.5) == "n/a"
    assert judge(rows["Fig. 7: best epochs (least mean D)"], 0.5) == "n/a"
    assert has_row(text, ["Table 5: PM mean D (cm)", "7.1972", "n/a", "n/a", "n/a"])
    assert "CM/PM = n/a" in text


def test_report_gives_the_learnability_floor_and_the_miqps_assignments(inputs, has_row):
    assert "Learnability floor: not measured" in build_report(inputs)
    assignments = {f"stride 0.100 m, shift {s}": 10 for s in range(15, 22)} | {"x": 30}
    dataset = {
        **inputs.dataset,
        "floor_rmse_rad": 0.0981,
        "floor_first_rmse_rad": 0.127,
        "floor_later_rmse_rad": 0.0912,
        "floor_mean_trajectory_rmse_rad": 0.218,
        "floor_neighbours": 5,
        "floor_by_leg_order_rmse_rad": {"legs 1-2-4-3": 0.05, "legs 4-1-3-2": 0.2},
        "cycles_by_leg_order": {"legs 1-2-4-3": 60, "legs 4-1-3-2": 40},
        "assignments": assignments,
    }
    text = build_report(dataclasses.replace(inputs, dataset=dataset))
    assert "5-nearest-neighbour" in text and "RMSE of 0.0981 rad (first cycles 0.1270" in text
    assert "asked directly" not in text  # a summary without near pairs
    pairs = {
        "floor_pair_radius_m": 0.01,
        "floor_pairs": 57,
        "floor_pairs_rmse_rad": 0.0312,
        "floor_pairs_same_order": 55,
        "floor_pairs_same_order_rmse_rad": 0.0035,
    }
    text = build_report(dataclasses.replace(inputs, dataset=dataset | pairs))
    assert (
        "over the 57 pairs of cycles of different runs whose G - S lie within 1 cm of each "
        "other, the targets' difference over sqrt(2) (their spread at one input) has an RMSE "
        "of 0.0312 rad, and 0.0035 rad over the 55 pairs of the same leg order." in text
    )
    assert has_row(text, ["legs 4-1-3-2", "40", "0.2000"])
    assert "8 distinct over 100 cycles; the most frequent, x, in 30.0%" in text
    assert has_row(text, ["x", "30", "30.0"])
    assert has_row(text, ["stride 0.100 m, shift 15", "10", "10.0"])
    assert has_row(text, ["3 others", "30", "30.0"])
    assert "chosen from the" not in text  # a summary from before the decision was recorded
    assert "goal headings" not in text  # nor the headings' arc
    arc = {"goal_headings_deg": {"from": -134.81, "to": -45.24, "span": 89.57}}
    assert (
        "The runs' goal headings (S -> G at each run's start) span 89.6 deg, counterclockwise "
        "from -134.8 to -45.2 deg (the paper's walk: -90 deg)"
        in build_report(dataclasses.replace(inputs, dataset=dataset | arc))
    )
    decided = {"cycles_by_decision": {"measured": 3, "nominal": 97}}
    text = build_report(dataclasses.replace(inputs, dataset=dataset | decided))
    assert (
        "The assignments were chosen from the measured state in 3 cycles, the nominal state "
        "in 97 cycles (`planner.miqp.decide_from`)." in text
    )


def test_report_names_the_code_it_was_made_by(inputs, tmp_path):
    import subprocess

    from paperrepro.io import source_commit

    sha = "0123456789abcdef0123456789abcdef01234567"
    made = build_report(dataclasses.replace(inputs, source=f"commit {sha}"))
    assert f"Made by this repository's code at commit {sha}." in made
    assert "Made by" not in build_report(inputs)  # no source given, no line
    assert source_commit(tmp_path) == "no git commit"
    repo = tmp_path / "repo"
    repo.mkdir()
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (repo / "a.txt").write_text("a")
    subprocess.run([*git, "add", "a.txt"], check=True)
    subprocess.run([*git, "commit", "-qm", "a"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    assert source_commit(repo) == f"commit {head.strip()}"
    (repo / "a.txt").write_text("b")
    assert source_commit(repo) == f"commit {head.strip()}, with uncommitted changes"


def test_the_saturation_milestone_is_judged_against_the_papers(inputs):
    # Milestones 50, 200 and 5000 (the paper's): RMSE falls to 200 and stays there.
    assert inputs.epochs == (50, 200, 5000)
    rmse = np.full((12, 3, 4), 0.02)
    rmse[:, 0] = 0.04
    row = rows_by_quantity(dataclasses.replace(inputs, rmse=rmse))[
        "Fig. 6: epochs from which held-out RMSE saturates"
    ]
    assert (row.paper, row.ours, row.rule) == (5000, 200, "exact")
    assert judge(row, 0.5) == "differs"
    text = build_report(dataclasses.replace(inputs, rmse=rmse))
    assert "Held-out RMSE saturates from 200 epochs on" in text
    falling = np.linspace(0.05, 0.02, len(inputs.epochs))[None, :, None] * np.ones((12, 1, 4))
    row = rows_by_quantity(dataclasses.replace(inputs, rmse=falling))[
        "Fig. 6: epochs from which held-out RMSE saturates"
    ]
    assert row.ours is None and judge(row, 0.5) == "n/a"
    assert "no saturation by the last milestone" in build_report(
        dataclasses.replace(inputs, rmse=falling)
    )
