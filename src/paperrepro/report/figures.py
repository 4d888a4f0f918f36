"""The paper's figures, drawn from the workflow's outputs (matplotlib, no display needed)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from paperrepro.io import atomic_write
from paperrepro.robot.model import JOINT_KINDS, JOINTS_PER_LEG, N_LEGS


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
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=3,
               bbox_to_anchor=(0.5, 0.955), frameon=False)  # fmt: skip
    save_figure(fig, path, dpi)


PAPER_RMSE_SATURATION = 0.005  # Fig. 6: RMSE levels off near 0.005 (std 0.005) from 5000 epochs
PAPER_BEST_EPOCHS = 5000


def fig6_rmse_vs_epochs(epochs, rmse, path, dpi: int = 150) -> None:
    """Figure 6: held-out RMSE (rad) against epochs; ``rmse (12, milestones, folds)``.

    Mean over folds per joint (thin) and over all joints and folds (thick, with the standard
    deviation over folds shaded); the paper's saturation level and chosen epochs marked.
    """
    epochs = np.asarray(epochs)
    rmse = np.asarray(rmse)
    fig, ax = plt.subplots(figsize=(8, 5))
    for j in range(rmse.shape[0]):
        leg, k = divmod(j, JOINTS_PER_LEG)
        ax.plot(epochs, rmse[j].mean(axis=1), lw=0.8, alpha=0.6, label=f"leg {leg + 1} j{k + 1}")
    overall = rmse.mean(axis=(0, 2))
    spread = rmse.mean(axis=0).std(axis=1)
    ax.plot(epochs, overall, color="k", lw=2.5, marker="o", label="all joints")
    ax.fill_between(epochs, overall - spread, overall + spread, color="k", alpha=0.15)
    ax.axhline(PAPER_RMSE_SATURATION, color="tab:red", ls="--", lw=1,
               label=f"paper: saturation {PAPER_RMSE_SATURATION}")  # fmt: skip
    if epochs.min() <= PAPER_BEST_EPOCHS <= epochs.max():
        ax.axvline(PAPER_BEST_EPOCHS, color="tab:red", ls=":", lw=1, label="paper: 5000 epochs")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("epochs")
    ax.set_ylabel("held-out RMSE (rad)")
    ax.set_title("Figure 6: RMSE of the joint models against epochs (mean, +-1 sd over folds)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    save_figure(fig, path, dpi)
