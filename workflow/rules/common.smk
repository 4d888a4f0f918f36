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
