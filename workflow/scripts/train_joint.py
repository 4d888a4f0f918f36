"""Train one chunk of one joint's fold models up to one epoch milestone
(results/{exp}/models/joint{j}/epochs{E}/: fold{f}.keras and folds{a}-{b}/)."""

import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.config import TrainConfig, build  # noqa: E402
from paperrepro.learning.backend import (  # noqa: E402
    configure,
    without_matplotlib,
    without_tensorflow,
)

# The chunk is this rule's (params.folds); the checkpoint interval comes through the config
# (common.smk), so that changing it reruns no job.
execution = snakemake.config["paperrepro_execution"]
cfg = build(
    TrainConfig,
    {**snakemake.params.train, "folds_per_job": None, "final_model": False, **execution},
    "train",
)
# Before Keras starts: its backend, and thread pools sized by the rule's threads (TensorFlow
# and XLA do not see Snakemake's limit otherwise).
configure(cfg.backend, snakemake.threads)
if cfg.backend == "jax":
    without_tensorflow()  # Keras would import it only to probe for tf.io.gfile
without_matplotlib()  # Keras imports pyplot if it can; a training job draws nothing

from paperrepro.io import log_to_stderr  # noqa: E402
from paperrepro.learning import fused_adam  # noqa: E402
from paperrepro.learning.compile_cache import compile_cache  # noqa: E402
from paperrepro.learning.trainer import load_joint, train_folds  # noqa: E402

log_to_stderr()  # progress lines into the job's log
if cfg.backend == "jax":
    # Which Adam update the trainer runs (both give the same bits; docs/decisions.md).
    print(fused_adam.describe(), file=sys.stderr, flush=True)

joint, milestone = int(snakemake.wildcards.joint), int(snakemake.wildcards.epochs)
# XLA's compiled programs shared between jobs (JAX only; changes no output).
cache = snakemake.config["paperrepro_compile_cache"] if cfg.backend == "jax" else None
with compile_cache(cache):
    X, Y = load_joint(snakemake.input.dataset, joint)
    train_folds(
        X,
        Y,
        joint,
        cfg,
        milestone,
        snakemake.input.previous[0] if snakemake.input.previous else None,
        Path(snakemake.output.metrics).parent,  # the chunk's folder
        folds=range(*snakemake.params.folds),
        models_dir=Path(snakemake.output.folds[0]).parent,  # the milestone's folder
        threads=snakemake.threads,
        folds_file=snakemake.input.folds,
    )
