"""The reproduction report: every number the paper reports beside ours, with a verdict.

:func:`build_report` turns a :class:`ReportInputs` (tables, walk summaries, training RMSE and
the relative links of the figures) into one Markdown page; it reads and writes nothing.
:func:`write_report` writes the page atomically.

A reproduced number *matches* when ``|ours - paper| <= tolerance * |paper|``; an epoch
milestone matches only when equal. Times: the paper does not say how its T was measured; we
read it as a walk timed at real time (our assumption), so our comparable is ``T_paced_s``
(simulated time plus planning or inference time); the wall time of our walk (faster than real
time) is shown for reference and not judged. Fig. 6's "0.005 radians^2" is judged under both
of its readings, an MSE of 0.005 rad^2 and an RMSE of 0.005 rad.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd

from paperrepro import paper
from paperrepro.io import write_text
from paperrepro.report.tables import (
    MISSING,
    SATURATION_REL,
    Summary,
    extremes_row,
    finite_stats,
    fmt,
    markdown_table,
    mean_row,
    milestone_matrix,
    mse_overall,
    rmse_overall,
    saturation_milestone,
    t_ratio,
    table5_markdown,
    table6_markdown,
    walk_stats,
    walks_markdown,
)
from paperrepro.robot.model import N_JOINTS

Rule = Literal["tolerance", "exact", "reference"]
MATCH, DIFFERS, UNKNOWN, NOT_JUDGED = "match", "differs", "n/a", "not judged"


@dataclass(frozen=True)
class FigureLinks:
    """Paths of the figures relative to the report's folder (Markdown image links)."""

    fig3: str
    fig6: str
    fig7: str
    fig8: str
    fig9: str
    gif: str


@dataclass(frozen=True, eq=False)
class ReportInputs:
    """What the report is built from.

    ``epochs (milestones,)`` are the training milestones, in order; ``rmse (12, milestones,
    folds)`` the held-out RMSE (rad) per joint, milestone and fold; ``pm_walks[m]`` the PM
    trial summaries at ``epochs[m]`` and ``cm_walks`` the CM trials (the walks of Figures 7-8);
    ``table5`` and ``table6`` the :func:`~paperrepro.report.tables.table5` and
    :func:`~paperrepro.report.tables.table6` of the CM trials and the PM trials at
    ``table5_epochs``; ``heldout_cm`` and ``heldout_pm`` the summaries of the held-out walks;
    ``dataset`` the dataset summary (runs, runs_by_status, iterations, cycles_kept,
    cycles_dropped); ``decisions_link`` the relative link to ``docs/decisions.md``.
    """

    exp: str
    profile: str
    relative_tolerance: float
    dataset: Mapping[str, Any]
    epochs: Sequence[int]
    rmse: np.ndarray
    table5: pd.DataFrame
    table6: pd.DataFrame
    pm_walks: Sequence[Sequence[Summary]]
    cm_walks: Sequence[Summary]
    heldout_cm: Sequence[Summary]
    heldout_pm: Sequence[Summary]
    table5_epochs: int
    figures: FigureLinks
    decisions_link: str
    source: str = ""  # the code that made it, e.g. "commit <sha>" (io.source_commit)

    def __post_init__(self) -> None:
        m = len(self.epochs)
        shape = np.shape(self.rmse)
        if len(shape) != 3 or shape[:2] != (N_JOINTS, m):
            raise ValueError(f"rmse has shape {shape}: expected ({N_JOINTS}, {m}, folds)")
        if len(self.pm_walks) != m:
            raise ValueError(f"pm_walks has {len(self.pm_walks)} milestones: expected {m}")
        if self.table5_epochs not in self.epochs:
            raise ValueError(f"table5_epochs {self.table5_epochs} is not a milestone {self.epochs}")
        if not self.relative_tolerance >= 0:
            raise ValueError(f"relative_tolerance {self.relative_tolerance}: expected >= 0")


@dataclass(frozen=True)
class Comparison:
    """One reported number: the paper's, ours (None when we have none) and how it is judged.

    ``rule``: ``tolerance`` (the relative-tolerance rule), ``exact`` (an epoch milestone) or
    ``reference`` (shown beside the paper's number, not judged).
    """

    quantity: str
    paper: float
    ours: float | None
    note: str = ""
    rule: Rule = "tolerance"


def _missing(value: float | None) -> bool:
    return value is None or not math.isfinite(value)


def verdict(ours: float | None, paper_value: float, tolerance: float) -> str:
    """``match`` when ``|ours - paper| <= tolerance * |paper|``, else ``differs``; ``n/a``
    when ours is None or not finite. The boundary counts as a match, up to rounding."""
    if _missing(ours):
        return UNKNOWN
    bound = tolerance * abs(paper_value)
    gap = abs(ours - paper_value)
    return MATCH if gap <= bound or math.isclose(gap, bound, rel_tol=1e-9) else DIFFERS


def judge(row: Comparison, tolerance: float) -> str:
    """The verdict of one row under its rule."""
    if row.rule == "reference":
        return NOT_JUDGED
    if row.rule == "exact":
        return UNKNOWN if _missing(row.ours) else (MATCH if row.ours == row.paper else DIFFERS)
    return verdict(row.ours, row.paper, tolerance)


def tolerance_statement(tolerance: float) -> str:
    """The report's rule for a match, in one paragraph."""
    return (
        f"**Tolerance.** A reproduced number matches when "
        f"`|ours - paper| <= {tolerance:g} * |paper|` (relative tolerance {tolerance:g}); "
        "otherwise it differs. An epoch milestone matches only when it is the same. The "
        "paper does not say how it measured T (it calls it time, running time and "
        "computational time); our assumption is a walk timed at real time, so we compare our "
        "T paced (simulated time plus planning or inference time, the walk at real-time "
        "pacing with the robot waiting for each plan) and show our wall time, not judged, "
        "beside it."
    )


def _num(value: float | None) -> str:
    return MISSING if _missing(value) else f"{value:.6g}"


def _difference(row: Comparison) -> str:
    if _missing(row.ours):
        return MISSING
    if row.rule == "exact":
        return "same" if row.ours == row.paper else f"x{row.ours / row.paper:.3g}"
    ratio = f" (x{row.ours / row.paper:.3g})" if row.paper else ""
    return f"{row.ours - row.paper:+.4g}{ratio}"


def comparison_markdown(rows: Sequence[Comparison], tolerance: float) -> str:
    """The comparison table: quantity, paper, ours, difference (ratio), verdict, note."""
    header = ["quantity", "paper", "ours", "ours - paper (ratio)", "verdict", "note"]
    cells = [
        [r.quantity, _num(r.paper), _num(r.ours), _difference(r), judge(r, tolerance), r.note]
        for r in rows
    ]
    return markdown_table(header, cells)


# The walks' records hold times to 0.1 ms (WalkSummary): two milestones whose mean simulated
# times lie within half of that tie.
TIE_S = 5e-5


def best_milestone(
    epochs: Sequence[int], values: np.ndarray, by: np.ndarray | None = None, tie: float = 0.0
) -> tuple[int | None, float | None]:
    """The milestone with the least mean over trials of ``by (milestones, trials)``
    (``values`` where not given), and the mean of ``values`` there (NaN skipped); of the
    milestones within ``tie`` of the least (:func:`tied_milestones`), the fewest epochs.
    ``(None, None)`` when no milestone has a finite value."""
    tied = tied_milestones(epochs, values if by is None else by, tie)
    if not tied:
        return None, None
    best = list(epochs).index(tied[0])
    return tied[0], float(finite_stats(values, axis=1)["mean"][best])


def tied_milestones(epochs: Sequence[int], values: np.ndarray, tie: float = 0.0) -> list[int]:
    """The milestones whose mean over trials of ``values (milestones, trials)`` lies within
    ``tie`` of the least (NaN skipped), fewest epochs first; empty when none is finite."""
    means = finite_stats(values, axis=1)["mean"]
    finite = np.isfinite(means)
    if not finite.any():
        return []
    least = means[finite].min()
    return sorted(
        int(e) for e, m, f in zip(epochs, means, finite, strict=True) if f and m - least <= tie
    )


def _float(value: Any) -> float | None:
    return None if value is None or pd.isna(value) else float(value)


WALL_NOTE = "wall clock of our walk, physics not paced to real time; not the paper's measure"


def _table5_means(method: str, mean: pd.Series, note: str) -> list[Comparison]:
    """Table 5's mean D and T of one method under the walks' stop rule: D and T paced judged,
    T wall for reference; then, not judged, D and T paced where the fresh rule ends the same
    walks (only when the walks stopped by another rule)."""
    name = f"Table 5: {method.upper()} mean"
    d_cm, t_s = paper.TABLE5_MEAN_D_CM[method], paper.TABLE5_MEAN_T_S[method]
    rule = str(mean["stop_rule"])
    note = f"{note}, stop rule {rule}"
    rows = [
        Comparison(f"{name} D (cm)", d_cm, _float(mean["D_cm"]), note),
        Comparison(f"{name} T, paced (s)", t_s, _float(mean["T_paced_s"]), note),
        Comparison(f"{name} T, wall (s)", t_s, _float(mean["T_wall_s"]), WALL_NOTE, "reference"),
    ]
    if rule != "fresh":
        fresh = f"the same walks ended by the fresh stop rule, {mean['cycles_fresh']:.1f} cycles"
        rows += [
            Comparison(
                f"{name} D, fresh rule (cm)", d_cm, _float(mean["D_fresh_cm"]), fresh, "reference"
            ),
            Comparison(
                f"{name} T paced, fresh rule (s)",
                t_s,
                _float(mean["T_paced_fresh_s"]),
                fresh,
                "reference",
            ),
        ]
    return rows


def _stop_rule_paragraph(table5: pd.DataFrame) -> str:
    """What the stop rule does to Table 5: mean D, cycles and T paced under each reading."""
    parts = []
    for method in ("cm", "pm"):
        m = mean_row(table5, method)
        parts.append(
            f"{method.upper()} D {fmt(m['D_cm'], 2)} cm after {fmt(m['cycles'], 1)} cycles, "
            f"T paced {fmt(m['T_paced_s'], 1)} s (fresh: D {fmt(m['D_fresh_cm'], 2)} cm, "
            f"{fmt(m['cycles_fresh'], 1)} cycles, T paced {fmt(m['T_paced_fresh_s'], 1)} s)"
        )
    rules = "+".join(sorted(set(table5["stop_rule"])))
    return (
        f"**Algorithm 1's stop rule.** The walks stop by `{rules}`. As printed, Algorithm 1 "
        "reads S before the cycle (step 2) and tests |G - S| < 0.15 m with that S after it "
        "(step 5), so a walk ends after the first cycle that started within 0.15 m "
        "(`algorithm1`); testing the S measured after each cycle (`fresh`) ends it one cycle "
        "earlier. An `algorithm1` walk passes through the `fresh` walk, so each trial gives "
        "both; under `fresh` the two coincide. Means: " + "; ".join(parts) + ". The comparison "
        "judges the walks' own rule; the fresh figures are shown, not judged."
    )


def comparisons(inputs: ReportInputs) -> list[Comparison]:
    """Every number the paper reports, beside ours."""
    ds = inputs.dataset
    runs, cycles = int(ds["runs"]), int(ds["cycles_kept"])
    epochs = list(inputs.epochs)
    rmse, sd = rmse_overall(inputs.rmse)
    mse, _ = mse_overall(inputs.rmse)
    last, folds = epochs[-1], np.shape(inputs.rmse)[2]
    at = f"ours at {last} epochs (our largest milestone), {N_JOINTS} joints x {folds} folds"
    printed = (
        f'paper: "{paper.FIG6_LEVEL:g} radians^2" from {paper.RMSE_SATURATION_EPOCHS} epochs on'
    )
    cm, pm = mean_row(inputs.table5, "cm"), mean_row(inputs.table5, "pm")
    ratio_note = f"paper: {paper.TABLE5_MEAN_T_S['cm']:g} / {paper.TABLE5_MEAN_T_S['pm']:g} s"
    ext = extremes_row(inputs.table6)
    d_m = milestone_matrix(inputs.pm_walks, "D_m")
    paced_s = milestone_matrix(inputs.pm_walks, "T_paced_s")
    fig7_epochs, fig7_d_m = best_milestone(epochs, d_m)
    # PM's inference is the same network at every milestone, so T paced's differences between
    # milestones beyond the simulated time are the clock's: the simulated time decides.
    sim_s = milestone_matrix(inputs.pm_walks, "sim_time_s")
    fig8_epochs, fig8_t_s = best_milestone(epochs, paced_s, by=sim_s, tie=TIE_S)
    fig8_tied = tied_milestones(epochs, sim_s, TIE_S)
    milestone_rule: Rule = "exact" if paper.BEST_EPOCHS in epochs else "reference"
    milestone_note = f"our milestones: {', '.join(map(str, epochs))}" + (
        "" if milestone_rule == "exact" else f"; {paper.BEST_EPOCHS} not among them"
    )
    fig8_note = milestone_note + (
        f"; tied in simulated time: {', '.join(map(str, fig8_tied))} (the fewest epochs taken)"
        if len(fig8_tied) > 1
        else ""
    )
    rows = [
        Comparison(
            "Dataset: cycles",
            paper.CYCLES,
            cycles,
            f"from {runs} runs (paper {paper.RUNS}); {ds['cycles_dropped']} dropped",
        ),
        Comparison(
            "Dataset: cycles per run",
            paper.CYCLES / paper.RUNS,
            cycles / runs,
            "derived: cycles / runs",
        ),
        Comparison(
            "Fig. 6: held-out MSE at saturation (rad², reading 'MSE 0.005 rad²')",
            paper.FIG6_MSE_READING_RAD2,
            float(mse[-1]),
            f"{at}; {printed}, read as an MSE (the printed unit, the MSE loss)",
        ),
        Comparison(
            "Fig. 6: held-out RMSE at saturation (rad, reading 'MSE 0.005 rad²')",
            paper.FIG6_MSE_READING_RMSE_RAD,
            float(rmse[-1]),
            f"{at}; sqrt(0.005) rad; the MSE row above judges this reading",
            "reference",
        ),
        Comparison(
            "Fig. 6: held-out RMSE at saturation (rad, reading 'RMSE 0.005 rad')",
            paper.FIG6_RMSE_READING_RAD,
            float(rmse[-1]),
            f"{at}; {printed}, read as an RMSE (the word root)",
        ),
        _saturation_row(epochs, inputs.rmse),
        Comparison(
            "Fig. 6: sd over folds of the RMSE (rad)",
            paper.RMSE_SATURATION_SD,
            float(sd[-1]),
            f"ours at {last} epochs, sd over folds of the joints' mean",
        ),
        *_table5_means("cm", cm, str(cm["status"])),
        *_table5_means("pm", pm, f"PM at {inputs.table5_epochs} epochs, {pm['status']}"),
        Comparison(
            "Table 5: CM/PM ratio of mean T, paced",
            paper.CM_PM_T_RATIO,
            t_ratio(inputs.table5, "T_paced_s"),
            ratio_note,
        ),
        *_scip_ratio(inputs.table5),
        Comparison(
            "Table 5: CM/PM ratio of mean T, wall",
            paper.CM_PM_T_RATIO,
            t_ratio(inputs.table5, "T_wall_s"),
            WALL_NOTE,
            "reference",
        ),
        *(
            Comparison(
                f"Table 6: {c.replace('_', ' ')}, "
                f"{'largest' if c.endswith('max') else 'smallest'} of the trials (rad)",
                paper.TABLE6_EXTREMES[c],
                _float(ext[c]),
                f"PM trials ({ext['status']}), relative to the start orientation",
            )
            for c in paper.TABLE6_COLUMNS
        ),
        Comparison(
            "Fig. 7: best epochs (least mean D)",
            paper.FIG7_BEST_EPOCHS,
            fig7_epochs,
            milestone_note,
            milestone_rule,
        ),
        Comparison(
            "Fig. 7: mean D at the best epochs (cm)",
            paper.FIG7_BEST_D_CM,
            None if fig7_d_m is None else 100.0 * fig7_d_m,
            f"ours at {fig7_epochs} epochs",
        ),
        Comparison(
            "Fig. 8: best epochs (least mean T paced, its simulated time deciding)",
            paper.FIG8_BEST_EPOCHS,
            fig8_epochs,
            fig8_note,
            milestone_rule,
        ),
        Comparison(
            "Fig. 8: mean T paced at the best epochs (s)",
            paper.FIG8_BEST_T_S,
            fig8_t_s,
            f"ours at {fig8_epochs} epochs",
        ),
    ]
    return rows


TOP_ASSIGNMENTS = 5  # the dataset section lists this many assignments, then the rest together


def dataset_markdown(ds: Mapping[str, Any]) -> str:
    """The dataset summary's learnability floor (per leg order where given) and the MIQP's
    chosen assignments, as Markdown; summaries without them say so."""
    if ds.get("floor_rmse_rad") is None:
        floor = "Learnability floor: not measured for this dataset."
    else:
        floor = (
            f"Learnability floor: a {ds.get('floor_neighbours', MISSING)}-nearest-neighbour "
            "regressor on G - S that predicts each cycle from other runs' cycles only has an "
            f"RMSE of {fmt(ds['floor_rmse_rad'])} rad (first cycles "
            f"{fmt(ds.get('floor_first_rmse_rad'))}, later cycles "
            f"{fmt(ds.get('floor_later_rmse_rad'))}; the other runs' mean trajectory "
            f"{fmt(ds.get('floor_mean_trajectory_rmse_rad'))}). Where cycles with the same "
            "(S, G) have different targets no model of (S, G) can do much better; where the "
            "targets jump (the MIQP switching leg orders), five neighbours smear the jump "
            "and a model that places it better can beat this estimate."
        )
        if ds.get("floor_pairs"):
            radius = 100.0 * ds.get("floor_pair_radius_m", float("nan"))
            floor += (
                " How far (S, G) determine the targets, asked directly: over the "
                f"{ds['floor_pairs']} pairs of cycles of different runs whose G - S lie within "
                f"{radius:g} cm of each other, the targets' difference over sqrt(2) (their "
                "spread at one input) has an RMSE of "
                f"{fmt(ds.get('floor_pairs_rmse_rad'))} rad, and "
                f"{fmt(ds.get('floor_pairs_same_order_rmse_rad'))} rad over the "
                f"{fmt(ds.get('floor_pairs_same_order'))} pairs of the same leg order."
            )
    by_order = dict(ds.get("floor_by_leg_order_rmse_rad", {}))
    counts = dict(ds.get("cycles_by_leg_order", {}))
    if by_order:
        rows = [[k, fmt(counts.get(k)), fmt(v)] for k, v in by_order.items()]
        floor += (
            "\n\n"
            + markdown_table(
                ["leg order the MIQP chose", "cycles", "floor RMSE (rad)"], rows
            ).rstrip()
        )
    assignments = dict(ds.get("assignments", {}))
    total = sum(assignments.values())
    if not total:
        return floor + "\n\nMIQP assignments: not recorded for this dataset.\n"
    ranked = sorted(assignments.items(), key=lambda kv: (-kv[1], kv[0]))
    rows = [[k, fmt(v), fmt(100.0 * v / total, 1)] for k, v in ranked[:TOP_ASSIGNMENTS]]
    rest = sum(v for _, v in ranked[TOP_ASSIGNMENTS:])
    if rest:
        others = f"{len(ranked) - TOP_ASSIGNMENTS} others"
        rows.append([others, fmt(rest), fmt(100.0 * rest / total, 1)])
    top_label, top = ranked[0]
    decided = dict(ds.get("cycles_by_decision", {}))
    if decided:
        states = ", ".join(f"the {k} state in {fmt(v)} cycles" for k, v in decided.items())
        decided_text = f" The assignments were chosen from {states} (`planner.miqp.decide_from`)."
    else:
        decided_text = ""
    return (
        floor + f"\n\nThe MIQP's chosen assignment per cycle: {len(ranked)} distinct over {total} "
        f"cycles; the most frequent, {top_label}, in {fmt(100.0 * top / total, 1)}% (a "
        "formulation whose binaries decide nothing shows one assignment everywhere)."
        f"{decided_text}\n\n" + markdown_table(["assignment", "cycles", "share (%)"], rows)
    )


def _saturation_row(epochs: Sequence[int], rmse: np.ndarray) -> Comparison:
    """The milestone from which held-out RMSE stays within 5% of its least, against the
    paper's 5000 epochs (judged only when 5000 is among our milestones)."""
    overall, _ = rmse_overall(rmse)
    rule: Rule = "exact" if paper.RMSE_SATURATION_EPOCHS in epochs else "reference"
    found = saturation_milestone(epochs, overall)
    note = (
        f"first milestone from which every milestone's mean held-out RMSE is within "
        f"{SATURATION_REL:.0%} of the least"
        + ("" if found is not None else "; none before the last: no saturation shown")
    )
    return Comparison(
        "Fig. 6: epochs from which held-out RMSE saturates",
        paper.RMSE_SATURATION_EPOCHS,
        found,
        note,
        rule,
    )


def _saturation_sentence(epochs: Sequence[int], overall: np.ndarray) -> str:
    least = int(np.argmin(overall))
    found = saturation_milestone(epochs, overall)
    if found is None:
        return (
            f"Held-out RMSE shows no saturation by the last milestone ({epochs[-1]} epochs): "
            f"no earlier milestone starts a run that stays within {SATURATION_REL:.0%} of the "
            f"least ({fmt(overall[least], 5)} rad at {epochs[least]} epochs)."
        )
    return (
        f"Held-out RMSE saturates from {found} epochs on: every milestone from there is within "
        f"{SATURATION_REL:.0%} of the least ({fmt(overall[least], 5)} rad at {epochs[least]} "
        f"epochs); the paper says {paper.RMSE_SATURATION_EPOCHS}."
    )


def _training_markdown(epochs: Sequence[int], rmse: np.ndarray) -> str:
    overall, sd = rmse_overall(rmse)
    mse, mse_sd = mse_overall(rmse)
    rows = [
        [str(e), fmt(a, 6), fmt(b, 6), fmt(m, 5), fmt(s, 5)]
        for e, a, b, m, s in zip(epochs, mse, mse_sd, overall, sd, strict=True)
    ]
    header = ["epochs", "held-out MSE (rad²)", "sd (rad²)", "held-out RMSE (rad)", "sd (rad)"]
    return (
        f'The paper: "the root mean squared error at {paper.FIG6_LEVEL:g} radians²" from '
        f"{paper.RMSE_SATURATION_EPOCHS} epochs on, with a standard deviation of "
        f"{paper.RMSE_SATURATION_SD:g} radians. The printed unit, Section 5.4's \"measured "
        "according to the mean squared error\" and Keras' MSE loss read it as an MSE of "
        f"{paper.FIG6_MSE_READING_RAD2:g} rad² (RMSE {paper.FIG6_MSE_READING_RMSE_RAD:.4f} rad); "
        f"the word root reads it as an RMSE of {paper.FIG6_RMSE_READING_RAD:g} rad (MSE "
        f"{paper.FIG6_RMSE_READING_MSE_RAD2:.2g} rad²). Both are judged above and drawn in "
        "Figure 6. Per milestone, over all joints and folds (sd: over folds of the joints' "
        "mean; a fold's MSE is its RMSE squared):\n\n"
        + markdown_table(header, rows)
        + "\n"
        + _saturation_sentence(epochs, overall)
    )


def _ratio(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator and not _missing(denominator) else math.nan


def _heldout(cm: Sequence[Summary], pm: Sequence[Summary], epochs: int) -> str:
    groups = {"CM": cm, f"PM {epochs} epochs": pm}
    cm_stats, pm_stats = walk_stats(cm), walk_stats(pm)
    ratio = _ratio(cm_stats["plan_ms_median"], pm_stats["plan_ms_median"])
    return (
        "The walks of the held-out set. Means are over all walks of a method, whatever "
        "their status; reached counts the walks that ended within the stop distance; "
        "compute per cycle is the "
        "median over walks of each walk's median planning (CM) or inference (PM) time.\n\n"
        + walks_markdown(groups)
        + f"\nCompute per cycle: CM {fmt(cm_stats['plan_ms_median'], 1)} ms, PM "
        f"{fmt(pm_stats['plan_ms_median'], 1)} ms; CM/PM = {fmt(ratio, 1)}.\n"
    )


def _scip_ratio(table5: pd.DataFrame) -> list[Comparison]:
    """The CM/PM ratio of T paced with CM's MIQPs solved by SCIP, when those walks exist."""
    if "cm_scip" not in set(table5["method"]):
        return []
    scip = mean_row(table5, "cm_scip")
    note = f"CM's MIQPs by SCIP ({scip['status']}, planner.miqp.solver=scip)"
    return [
        Comparison(
            "Table 5: CM/PM ratio of mean T, paced, MIQPs by SCIP",
            paper.CM_PM_T_RATIO,
            t_ratio(table5, "T_paced_s", "cm_scip"),
            note,
        )
    ]


def _scip_sentence(table5: pd.DataFrame) -> str:
    """How much of the paper's ratio a general MIQP solver's planning time gives."""
    if "cm_scip" not in set(table5["method"]):
        return ""
    scip = mean_row(table5, "cm_scip")
    compute, cycles = float(scip["compute_s"]), float(scip["cycles"])
    if not (np.isfinite(compute) and np.isfinite(cycles) and cycles > 0):
        return ""
    ratio = t_ratio(table5, "T_paced_s", "cm_scip")
    return (
        f" With each cycle's MIQP solved by SCIP instead (the same MIQP, a general "
        f"mixed-integer solver: `planner.miqp.solver=scip`), CM plans a cycle in "
        f"{compute / cycles:.1f} s and the ratio is {ratio:.2f} (trials "
        f"{scip['status']}): a general MIQP solve per cycle explains "
        f"{'more than' if ratio > paper.CM_PM_T_RATIO else 'part of'} the paper's "
        f"{paper.CM_PM_T_RATIO:.2f}."
    )


def _t_ratio_explanation(table5: pd.DataFrame) -> str:
    """Why our CM/PM ratio of T differs from the paper's, from Table 5's means."""
    cm, pm = mean_row(table5, "cm"), mean_row(table5, "pm")
    values = [float(cm[k]) for k in ("T_paced_s", "sim_time_s", "compute_s", "cycles")]
    values += [float(pm[k]) for k in ("T_paced_s", "sim_time_s", "compute_s", "cycles")]
    if not np.all(np.isfinite(values)) or min(values[4], values[7], values[3]) <= 0:
        return "The CM/PM ratio of T cannot be explained: a method has no complete walk."
    cm_t, cm_sim, cm_compute, cm_cycles, pm_t, pm_sim, pm_compute, pm_cycles = values
    ratio = paper.CM_PM_T_RATIO
    paper_stall = paper.TABLE5_MEAN_T_S["cm"] - paper.TABLE5_MEAN_T_S["pm"]
    needed = (ratio * pm_t - cm_sim) / cm_cycles  # CM planning per cycle for the paper's ratio
    return (
        f"**The CM/PM ratio of T.** Paced at real time, T is the simulated walking time plus "
        f"the time the robot waits for its plans. Our CM plans a cycle in "
        f"{1e3 * cm_compute / cm_cycles:.1f} ms on average and PM infers one in "
        f"{1e3 * pm_compute / pm_cycles:.2f} ms, so both T are almost all walking: CM's trials "
        f"took {cm_cycles:.1f} cycles ({cm_sim:.1f} s simulated) on average and PM's "
        f"{pm_cycles:.1f} ({pm_sim:.1f} s), which gives the ratio "
        f"{cm_t / pm_t:.2f}. The paper's {ratio:.2f} holds {paper_stall:.0f} s more for CM on "
        f"the same route; if its T is a walk timed at real time (our reading: the paper does not "
        f"say how it measured T), its likely source is the robot waiting for its planner (the "
        f"paper does not give its planning time). The paper's CM trial 2 took "
        f"{paper.TABLE5_T_S['cm'][1]:g} s, over its own {paper.TIME_LIMIT_S:g} s limit. "
        f"For our ratio to reach {ratio:.2f} with these walks, CM would have to spend "
        f"{needed:.1f} s planning each cycle, "
        f"{needed / (cm_compute / cm_cycles):.0f} times what ours takes." + _scip_sentence(table5)
    )


def _table6_words() -> str:
    """What Table 6's reference is (ours) and where the paper's text and table disagree."""
    ext = paper.TABLE6_EXTREMES
    (p_lo, p_hi), (r_lo, r_hi) = paper.TABLE6_TEXT_PITCH, paper.TABLE6_TEXT_ROLL
    return (
        "The paper does not say what its pitch and roll are relative to; relative to the "
        "settled orientation the walk starts from is our choice. The paper's text quotes "
        f"pitch {p_lo:g}..{p_hi:g} and roll {r_lo:g}..{r_hi:g} rad, which disagrees with its "
        f"own table (extremes pitch {ext['pitch_min']:g}..{ext['pitch_max']:g}, roll "
        f"{ext['roll_min']:g}..{ext['roll_max']:g} rad); we compare against the table."
    )


def _headings_sentence(ds: Mapping[str, Any]) -> str:
    """The directions the runs' goals lie in (``goal_headings_deg``), beside the paper's walk:
    a policy learns only the headings its data covers."""
    arc = ds.get("goal_headings_deg")
    if not arc:
        return ""  # a summary from before the arc was recorded
    walk = math.degrees(
        math.atan2(
            paper.EVAL_GOAL[1] - paper.EVAL_START[1], paper.EVAL_GOAL[0] - paper.EVAL_START[0]
        )
    )
    return (
        f" The runs' goal headings (S -> G at each run's start) span {arc['span']:.1f} deg, "
        f"counterclockwise from {arc['from']:.1f} to {arc['to']:.1f} deg (the paper's walk: "
        f"{walk:g} deg), the directions the learned policy is trained for "
        "(`datagen.heading_half_width_deg`)."
    )


def build_report(inputs: ReportInputs) -> str:
    """The reproduction report as Markdown."""
    tol = inputs.relative_tolerance
    rows = comparisons(inputs)
    verdicts = [judge(r, tol) for r in rows]
    judged = [v for v in verdicts if v != NOT_JUDGED]
    figs = inputs.figures
    ds = inputs.dataset
    by_status = ", ".join(f"{k} {v}" for k, v in dict(ds.get("runs_by_status", {})).items())
    walk = inputs.cm_walks[0] if inputs.cm_walks else None
    start = np.asarray(walk.start if walk else paper.EVAL_START, dtype=float)
    offset = walk.perturbation.get("start_offset_m") if walk else None
    nominal = np.round(start - np.asarray(offset), 4) + 0.0 if offset is not None else start
    route = (
        f"from ({nominal[0]:g}, {nominal[1]:g}) to "
        f"{tuple(walk.goal if walk else paper.EVAL_GOAL)} m"
        + (", each trial's start offset by its seeded perturbation" if offset is not None else "")
    )
    milestone_groups = {"CM": inputs.cm_walks} | {
        f"PM {e} epochs": walks for e, walks in zip(inputs.epochs, inputs.pm_walks, strict=True)
    }
    sections = [
        f"# Reproduction report: {inputs.exp}",
        f"Experiment `{inputs.exp}`, profile `{inputs.profile}`. Paper: supervised MLP joint "
        "models for the crawl of a 12-DoF sprawling quadruped (Applied Sciences 2023, 13(4), "
        f"2658). Our choices where the paper is silent or inconsistent: "
        f"[decisions]({inputs.decisions_link}).",
        *([f"Made by this repository's code at {inputs.source}."] if inputs.source else []),
        tolerance_statement(tol),
        "## Comparison with the paper",
        f"{judged.count(MATCH)} of {len(judged)} judged quantities match, "
        f"{judged.count(DIFFERS)} differ, {judged.count(UNKNOWN)} have no value of ours; "
        f"{len(verdicts) - len(judged)} are shown for reference only.",
        comparison_markdown(rows, tol).rstrip(),
        "## Dataset (Section 4, Figure 3)",
        f"{ds['runs']} runs ({by_status}), {ds.get('iterations', MISSING)} iterations, "
        f"{ds['cycles_kept']} cycles kept, {ds['cycles_dropped']} dropped; the paper: "
        f"{paper.RUNS} runs, {paper.CYCLES} cycles.{_headings_sentence(ds)}",
        dataset_markdown(ds).rstrip(),
        f"![Figure 3: joint trajectories of the data]({figs.fig3})",
        "## Training (Figure 6)",
        _training_markdown(inputs.epochs, inputs.rmse).rstrip(),
        f"![Figure 6: MSE and RMSE against epochs]({figs.fig6})",
        "## Walking (Section 6)",
        f"{len(inputs.cm_walks)} CM trials and, at each milestone, "
        f"{max(map(len, inputs.pm_walks))} PM trials, {route}.",
        f"### Table 5 (PM at {inputs.table5_epochs} epochs)",
        table5_markdown(inputs.table5).rstrip(),
        _stop_rule_paragraph(inputs.table5),
        _t_ratio_explanation(inputs.table5),
        "### Table 6",
        _table6_words(),
        table6_markdown(inputs.table6).rstrip(),
        "### Figures 7 and 8: the trials at every milestone",
        walks_markdown(milestone_groups).rstrip(),
        f"![Figure 7: distance error against epochs]({figs.fig7})",
        f"![Figure 8: walking time against epochs]({figs.fig8})",
        "### Figure 9 and the walk",
        f"![Figure 9: joint trajectories in simulation]({figs.fig9})",
        f"![A walk in the simulator]({figs.gif})",
        "## Held-out walks",
        _heldout(inputs.heldout_cm, inputs.heldout_pm, inputs.table5_epochs).rstrip(),
        "## Decisions",
        f"Every choice and deviation from the paper, with its reason: "
        f"[docs/decisions.md]({inputs.decisions_link}).",
    ]
    return "\n\n".join(sections) + "\n"


def write_report(path: str | os.PathLike[str], text: str) -> None:
    """Write the report's Markdown to ``path`` atomically."""
    write_text(path, text if text.endswith("\n") else text + "\n")
