# Per-joint MLPs of Table 4, RepeatedKFold over an epoch sweep.
backend: jax
epochs: [10, 25, 50, 100, 200, 400]  # milestones (Fig. 6-8); the paper profile sweeps 100-10000
batch_size: 1                 # paper: 1
learning_rate: 0.001          # Keras' Adam default
n_splits: 4
n_repeats: 1
random_state: 1               # paper: 1
seed: 0
final_model: false            # also fit each joint on every cycle (final.keras); eval.fold_rule=all needs it
# How the work is cut into jobs; neither changes a weight (tests/learning/test_trainer.py).
folds_per_job: null           # folds per training job (null: a joint's all); the paper profile: 16
checkpoint_minutes: 10        # a job saves its state this often inside a milestone (null: never)
compile_cache: true           # keep XLA's compiled programs between jobs (results/{exp}/.cache/xla)
