"""The rows of every RepeatedKFold fold over the dataset's used cycles
(results/{exp}/models/folds.npz), made once for all training jobs."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")

from paperrepro.learning.dataset import Dataset  # noqa: E402
from paperrepro.learning.folds import save_folds, trimmed_size  # noqa: E402

split = snakemake.params.split  # train.n_splits, n_repeats, random_state
n_used = trimmed_size(len(Dataset.from_npz(snakemake.input.dataset).X), split["n_splits"])
save_folds(snakemake.output.folds, n_used, **split)
print(
    f"{split['n_splits'] * split['n_repeats']} folds of {n_used} cycles",
    file=sys.stderr,
)
