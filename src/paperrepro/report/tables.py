"""Tables 5 and 6 from walk summaries, as DataFrames, CSV and Markdown.

A walk summary is the :class:`paperrepro.sim.records.RecordSummary` of a walk record: the
caller's ``method``, ``epochs``, ``set`` and ``index`` and the walk's figures (D in m, times in
s, angles in rad), read as attributes, so a misspelt key is an error. Any number may be None
(a walk without cycles); it becomes NaN here, and means, extremes and ratios skip NaN.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any

import numpy as np
import pandas as pd

from paperrepro import paper
from paperrepro.io import write_text
from paperrepro.robot.model import N_JOINTS
from paperrepro.sim.records import RecordSummary
from paperrepro.sim.walker import WalkStatus

Summary = RecordSummary
SUMMARY_FIELDS = frozenset(f.name for f in fields(RecordSummary))

DIGITS = 4  # decimals kept in the tables (the paper prints 4)
MISSING = "n/a"

# Table 5's own columns: name -> (summary key, factor to the column's unit).
TABLE5_VALUES = {
    "D_cm": ("D_m", 100.0),
    "T_wall_s": ("T_s", 1.0),
    "T_paced_s": ("T_paced_s", 1.0),
    "compute_s": ("compute_s", 1.0),
    "physics_s": ("physics_s", 1.0),
    "other_s": ("other_s", 1.0),
    "sim_time_s": ("sim_time_s", 1.0),
    "cycles": ("cycles", 1.0),
    "plan_ms_median": ("plan_ms_median", 1.0),
    # D decomposed, and where the fresh stop rule ends the same walks (the walks' own under it).
    "D_along_cm": ("D_along_m", 100.0),
    "D_across_cm": ("D_across_m", 100.0),
    "D_stance_cm": ("D_stance_m", 100.0),
    "D_fresh_cm": ("D_fresh_m", 100.0),
    "cycles_fresh": ("cycles_fresh", 1.0),
    "sim_time_fresh_s": ("sim_time_fresh_s", 1.0),
    "T_paced_fresh_s": ("T_paced_fresh_s", 1.0),
}
# Table 6's columns and the relative-orientation keys they come from.
TABLE6_KEYS = {
    "pitch_max": "pitch_rel_max",
    "pitch_min": "pitch_rel_min",
    "roll_max": "roll_rel_max",
    "roll_min": "roll_rel_min",
}


# ----------------------------------------------------------------------------- summaries


def summary_values(summaries: Sequence[Summary], key: str) -> np.ndarray:
    """The field ``key`` of each summary as floats ``(n,)``; None gives NaN."""
    if key not in SUMMARY_FIELDS:
        raise ValueError(
            f"key={key!r}: expected a walk summary field, one of {sorted(SUMMARY_FIELDS)}"
        )
    return np.array([getattr(s, key) for s in summaries], dtype=float).reshape(len(summaries))


def column_values(summaries: Sequence[Summary], column: str) -> np.ndarray:
    """A :data:`TABLE5_VALUES` column (D in cm, times in s) of the walks, ``(n,)``, NaN-filled."""
    key, factor = TABLE5_VALUES[column]
    return summary_values(summaries, key) * factor


def split_milestones(walks: Sequence[Summary], milestones: int) -> list[list[Summary]]:
    """Walks listed milestone-major (every trial of the first milestone, then the next) as
    one list per milestone."""
    if milestones <= 0 or len(walks) % milestones:
        raise ValueError(f"{len(walks)} walks do not split into {milestones} milestones")
    n = len(walks) // milestones
    return [list(walks[k * n : (k + 1) * n]) for k in range(milestones)]


def rmse_by_milestone(metrics: Sequence[Mapping[str, Any]], milestones: int) -> np.ndarray:
    """Held-out RMSE (rad) ``(12, milestones, folds)`` from the ``metrics.json`` records of
    every joint and milestone, listed joint-major (Snakemake's ``expand`` order)."""
    rmse = np.array([[f["test_rmse_rad"] for f in m["folds"]] for m in metrics])
    return rmse.reshape(-1, milestones, rmse.shape[-1])


def milestone_matrix(per_milestone: Sequence[Sequence[Summary]], key: str) -> np.ndarray:
    """``key`` of the walks of each milestone, ``(milestones, trials)``, NaN-padded.

    Milestones with fewer walks than the longest are padded with NaN at the end.
    """
    width = max((len(walks) for walks in per_milestone), default=0)
    out = np.full((len(per_milestone), width), np.nan)
    for m, walks in enumerate(per_milestone):
        out[m, : len(walks)] = summary_values(walks, key)
    return out


def finite_stats(values: np.ndarray, axis: int = -1) -> dict[str, np.ndarray]:
    """Mean, min, max and count of the finite entries of ``values`` along ``axis``.

    NaN where a slice has no finite entry, without the warnings of ``np.nanmean``.
    """
    values = np.asarray(values, dtype=float)
    finite = np.isfinite(values)
    count = finite.sum(axis=axis)
    some = count > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(finite, values, 0.0).sum(axis=axis) / count
    low = np.where(finite, values, np.inf).min(axis=axis, initial=np.inf)
    high = np.where(finite, values, -np.inf).max(axis=axis, initial=-np.inf)
    return {
        "mean": np.where(some, mean, np.nan),
        "min": np.where(some, low, np.nan),
        "max": np.where(some, high, np.nan),
        "count": count,
    }


def rmse_overall(rmse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per milestone, the RMSE (rad) over all joints and folds and its standard deviation over
    folds (of the mean over joints), as Figure 6 draws them; ``rmse (12, milestones, folds)``."""
    rmse = np.asarray(rmse, dtype=float)
    if rmse.ndim != 3 or rmse.shape[0] != N_JOINTS:
        raise ValueError(f"rmse has shape {rmse.shape}: expected ({N_JOINTS}, milestones, folds)")
    return rmse.mean(axis=(0, 2)), rmse.mean(axis=0).std(axis=1)


SATURATION_REL = 0.05  # a milestone is saturated within 5% of the least mean held-out RMSE


def saturation_milestone(
    epochs: Sequence[int], means: Sequence[float], rel: float = SATURATION_REL
) -> int | None:
    """The first milestone from which every milestone's mean held-out RMSE is within ``rel``
    of the least (``(1 + rel) * least``), or None when only the last milestone is: a curve
    still falling at its end shows no saturation.

    A relative band, not one of the spread over folds, so that the answer does not tighten as
    the folds grow from the paper1 profile's 4 to the paper's 960.
    """
    means = np.asarray(means, dtype=float)
    if len(epochs) != len(means) or not len(means) or not np.isfinite(means).all():
        raise ValueError(f"means {means.tolist()}: expected one finite value per milestone")
    inside = means <= (1.0 + rel) * means.min()
    first = len(means) - int(np.argmin(inside[::-1])) if not inside.all() else 0
    return int(epochs[first]) if first < len(means) - 1 else None


def mse_overall(rmse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per milestone, the held-out MSE (rad^2) over all joints and folds and its standard
    deviation over folds (of the mean over joints); ``rmse (12, milestones, folds)``, rad.

    The trainer stores each fold's RMSE as the square root of its MSE, so a fold's MSE is its
    RMSE squared (to rounding); the mean MSE is not the mean RMSE squared.
    """
    rmse = np.asarray(rmse, dtype=float)
    if rmse.ndim != 3 or rmse.shape[0] != N_JOINTS:
        raise ValueError(f"rmse has shape {rmse.shape}: expected ({N_JOINTS}, milestones, folds)")
    mse = rmse**2
    return mse.mean(axis=(0, 2)), mse.mean(axis=0).std(axis=1)


def reached_label(statuses: Sequence[str]) -> str:
    """``"k/n reached"`` for the walks' statuses."""
    return f"{sum(s == 'reached' for s in statuses)}/{len(statuses)} reached"


def _check_method(summaries: Sequence[Summary], method: str, table: str) -> None:
    if not summaries:
        raise ValueError(f"{table}: no {method} walks given: expected one summary per trial")
    wrong = sorted({s.method for s in summaries} - {method})
    if wrong:
        raise ValueError(f"{table}: the {method} walks include method {wrong}: expected {method}")


def _paper_column(values: Sequence[float], n: int) -> np.ndarray:
    """The paper's per-trial ``values`` for trials 1..n (NaN past the paper's trials)."""
    out = np.full(n, np.nan)
    k = min(n, len(values))
    out[:k] = values[:k]
    return out


# ----------------------------------------------------------------------------- Table 5


def _table5_method(summaries: Sequence[Summary], method: str) -> pd.DataFrame:
    """Rows of ``method`` (``cm_scip``: CM walks whose MIQPs SCIP solved, beside the paper's
    CM)."""
    walked = "cm" if method == "cm_scip" else method
    _check_method(summaries, walked, "table5")
    n = len(summaries)
    values = {col: column_values(summaries, col) for col in TABLE5_VALUES}
    statuses = [s.status.value for s in summaries]
    rules = sorted({s.stop_rule for s in summaries})
    trials = pd.DataFrame(
        {
            "method": method,
            "trial": pd.Series(range(1, n + 1), dtype=object),
            "epochs": summary_values(summaries, "epochs"),
            "status": statuses,
            "stop_rule": [s.stop_rule for s in summaries],
            **values,
            "paper_D_cm": _paper_column(paper.TABLE5_D_CM[walked], n),
            "paper_T_s": _paper_column(paper.TABLE5_T_S[walked], n),
        }
    )
    numeric = [*TABLE5_VALUES]
    mean = {
        "method": method,
        "trial": "mean",
        "epochs": trials["epochs"].iloc[0],
        "status": reached_label(statuses),
        "stop_rule": "+".join(rules),
        **trials[numeric].mean().to_dict(),
        "paper_D_cm": paper.TABLE5_MEAN_D_CM[walked],
        "paper_T_s": paper.TABLE5_MEAN_T_S[walked],
    }
    return pd.concat([trials, pd.DataFrame([mean])], ignore_index=True)


def table5(
    cm: Sequence[Summary], pm: Sequence[Summary], cm_scip: Sequence[Summary] = ()
) -> pd.DataFrame:
    """Table 5: one row per (method, trial), then a ``mean`` row per method.

    Columns: method, trial (1-based in the given order, or ``"mean"``), epochs (NaN for CM),
    status (of the mean row: ``"k/n reached"``), stop_rule (the walk's; of the mean row, the
    rules joined by ``+``), D_cm, T_wall_s (wall time of the walk), T_paced_s (simulated time +
    compute: the walk at real-time pacing, the comparable of the paper's T), compute_s,
    physics_s, other_s, sim_time_s (s), cycles, plan_ms_median (ms), D_along_cm and
    D_across_cm (D resolved along and across the start-goal line, signed as in
    :class:`paperrepro.sim.walker.WalkSummary`), D_stance_cm (the stance centre's distance),
    D_fresh_cm, cycles_fresh, sim_time_fresh_s and T_paced_fresh_s (where the ``fresh`` stop
    rule ends the same walk), and the paper's paper_D_cm and paper_T_s for that trial or mean.
    ``cm_scip``, when given, adds method ``cm_scip``: CM's first trials with every cycle's MIQP
    solved by SCIP (``planner.miqp.solver=scip``), beside the paper's CM values.
    Rounded to 4 decimals; the means are those of the unrounded trials, skipping NaN.
    """
    parts = [_table5_method(cm, "cm"), _table5_method(pm, "pm")]
    if cm_scip:
        parts.append(_table5_method(cm_scip, "cm_scip"))
    df = pd.concat(parts, ignore_index=True)
    return df.round(DIGITS)


def mean_row(df: pd.DataFrame, method: str) -> pd.Series:
    """The ``mean`` row of ``method`` in a :func:`table5`."""
    rows = df[(df["trial"] == "mean") & (df["method"] == method)]
    if len(rows) != 1:
        raise ValueError(f"table has {len(rows)} mean rows for method {method!r}: expected 1")
    return rows.iloc[0]


def t_ratio(df: pd.DataFrame, column: str = "T_paced_s", cm: str = "cm") -> float:
    """Mean of method ``cm`` (``cm`` or ``cm_scip``) over PM's mean of a :func:`table5` time
    ``column`` (NaN when either is missing)."""
    top, pm = float(mean_row(df, cm)[column]), float(mean_row(df, "pm")[column])
    return top / pm if pm else math.nan


# ----------------------------------------------------------------------------- Table 6


def table6(pm: Sequence[Summary]) -> pd.DataFrame:
    """Table 6: per PM trial the pitch and roll extremes (rad) relative to the start orientation.

    Columns: trial (1-based, or ``"extremes"``), status, pitch_max, pitch_min, roll_max,
    roll_min (from the summaries' ``*_rel_*`` keys) and the paper's ``paper_<column>``. The
    extremes row holds the largest maximum and the smallest minimum over the trials. Rounded to
    5 decimals (the summaries' precision).
    """
    _check_method(pm, "pm", "table6")
    n = len(pm)
    values = {col: summary_values(pm, key) for col, key in TABLE6_KEYS.items()}
    statuses = [s.status.value for s in pm]
    trials = pd.DataFrame(
        {
            "trial": pd.Series(range(1, n + 1), dtype=object),
            "status": statuses,
            **values,
            **{f"paper_{c}": _paper_column(paper.TABLE6[c], n) for c in TABLE6_KEYS},
        }
    )
    extremes = {
        "trial": "extremes",
        "status": reached_label(statuses),
        **{c: trials[c].max() if c.endswith("_max") else trials[c].min() for c in TABLE6_KEYS},
        **{f"paper_{c}": paper.TABLE6_EXTREMES[c] for c in TABLE6_KEYS},
    }
    return pd.concat([trials, pd.DataFrame([extremes])], ignore_index=True).round(5)


def extremes_row(df: pd.DataFrame) -> pd.Series:
    """The ``extremes`` row of a :func:`table6`."""
    rows = df[df["trial"] == "extremes"]
    if len(rows) != 1:
        raise ValueError(f"table6 has {len(rows)} extremes rows: expected 1")
    return rows.iloc[0]


# ----------------------------------------------------------------------------- Markdown


def fmt(value: Any, digits: int = DIGITS) -> str:
    """A table cell: numbers with ``digits`` decimals, None and NaN as ``n/a``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return MISSING
    if isinstance(value, bool | str):
        return str(value)
    if isinstance(value, int | np.integer):
        return str(value)
    return f"{float(value):.{digits}f}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table of formatted cells, through pandas' ``to_markdown``;
    every row must have ``len(header)`` cells.

    Columns whose cells all parse as numbers (or are ``n/a``) are right-aligned. The cells are
    written as given (already formatted by :func:`fmt`), with ``|`` escaped.
    """
    width = len(header)
    bad = [i for i, row in enumerate(rows) if len(row) != width]
    if bad:
        raise ValueError(f"markdown_table: rows {bad} do not have {width} cells like the header")

    def numeric(cell: str) -> bool:
        try:
            float(cell)
        except ValueError:
            return cell == MISSING
        return True

    def escape(cell: str) -> str:
        return str(cell).replace("|", "\\|")

    right = [bool(rows) and all(numeric(row[c]) for row in rows) for c in range(width)]
    frame = pd.DataFrame(
        [[escape(c) for c in row] for row in rows], columns=[escape(h) for h in header]
    )
    text = frame.to_markdown(
        index=False,
        disable_numparse=True,
        colalign=["right" if r else "left" for r in right],
    )
    return text + "\n"


def table5_markdown(df: pd.DataFrame) -> str:
    """Table 5 in Markdown, CM and PM side by side as in the paper, then the CM/PM T ratio.

    Per method: status, our D (cm) and cycles under the walks' stop rule, D and cycles where
    the ``fresh`` rule ends the same walks, our wall and paced T (s), paced T per cycle (s; of
    the mean row, mean T paced over mean cycles), and the paper's D and T.
    """
    by_method = {m: df[df["method"] == m].set_index("trial") for m in ("cm", "pm")}
    solvers = scip_markdown(df)
    trials = sorted({t for part in by_method.values() for t in part.index if t != "mean"})
    order = [*trials, "mean"]
    cells = (  # (header, column, decimals)
        ("status", "status", DIGITS),
        ("D", "D_cm", DIGITS),
        ("cycles", "cycles", 1),
        ("D fresh", "D_fresh_cm", DIGITS),
        ("cycles fresh", "cycles_fresh", 1),
        ("T wall", "T_wall_s", DIGITS),
        ("T paced", "T_paced_s", DIGITS),
        ("T paced/cycle", "T_paced_per_cycle_s", DIGITS),
        ("paper D", "paper_D_cm", DIGITS),
        ("paper T", "paper_T_s", DIGITS),
    )
    header = ["trial"] + [f"{m.upper()} {name}" for m in by_method for name, _, _ in cells]
    aligned = {m: part.reindex(order) for m, part in by_method.items()}
    for part in aligned.values():  # beside the paper's totals: T's scale is the cycle
        part["T_paced_per_cycle_s"] = part["T_paced_s"] / part["cycles"].where(part["cycles"] > 0)
    rows = [
        [str(t)]
        + [fmt(aligned[m].at[t, col], digits) for m in by_method for _, col, digits in cells]
        for t in order
    ]
    wall, paced = t_ratio(df, "T_wall_s"), t_ratio(df, "T_paced_s")
    rules = "+".join(sorted(set(df["stop_rule"])))
    return (
        f"D in cm, T in s. D, cycles and T under the walks' stop rule ({rules}); D fresh and "
        "cycles fresh: where the fresh rule (|G - S| tested on the S measured after each "
        "cycle) ends the same walks. T wall: wall-clock time of our walk; T paced: simulated "
        "time plus planning or inference time, the walk at real-time pacing (our reading of "
        "the paper's T, which the paper does not say how it measured); T paced/cycle: T paced "
        "over cycles, whose scale the control period sets (a cycle is 240 of them). The paper's "
        "CM trial 2 (273.166 s) exceeds its own 250 s limit.\n\n"
        + markdown_table(header, rows)
        + f"\nCM/PM ratio of mean T: wall {fmt(wall, 3)}, paced {fmt(paced, 3)}; "
        f"paper {paper.CM_PM_T_RATIO:.2f} "
        f"({paper.TABLE5_MEAN_T_S['cm']:g} / {paper.TABLE5_MEAN_T_S['pm']:g} s).\n" + solvers
    )


def scip_markdown(df: pd.DataFrame) -> str:
    """CM's T under both MIQP solvers, trial by trial: the enumeration's and SCIP's walks,
    their planning time per cycle and the CM/PM ratio each gives; empty without ``cm_scip``."""
    if "cm_scip" not in set(df["method"]):
        return "\nCM under SCIP: not walked (eval.scip_trials=0).\n"
    enum = df[df["method"] == "cm"].set_index("trial")
    scip = df[df["method"] == "cm_scip"].set_index("trial")
    order = [t for t in scip.index if t != "mean"] + ["mean"]
    rows = []
    for t in order:
        row = [str(t)]
        for part in (enum, scip):
            if t == "mean":  # the mean over the same trials SCIP walked
                same = part.loc[[x for x in order if x != "mean"]]
                values = same[["D_cm", "cycles", "T_paced_s", "plan_ms_median"]].mean()
            else:
                values = part.loc[t, ["D_cm", "cycles", "T_paced_s", "plan_ms_median"]]
            row += [fmt(values["D_cm"]), fmt(values["cycles"], 1)]
            row += [fmt(values["T_paced_s"]), fmt(values["plan_ms_median"], 1)]
        rows.append(row)
    header = ["trial"] + [
        f"{who} {name}"
        for who in ("enumeration", "SCIP")
        for name in ("D", "cycles", "T paced", "plan ms/cycle")
    ]
    ratio = t_ratio(df, "T_paced_s", "cm_scip")
    return (
        "\nCM's T under both MIQP solvers (`planner.miqp.solver`): the same trials, each "
        "cycle's MIQP solved by the exact enumeration or by SCIP (plan ms/cycle: median "
        "planning time per cycle). SCIP's CM over PM's mean T paced: "
        f"{fmt(ratio, 3)} (paper {paper.CM_PM_T_RATIO:.2f}).\n\n" + markdown_table(header, rows)
    )


def table6_markdown(df: pd.DataFrame) -> str:
    """Table 6 in Markdown: our relative pitch and roll extremes (rad) and the paper's."""
    names = [c.replace("_", " ") for c in TABLE6_KEYS]
    header = ["trial", "status", *names, *(f"paper {n}" for n in names)]
    columns = [*TABLE6_KEYS, *(f"paper_{c}" for c in TABLE6_KEYS)]
    rows = [
        [str(row["trial"]), str(row["status"]), *(fmt(row[c]) for c in columns)]
        for _, row in df.iterrows()
    ]
    return (
        "PM walks; pitch and roll in rad relative to the orientation the walk started from.\n\n"
        + markdown_table(header, rows)
    )


def write_table(
    df: pd.DataFrame,
    csv_path: str | os.PathLike[str],
    md_text: str,
    md_path: str | os.PathLike[str],
) -> None:
    """Write a table as CSV (NaN as an empty field) and its Markdown, each atomically."""
    write_text(csv_path, df.to_csv(index=False))
    write_text(md_path, md_text if md_text.endswith("\n") else md_text + "\n")


# ----------------------------------------------------------------------------- walk groups


def walk_stats(summaries: Sequence[Summary]) -> dict[str, float]:
    """Aggregates of a group of walks: ``walks``, ``reached``, ``success`` (fraction), mean
    ``D_cm``, ``T_wall_s`` and ``T_paced_s`` over all walks (NaN skipped), and
    ``plan_ms_median``, the median over walks of each walk's median compute per cycle (ms)."""
    means = {
        col: float(finite_stats(column_values(summaries, col))["mean"])
        for col in ("D_cm", "T_wall_s", "T_paced_s")
    }
    plan = summary_values(summaries, "plan_ms_median")
    plan = plan[np.isfinite(plan)]
    reached = sum(s.status == WalkStatus.REACHED for s in summaries)
    return {
        "walks": len(summaries),
        "reached": reached,
        "success": reached / len(summaries) if summaries else math.nan,
        **means,
        "plan_ms_median": float(np.median(plan)) if plan.size else math.nan,
    }


def walks_markdown(groups: Mapping[str, Sequence[Summary]]) -> str:
    """One Markdown row of :func:`walk_stats` per labelled group of walks."""
    header = [
        "walks",
        "n",
        "reached",
        "mean D (cm)",
        "mean T wall (s)",
        "mean T paced (s)",
        "compute per cycle (ms)",
    ]
    rows = []
    for label, summaries in groups.items():
        st = walk_stats(summaries)
        success = f"{st['reached']} ({fmt(100 * st['success'], 0)}%)" if st["walks"] else MISSING
        rows.append(
            [
                label,
                str(st["walks"]),
                success,
                *(fmt(st[c]) for c in ("D_cm", "T_wall_s", "T_paced_s")),
                fmt(st["plan_ms_median"], 1),
            ]
        )
    return markdown_table(header, rows)
