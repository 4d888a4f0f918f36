"""Gather every run into walking cycles (results/{exp}/dataset/cycles.npz, summary.json)."""

import json
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.experiments.cycles import clean  # noqa: E402
from paperrepro.learning.dataset import save_dataset  # noqa: E402

dataset, summary = clean(snakemake.input.runs)
save_dataset(dataset, summary, snakemake.output.cycles, snakemake.output.summary)
print(json.dumps(summary), file=sys.stderr)
