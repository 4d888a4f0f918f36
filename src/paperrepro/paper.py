"""The paper's reported numbers, the one place the reporting layer takes them from.

Applied Sciences 2023, 13(4), 2658, as cleaned up in ``FACTS.md`` (the shared paper notes):

- Section 4: the dataset, 400 simulated walks giving 2508 cycles (samples per joint model).
- Section 5.3 and Figure 6: epochs tried, 5000 chosen; the held-out RMSE levels off near 0.005
  (printed "rad^2"; read as rad, docs/decisions.md) with a standard deviation of 0.005 rad
  from 5000 epochs on.
- Section 6, Table 5: distance error D (cm) and time T (s) of five walks per method from
  (0, 0) to (0, -0.25) m; T was measured in Gazebo at real time.
- Table 6: the PM walks' pitch and roll extremes (rad) relative to the nominal orientation.
- Figure 7: mean D against epochs, best 7.197 cm at 5000; Figure 8: mean T against epochs,
  best 91.986 s at 5000.

Per-method values are keyed by method, ``"cm"`` (the planner online) or ``"pm"`` (the MLP
joint models); per-trial values are tuples in trial order (trial 1 first).
"""

from __future__ import annotations

from types import MappingProxyType

# Section 4: dataset.
RUNS = 400
CYCLES = 2508
# "every iteration of the simulation of the walking motion consisted of 60 time steps, which
# resulted in 60 values for each joint for each iteration": a cycle of four iterations is the
# models' 240 outputs, so this is a constant of the reproduction, not a setting.
SAMPLES_PER_ITERATION = 60

# Section 5.3, Figure 6: training.
EPOCHS = (100, 500, 1000, 2500, 5000, 7500, 10000)  # Section 5.3.4's list omits 2500
BEST_EPOCHS = 5000
RMSE_SATURATION = 0.005  # rad, held-out RMSE from RMSE_SATURATION_EPOCHS on
RMSE_SATURATION_SD = 0.005  # rad
RMSE_SATURATION_EPOCHS = 5000

# Section 6: the evaluation walk.
EVAL_START = (0.0, 0.0)  # m
EVAL_GOAL = (0.0, -0.25)  # m
TIME_LIMIT_S = 250.0
TRIALS = 5
TABLE5_EPOCHS = BEST_EPOCHS  # the PM of Tables 5-6

# Table 5: D (cm) and T (s) per trial, and the printed means.
TABLE5_D_CM = MappingProxyType(
    {
        "cm": (9.2522, 1.0878, 10.4994, 10.6994, 8.3304),
        "pm": (9.6576, 2.9283, 4.3526, 9.8244, 9.2229),
    }
)
TABLE5_T_S = MappingProxyType(
    {
        "cm": (169.756, 273.166, 173.572, 160.542, 171.874),
        "pm": (88.8268, 93.3085, 94.2199, 91.2268, 92.349),
    }
)
TABLE5_MEAN_D_CM = MappingProxyType({"cm": 7.9738, "pm": 7.1972})
TABLE5_MEAN_T_S = MappingProxyType({"cm": 189.7820, "pm": 91.9862})
CM_PM_T_RATIO = TABLE5_MEAN_T_S["cm"] / TABLE5_MEAN_T_S["pm"]  # 2.063

# Table 6: PM walks, rad, relative to the nominal orientation.
TABLE6 = MappingProxyType(
    {
        "pitch_max": (0.0468, 0.0466, 0.0554, 0.0485, 0.0408),
        "pitch_min": (-0.0335, -0.0320, -0.0326, -0.0356, -0.0308),
        "roll_max": (0.0246, 0.0260, 0.0242, 0.0260, 0.0250),
        "roll_min": (-0.0433, -0.0336, -0.0344, -0.0406, -0.0320),
    }
)
TABLE6_COLUMNS = tuple(TABLE6)
# Over the five trials: the largest maximum and the smallest minimum.
TABLE6_EXTREMES = MappingProxyType(
    {k: (max(v) if k.endswith("_max") else min(v)) for k, v in TABLE6.items()}
)

# Figures 7 and 8: PM's best milestone and its mean D (cm) and T (s).
FIG7_BEST_EPOCHS = 5000
FIG7_BEST_D_CM = 7.197
FIG8_BEST_EPOCHS = 5000
FIG8_BEST_T_S = 91.986
