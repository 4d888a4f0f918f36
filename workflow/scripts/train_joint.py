"""Train one joint's fold models up to one epoch milestone (results/{exp}/models/...)."""

import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.config import TrainConfig, build  # noqa: E402
from paperrepro.learning.backend import configure  # noqa: E402

cfg = build(TrainConfig, snakemake.params.train, "train")
# Before Keras starts: its backend, and thread pools sized by the rule's threads (TensorFlow
# and XLA do not see Snakemake's limit otherwise).
configure(cfg.backend, snakemake.threads)

from paperrepro.io import log_to_stderr  # noqa: E402
from paperrepro.learning.trainer import load_joint, train_joint  # noqa: E402

log_to_stderr()  # progress lines into the job's log

joint, milestone = int(snakemake.wildcards.joint), int(snakemake.wildcards.epochs)
X, Y = load_joint(snakemake.input.dataset, joint)
train_joint(
    X,
    Y,
    joint,
    cfg,
    milestone,
    snakemake.input.previous[0] if snakemake.input.previous else None,
    Path(snakemake.output.metrics).parent,  # the folder of every output of the job
    threads=snakemake.threads,
)
