# @package _global_
# The paper's protocol (Sections 4-6): 400 runs, the full epoch sweep, batch size 1.
exp: paper
profile: paper
datagen:
  max_distance: 1.025          # m; the paper's dataset size: about 2508 cycles of 400 runs (docs/decisions.md)
train:
  epochs: [100, 500, 1000, 2500, 5000, 7500, 10000]
  batch_size: 1
  n_repeats: 240
  folds_per_job: 16            # 60 training jobs per joint and milestone, for a cluster
eval:
  scip_trials: 5              # every CM trial also under SCIP (Table 5, Fig. 8)
