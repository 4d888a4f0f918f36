"""Every figure writes a PNG, with failed walks (NaN) and with a single milestone."""

from __future__ import annotations

import numpy as np
import pytest

from paperrepro.report.figures import (
    fig6_rmse_vs_epochs,
    fig7_distance_vs_epochs,
    fig8_time_vs_epochs,
    fig9_joint_trajectories,
)

PNG = b"\x89PNG\r\n\x1a\n"
DPI = 40


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 1000


@pytest.mark.parametrize(
    "epochs",
    [[100, 500, 1000, 2500, 5000, 7500, 10000], [50, 200], [5000]],
    ids=["paper", "default", "single"],
)
def test_fig7_and_fig8_with_failed_walks(epochs, tmp_path):
    rng = np.random.default_rng(0)
    m = len(epochs)
    pm_d = rng.uniform(0.02, 0.12, (m, 5))
    pm_d[0, 1] = np.nan  # a failed walk
    pm_d[-1, :] = np.nan if m > 1 else pm_d[-1, :]  # a milestone without results
    cm_d = np.array([0.09, np.nan, 0.1, 0.11, 0.08])
    fig7_distance_vs_epochs(epochs, pm_d, cm_d, tmp_path / "fig7.png", DPI)
    assert_png(tmp_path / "fig7.png")

    pm_wall = rng.uniform(1, 3, (m, 5))
    pm_wall[0, 0] = np.nan
    fig8_time_vs_epochs(
        epochs,
        pm_wall,
        pm_wall + 20,
        np.full(5, 4.0),
        np.full(5, np.nan),
        tmp_path / "fig8.png",
        DPI,
    )
    assert_png(tmp_path / "fig8.png")


def test_fig7_and_fig8_reject_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match=r"pm_distance_m has shape \(5,\): expected \(2, trials\)"):
        fig7_distance_vs_epochs([50, 200], np.zeros(5), np.zeros(5), tmp_path / "x.png", DPI)
    with pytest.raises(ValueError, match="cm_paced_s"):
        fig8_time_vs_epochs(
            [50],
            np.zeros((1, 5)),
            np.zeros((1, 5)),
            np.zeros(5),
            np.zeros((1, 5)),
            tmp_path / "x.png",
            DPI,
        )
    assert not (tmp_path / "x.png").exists()


def test_fig9_with_walks_of_different_lengths(record, tmp_path):
    fig9_joint_trajectories(
        record("cm", 7 * 240),
        record("pm", 5 * 240 + 100, epochs=5000),
        60.0,
        tmp_path / "fig9.png",
        DPI,
    )
    assert_png(tmp_path / "fig9.png")


def test_fig9_rejects_a_bad_record(record, tmp_path):
    import dataclasses

    bad = dataclasses.replace(record("pm", 240), measured=np.zeros((240, 11)))
    with pytest.raises(
        ValueError, match=r"pm.measured has shape \(240, 11\): expected \(240, 12\)"
    ):
        fig9_joint_trajectories(record("cm", 240), bad, 60.0, tmp_path / "fig9.png", DPI)


def test_fig6_still_draws(tmp_path):
    rmse = np.random.default_rng(1).uniform(0.004, 0.02, (12, 2, 4))
    fig6_rmse_vs_epochs([50, 200], rmse, tmp_path / "fig6.png", DPI)
    assert_png(tmp_path / "fig6.png")
