"""The paper's reported numbers, the one place the reporting layer takes them from.

Applied Sciences 2023, 13(4), 2658, as cleaned up in ``FACTS.md`` (the shared paper notes):

- Section 4: the dataset, 400 simulated walks giving 2508 cycles (samples per joint model).
- Section 5.3 and Figure 6: epochs tried, 5000 chosen; "the root mean squared error at 0.005
  radians^2 with a standard deviation value of 0.005 radians" from 5000 epochs on. The level
  has two readings and the reporting layer shows both (docs/decisions.md, "Fig. 6's unit"):
  an MSE of 0.005 rad^2 (the printed unit, Section 5.4's "measured according to the mean
  squared error", Keras' MSE loss), i.e. an RMSE of sqrt(0.005) = 0.0707 rad; or, from the
  word "root", an RMSE of 0.005 rad.
- Section 6, Table 5: distance error D (cm) and time T (s) of five walks per method from
  (0, 0) to (0, -0.25) m. The paper calls T "time", "running time" and "computational time"
  and does not say how it was measured; reading it as a Gazebo walk timed at real time is
  our assumption, not the paper's statement. It limits a walk to 250 s yet lists a CM trial
  (trial 2) of 273.166 s.
- Table 6: the PM walks' pitch and roll extremes (rad); the paper does not name the reference
  orientation (we take the orientation the walk starts from). Its text quotes pitch
  -0.0308..0.0554 and roll -0.0433..0.0242, which disagrees with its own table (extremes
  -0.0356..0.0554 and -0.0433..0.0260); the table's values are kept here.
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
# Fig. 6's printed level, "0.005 radians^2", from RMSE_SATURATION_EPOCHS on, under each reading.
FIG6_LEVEL = 0.005  # the printed number
FIG6_MSE_READING_RAD2 = FIG6_LEVEL  # reading "MSE 0.005 rad^2": held-out MSE, rad^2
FIG6_MSE_READING_RMSE_RAD = FIG6_LEVEL**0.5  # the same reading as an RMSE, 0.0707 rad
FIG6_RMSE_READING_RAD = FIG6_LEVEL  # reading "RMSE 0.005 rad": held-out RMSE, rad
FIG6_RMSE_READING_MSE_RAD2 = FIG6_LEVEL**2  # the same reading as an MSE, 2.5e-5 rad^2
RMSE_SATURATION_SD = 0.005  # rad, printed as such under either reading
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
# CM's trial 2 took longer than the paper's own limit of TIME_LIMIT_S.
TABLE5_T_OVER_LIMIT = MappingProxyType(
    {m: tuple(i + 1 for i, t in enumerate(ts) if t > TIME_LIMIT_S) for m, ts in TABLE5_T_S.items()}
)
CM_PM_T_RATIO = TABLE5_MEAN_T_S["cm"] / TABLE5_MEAN_T_S["pm"]  # 2.063

# Table 6: PM walks, rad; the reference orientation is not stated (ours: the start's).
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

# Table 6's text (Section 6) quotes other extremes than its table: (min, max), rad.
TABLE6_TEXT_PITCH = (-0.0308, 0.0554)
TABLE6_TEXT_ROLL = (-0.0433, 0.0242)

# Figures 7 and 8: PM's best milestone and its mean D (cm) and T (s).
FIG7_BEST_EPOCHS = 5000
FIG7_BEST_D_CM = 7.197
FIG8_BEST_EPOCHS = 5000
FIG8_BEST_T_S = 91.986
