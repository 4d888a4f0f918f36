# @package _global_
# The smallest end-to-end run, for tests: a few short walks.
exp: tiny
profile: tiny
datagen:
  runs: 3
  runs_per_job: 2            # two jobs: a slice of two runs and one of one
  min_distance: 0.2
  max_distance: 0.35
train:
  epochs: [2, 4]
  n_repeats: 1
eval:
  trials: 2
  scip_trials: 0
  heldout_pairs: 2
  time_limit: 20.0            # simulated s: five cycles
report:
  dpi: 60
  gif_width: 160
  gif_height: 120
