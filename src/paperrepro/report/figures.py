"""The paper's figures, drawn from the workflow's outputs (matplotlib, no display needed)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import NullFormatter

from paperrepro import paper
from paperrepro.io import atomic_write
from paperrepro.report.tables import finite_stats, mse_overall, rmse_overall
from paperrepro.robot.model import JOINT_KINDS, JOINTS_PER_LEG, N_JOINTS, N_LEGS


def save_figure(fig, path: str | os.PathLike[str], dpi: int) -> None:
    """Write ``fig`` to ``path`` (format from the suffix) atomically, then close it."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=Path(path).suffix.lstrip("."), dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    with atomic_write(path, "wb") as handle:
        handle.write(buffer.getvalue())


def fig3_joint_trajectories(
    targets: np.ndarray,
    control_rate_hz: float,
    samples_per_cycle: int,
    start,
    goal,
    path,
    dpi: int = 150,
) -> None:
    """Figure 3: the joint targets ``(n, 12)`` (rad) of one dataset walk against time (s).

    One panel per leg, its three joints (coxa j1, femur j2, tibia j3) in each; dotted lines
    mark the cycle boundaries.
    """
    targets = np.asarray(targets)
    t = np.arange(1, len(targets) + 1) / control_rate_hz
    fig, axes = plt.subplots(N_LEGS, 1, figsize=(8, 9), sharex=True)
    cycle = samples_per_cycle / control_rate_hz  # s
    for leg, ax in enumerate(axes):
        for k, kind in enumerate(JOINT_KINDS):
            ax.plot(t, targets[:, JOINTS_PER_LEG * leg + k], label=f"j{k + 1} ({kind})")
        for boundary in np.arange(cycle, t[-1], cycle):
            ax.axvline(boundary, color="0.8", linestyle=":", linewidth=0.8)
        ax.set_ylabel(f"leg {leg + 1}\nangle (rad)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(
        f"Figure 3: joint trajectories of the data, walk ({start[0]:g}, {start[1]:g}) -> "
        f"({goal[0]:g}, {goal[1]:g}) m"
    )
    fig.legend(
        *axes[0].get_legend_handles_labels(),
        loc="upper center",
        ncol=3,
        bbox_to_anchor=(0.5, 0.955),
        frameon=False,
    )
    save_figure(fig, path, dpi)


def _fig6_panel(
    ax, epochs, per_joint, overall, spread, lines, unit: str, label_joints: bool
) -> None:
    """One panel of Figure 6: ``per_joint (12, milestones)`` thin, ``overall`` thick with
    +-``spread`` shaded, and the paper's ``lines`` ((value, label, style), ...) in ``unit``."""
    for j in range(per_joint.shape[0]):
        leg, k = divmod(j, JOINTS_PER_LEG)
        label = f"leg {leg + 1} j{k + 1}" if label_joints else None  # one joint legend
        ax.plot(epochs, per_joint[j], lw=0.8, alpha=0.6, label=label)
    ax.plot(epochs, overall, color="k", lw=2.5, marker="o", label="all joints")
    ax.fill_between(epochs, overall - spread, overall + spread, color="k", alpha=0.15)
    for value, label, style in lines:
        ax.axhline(value, color="tab:red", ls=style, lw=1.2, label=f"{label}: {value:.3g} {unit}")
    if epochs.min() <= paper.BEST_EPOCHS <= epochs.max():
        ax.axvline(
            paper.BEST_EPOCHS,
            color="tab:red",
            ls=":",
            lw=1,
            label=f"paper: {paper.BEST_EPOCHS} epochs",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))


def fig6_rmse_vs_epochs(epochs, rmse, path, dpi: int = 150) -> None:
    """Figure 6: held-out error against epochs in two panels; ``rmse (12, milestones, folds)``,
    rad, each fold's RMSE (the square root of its MSE).

    (a) MSE (rad^2), (b) RMSE (rad): the mean over folds per joint (thin) and over all joints
    and folds (thick, the standard deviation over folds shaded). The paper's "0.005 radians^2"
    is drawn under both readings in each panel: an MSE of 0.005 rad^2 (RMSE 0.0707 rad,
    dashed) and an RMSE of 0.005 rad (MSE 2.5e-5 rad^2, dash-dot); its 5000 epochs dotted.
    """
    epochs = np.asarray(epochs)
    rmse = np.asarray(rmse)
    fig, (mse_ax, rmse_ax) = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    mse_reading, rmse_reading = "paper, reading 'MSE 0.005 rad²'", "paper, reading 'RMSE 0.005 rad'"
    _fig6_panel(
        mse_ax,
        epochs,
        (rmse**2).mean(axis=2),
        *mse_overall(rmse),
        (
            (paper.FIG6_MSE_READING_RAD2, mse_reading, "--"),
            (paper.FIG6_RMSE_READING_MSE_RAD2, rmse_reading, "-."),
        ),
        "rad²",
        True,
    )
    _fig6_panel(
        rmse_ax,
        epochs,
        rmse.mean(axis=2),
        *rmse_overall(rmse),
        (
            (paper.FIG6_MSE_READING_RMSE_RAD, mse_reading, "--"),
            (paper.FIG6_RMSE_READING_RAD, rmse_reading, "-."),
        ),
        "rad",
        False,
    )
    mse_ax.set_title("(a) held-out MSE")
    mse_ax.set_ylabel("held-out MSE (rad²)")
    rmse_ax.set_title("(b) held-out RMSE")
    rmse_ax.set_ylabel("held-out RMSE (rad)")
    rmse_ax.set_xlabel("epochs")
    fig.suptitle("Figure 6: error of the joint models against epochs (mean, +-1 sd over folds)")
    save_figure(fig, path, dpi)


def _check_versus_epochs(epochs, pm, cm, pm_name: str, cm_name: str):
    """``epochs (m,)``, ``pm (m, trials)`` and ``cm (trials,)`` as float arrays, or ValueError."""
    epochs, pm, cm = (np.asarray(a, dtype=float) for a in (epochs, pm, cm))
    if epochs.ndim != 1 or not len(epochs):
        raise ValueError(f"epochs has shape {epochs.shape}: expected (milestones,), not empty")
    if pm.ndim != 2 or pm.shape[0] != len(epochs):
        raise ValueError(f"{pm_name} has shape {pm.shape}: expected ({len(epochs)}, trials)")
    if cm.ndim != 1:
        raise ValueError(f"{cm_name} has shape {cm.shape}: expected (trials,)")
    return epochs, pm, cm


def _versus_epochs(
    ax,
    epochs: np.ndarray,
    pm: np.ndarray,
    cm: np.ndarray,
    unit: str,
    paper_pm: float | None = None,
    paper_cm: float | None = None,
) -> None:
    """PM's mean over trials against epochs with min-max bars, CM's mean and range as a band,
    and the paper's PM best (at ``paper.BEST_EPOCHS``) and CM mean where given."""
    stats = finite_stats(pm, axis=1)
    below, above = stats["mean"] - stats["min"], stats["max"] - stats["mean"]
    ax.errorbar(
        epochs,
        stats["mean"],
        yerr=[below, above],
        color="tab:orange",
        marker="o",
        capsize=4,
        label="PM: mean over trials (bars: min-max)",
    )
    cm_stats = finite_stats(cm, axis=0)
    if cm_stats["count"]:
        ax.axhline(
            cm_stats["mean"],
            color="tab:blue",
            lw=1.5,
            label=f"CM: mean (band: min-max of {cm_stats['count']} trials)",
        )
        ax.axhspan(cm_stats["min"], cm_stats["max"], color="tab:blue", alpha=0.12)
    if paper_pm is not None:
        label = f"paper: PM {paper_pm:g} {unit} at {paper.BEST_EPOCHS} epochs"
        if epochs.min() <= paper.BEST_EPOCHS <= epochs.max():
            ax.plot(
                [paper.BEST_EPOCHS],
                [paper_pm],
                color="tab:red",
                marker="*",
                ms=14,
                ls="none",
                label=label,
            )
        else:  # off our axis: a level to read against
            ax.axhline(
                paper_pm, color="tab:red", ls=":", lw=1.2, label=f"{label} (outside our epochs)"
            )
    if paper_cm is not None:
        ax.axhline(
            paper_cm, color="tab:red", ls="--", lw=1.2, label=f"paper: CM mean {paper_cm:g} {unit}"
        )
    if epochs.min() > 0 and epochs.max() / epochs.min() > 10:
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.tick_params(axis="x", labelrotation=45)  # milestones crowd at the top of a log axis
    ax.set_xticks(epochs, [f"{e:g}" for e in epochs])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))


def fig7_distance_vs_epochs(
    epochs, pm_distance_m, cm_distance_m, path: str | os.PathLike[str], dpi: int = 150
) -> None:
    """Figure 7: mean distance error D (cm) of the PM walks against epochs.

    ``epochs (milestones,)``; ``pm_distance_m (milestones, trials)`` and ``cm_distance_m
    (trials,)`` are the walks' final distances to the goal (m); NaN (a walk without a result)
    is left out of means and ranges. CM does not depend on epochs: a horizontal reference.
    """
    epochs, pm, cm = _check_versus_epochs(
        epochs, pm_distance_m, cm_distance_m, "pm_distance_m", "cm_distance_m"
    )
    fig, ax = plt.subplots(figsize=(8, 5))
    _versus_epochs(
        ax, epochs, 100.0 * pm, 100.0 * cm, "cm", paper.FIG7_BEST_D_CM, paper.TABLE5_MEAN_D_CM["cm"]
    )
    ax.set_xlabel("epochs")
    ax.set_ylabel("distance error D (cm)")
    ax.set_title("Figure 7: distance error against epochs")
    save_figure(fig, path, dpi)


def fig8_time_vs_epochs(
    epochs,
    pm_wall_s,
    pm_paced_s,
    cm_wall_s,
    cm_paced_s,
    path: str | os.PathLike[str],
    dpi: int = 150,
    cm_scip_paced_s=(),
) -> None:
    """Figure 8: mean walking time T (s) of the PM walks against epochs, two panels.

    (a) the wall-clock time of our walks; (b) the time at real-time pacing (simulated time
    plus planning or inference time), what we take the paper's T to be (our reading, as
    docs/decisions.md says: the paper does not say how T was measured), with the paper's
    values, and CM's mean when SCIP solves its MIQPs (``cm_scip_paced_s (trials,)``, if
    any). ``pm_* (milestones, trials)``, ``cm_* (trials,)``, s; NaN left out.
    """
    epochs, pm_wall, cm_wall = _check_versus_epochs(
        epochs, pm_wall_s, cm_wall_s, "pm_wall_s", "cm_wall_s"
    )
    _, pm_paced, cm_paced = _check_versus_epochs(
        epochs, pm_paced_s, cm_paced_s, "pm_paced_s", "cm_paced_s"
    )
    fig, (wall, paced) = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    _versus_epochs(wall, epochs, pm_wall, cm_wall, "s")
    _versus_epochs(
        paced, epochs, pm_paced, cm_paced, "s", paper.FIG8_BEST_T_S, paper.TABLE5_MEAN_T_S["cm"]
    )
    scip = np.asarray(cm_scip_paced_s, dtype=float)
    scip = scip[np.isfinite(scip)]
    if scip.size:
        paced.axhline(
            float(scip.mean()),
            color="tab:purple",
            ls="--",
            lw=1.5,
            label=f"CM, MIQPs by SCIP: mean of {scip.size} trial(s)",
        )
        paced.legend(fontsize=8)
    wall.set_title("(a) wall-clock time of our walks")
    paced.set_title("(b) at real-time pacing: simulated time + planning or inference time")
    wall.set_ylabel("T wall (s)")
    paced.set_ylabel("T paced (s)")
    paced.set_xlabel("epochs")
    fig.suptitle("Figure 8: walking time against epochs")
    save_figure(fig, path, dpi)


def _check_record(record, name: str) -> None:
    n = len(record.t_s)
    for field in ("commanded", "measured"):
        shape = np.shape(getattr(record, field))
        if shape != (n, N_JOINTS):
            raise ValueError(f"{name}.{field} has shape {shape}: expected ({n}, {N_JOINTS})")


def fig9_joint_trajectories(
    cm, pm, control_rate_hz: float, path: str | os.PathLike[str], dpi: int = 150
) -> None:
    """Figure 9: commanded (dashed) and measured (solid) joint angles (rad) of a CM and a PM walk.

    ``cm`` and ``pm`` are :class:`paperrepro.sim.records.WalkRecord`; time (s) is each
    record's ``t_s``, so walks of different lengths share the axis. One panel per leg (rows)
    and joint (columns); dotted lines mark cycle starts (``cycle_start / control_rate_hz``).
    """
    _check_record(cm, "cm")
    _check_record(pm, "pm")
    fig, axes = plt.subplots(N_LEGS, JOINTS_PER_LEG, figsize=(13, 10), sharex=True, squeeze=False)
    starts = np.union1d(cm.cycle_start[1:], pm.cycle_start[1:]) / control_rate_hz  # s
    styles = (
        (cm, "commanded", "tab:blue", "--", "CM commanded"),
        (cm, "measured", "tab:blue", "-", "CM measured"),
        (pm, "commanded", "tab:orange", "--", "PM commanded"),
        (pm, "measured", "tab:orange", "-", "PM measured"),
    )
    for j, ax in enumerate(axes.flat):
        for record, field, colour, ls, label in styles:
            ax.plot(
                record.t_s, getattr(record, field)[:, j], color=colour, ls=ls, lw=1, label=label
            )
        ax.vlines(starts, 0, 1, transform=ax.get_xaxis_transform(), color="0.8", ls=":", lw=0.8)
        ax.grid(alpha=0.3)
    for leg in range(N_LEGS):
        axes[leg, 0].set_ylabel(f"leg {leg + 1}\nangle (rad)")
    for k, kind in enumerate(JOINT_KINDS):
        axes[0, k].set_title(f"j{k + 1} ({kind})")
        axes[-1, k].set_xlabel("time (s)")
    epochs = pm.summary.epochs
    fig.suptitle(
        "Figure 9: joint angles in simulation, CM and PM"
        + (f" ({epochs} epochs)" if epochs is not None else "")
    )
    fig.legend(
        *axes[0, 0].get_legend_handles_labels(),
        loc="upper center",
        ncol=4,
        bbox_to_anchor=(0.5, 0.96),
        frameon=False,
    )
    save_figure(fig, path, dpi)
