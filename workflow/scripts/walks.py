"""Walk one group of evaluation walks (results/{exp}/walks/...), one record per walk."""

import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.learning.backend import configure, without_tensorflow  # noqa: E402

configure(snakemake.params.backend, snakemake.threads)  # before anything imports Keras
if snakemake.params.backend == "jax":
    without_tensorflow()  # Keras would import it only to probe for tf.io.gfile

from paperrepro.config import EvalSetup, build  # noqa: E402
from paperrepro.experiments.evaluation import run_walks  # noqa: E402
from paperrepro.io import log_to_stderr  # noqa: E402
from paperrepro.learning.compile_cache import compile_cache  # noqa: E402

log_to_stderr(quiet=("paperrepro.sim.walker",))  # one line per walk, not per cycle

# PM's models are this job's inputs, {models}/joint{j}/epochs{E}/metrics.json: their root is
# the models directory the policy reads; CM has none.
metrics = snakemake.input.get("metrics")
# XLA's compiled programs shared between jobs (JAX only; changes no output).
cache = snakemake.config["paperrepro_compile_cache"] if snakemake.params.backend == "jax" else None
with compile_cache(cache):
    summaries = run_walks(
        build(EvalSetup, snakemake.params.setup),
        snakemake.params.method,
        snakemake.params.walk_set,
        snakemake.input.urdf,
        snakemake.output.walks,
        models_dir=str(Path(metrics[0]).parents[2]) if metrics else None,
        epochs=snakemake.params.epochs,
    )
reached = sum(s.status == "reached" for s in summaries)
print(f"{reached}/{len(summaries)} walks reached the goal", file=sys.stderr)
