"""The paper's constants agree with themselves as printed."""

from __future__ import annotations

import numpy as np
import pytest

from paperrepro import paper


@pytest.mark.parametrize("method", ["cm", "pm"])
def test_table5_means_are_the_means_of_the_printed_trials(method):
    assert np.mean(paper.TABLE5_D_CM[method]) == pytest.approx(
        paper.TABLE5_MEAN_D_CM[method], abs=1e-4
    )
    assert np.mean(paper.TABLE5_T_S[method]) == pytest.approx(
        paper.TABLE5_MEAN_T_S[method], abs=1e-4
    )
    assert len(paper.TABLE5_D_CM[method]) == len(paper.TABLE5_T_S[method]) == paper.TRIALS


def test_ratio_and_table6_extremes():
    assert paper.CM_PM_T_RATIO == pytest.approx(2.0632, abs=1e-4)
    assert dict(paper.TABLE6_EXTREMES) == {
        "pitch_max": 0.0554,
        "pitch_min": -0.0356,
        "roll_max": 0.0260,
        "roll_min": -0.0433,
    }
    assert paper.BEST_EPOCHS in paper.EPOCHS
    assert paper.CYCLES / paper.RUNS == pytest.approx(6.27)


def test_fig6_readings_and_the_printed_conflicts():
    assert paper.FIG6_MSE_READING_RAD2 == paper.FIG6_RMSE_READING_RAD == paper.FIG6_LEVEL
    assert paper.FIG6_MSE_READING_RMSE_RAD == pytest.approx(0.0707107)
    assert paper.FIG6_RMSE_READING_MSE_RAD2 == pytest.approx(2.5e-5)
    # CM's trial 2 is over the paper's own 250 s limit; no PM trial is.
    assert dict(paper.TABLE5_T_OVER_LIMIT) == {"cm": (2,), "pm": ()}
    # Table 6's text disagrees with its table on the pitch minimum and the roll maximum.
    ext = paper.TABLE6_EXTREMES
    assert paper.TABLE6_TEXT_PITCH != (ext["pitch_min"], ext["pitch_max"])
    assert paper.TABLE6_TEXT_ROLL != (ext["roll_min"], ext["roll_max"])
    assert paper.TABLE6_TEXT_PITCH[1] == ext["pitch_max"]
    assert paper.TABLE6_TEXT_ROLL[0] == ext["roll_min"]
