"""Train one joint's final model (train.final_model) up to one epoch milestone
(results/{exp}/models/joint{j}/epochs{E}/final.keras, final_state.npz, final.json)."""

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

execution = snakemake.config["paperrepro_execution"]  # as train_joint.py
cfg = build(
    TrainConfig,
    {**snakemake.params.train, "folds_per_job": None, "final_model": True, **execution},
    "train",
)
configure(cfg.backend, snakemake.threads)  # before Keras starts, as train_joint.py
if cfg.backend == "jax":
    without_tensorflow()  # Keras would import it only to probe for tf.io.gfile
without_matplotlib()  # Keras imports pyplot if it can; a training job draws nothing

from paperrepro.io import log_to_stderr  # noqa: E402
from paperrepro.learning.compile_cache import compile_cache  # noqa: E402
from paperrepro.learning.trainer import load_joint, train_final  # noqa: E402

log_to_stderr()

joint, milestone = int(snakemake.wildcards.joint), int(snakemake.wildcards.epochs)
# XLA's compiled programs shared between jobs (JAX only; changes no output).
cache = snakemake.config["paperrepro_compile_cache"] if cfg.backend == "jax" else None
with compile_cache(cache):
    X, Y = load_joint(snakemake.input.dataset, joint)
    previous = snakemake.input.previous
    train_final(
        X,
        Y,
        joint,
        cfg,
        milestone,
        Path(previous[0]).parent if previous else None,  # the previous milestone's folder
        Path(snakemake.output.record).parent,
        threads=snakemake.threads,
    )
