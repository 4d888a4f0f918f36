# Configuration: composed once at parse time from Snakemake's own --config.
import sys
from pathlib import Path

from paperrepro.config import (
    ConfigError,
    compose_from_snakemake,
    eval_setup,
    nearest_milestone,
    to_dict,
    walk_setup,
)
from paperrepro.robot.model import N_JOINTS, N_LEGS

try:
    CFG = compose_from_snakemake(config, config_dir=Path(workflow.basedir) / "config")
except ConfigError as exc:
    # One line, before any job starts.
    print(f"paperrepro: config error: {exc}", file=sys.stderr)
    sys.exit(1)

OUT = f"results/{CFG.exp}"
EPOCHS = list(CFG.train.epochs)
JOINTS = range(N_JOINTS)


def previous_state(wildcards):
    """train_joint: the state saved at the milestone before this one, none for the first."""
    k = EPOCHS.index(int(wildcards.epochs))
    if k == 0:
        return []
    return [f"{OUT}/models/joint{wildcards.joint}/epochs{EPOCHS[k - 1]}/state.npz"]


# Evaluation walks (walk.smk, report.smk).
TRIALS = range(1, CFG.eval.trials + 1)
HELDOUT = range(1, CFG.eval.heldout_pairs + 1)
PM_EPOCHS = nearest_milestone(EPOCHS, CFG.eval.epochs)  # Table 5's and the held-out set's
WALK_PARAMS = {"setup": to_dict(eval_setup(CFG)), "backend": CFG.train.backend}


def cm_trials():
    return expand(f"{OUT}/walks/cm/trial{{trial}}.npz", trial=TRIALS)


def pm_trials(epochs):
    """PM's trial records at milestone ``epochs`` (``"{epochs}"`` for the rule's pattern)."""
    return expand(
        f"{OUT}/walks/pm/epochs{epochs}/trial{{trial}}.npz", trial=TRIALS, allow_missing=True
    )


def all_pm_trials():
    """PM's trial records at every milestone, milestone-major."""
    return [path for epochs in EPOCHS for path in pm_trials(epochs)]


def heldout(method):
    return expand(f"{OUT}/walks/heldout/{method}/pair{{pair}}.npz", pair=HELDOUT, allow_missing=True)


def joint_models(epochs):
    """A PM walk's models: metrics.json marks each joint's milestone complete."""
    return expand(rules.train_joint.output.metrics, joint=JOINTS, epochs=epochs)
