# Walking evaluations (Section 6).
start: [0.0, 0.0]             # m
goal: [0.0, -0.25]            # m
trials: 5
scip_trials: 1                # CM trials also walked with planner.miqp.solver=scip (slow)
stop_distance: 0.15           # m, Algorithm 1
time_limit: 250.0             # simulated s
fall_angle: 0.6               # rad of |roll| or |pitch|
fall_height: 0.05             # m of body height
seed: 0
# Trials differ by seeded perturbations; trial t gets the same ones for CM and PM.
jitter_xy: 0.005              # m, sd of the start's offset per axis
jitter_joints: 0.01           # rad, sd of the initial joint angles' offsets
target_noise: 0.002           # rad, sd of the noise on every commanded joint target
# The learned policy (PM).
epochs: 5000                  # Table 5's PM milestone (the paper's best); the nearest of train.epochs
fold_rule: fixed              # fixed: fold `fold` for every joint; best: each joint's lowest RMSE;
                              # all: each joint's final model of every cycle (train.final_model)
fold: 0
# Algorithm 1's stop test. algorithm1: as printed, |G - S| of the S read at the cycle's start,
# tested after the cycle (the walk ends one cycle after first starting one within
# stop_distance); fresh: of the S measured after each cycle (one cycle earlier). The dataset's
# runs stop fresh. Each walk also reports the fresh rule's D, cycles and time.
stop_rule: algorithm1
# Beyond the paper: seeded start/goal pairs that no training run used.
heldout_pairs: 20
heldout_seed: 1               # a stream other than datagen.seed
