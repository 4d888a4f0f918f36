"""Figure 6: held-out RMSE against epochs (figures/fig6.png)."""

import json
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

import numpy as np  # noqa: E402

from paperrepro.report.figures import fig6_rmse_vs_epochs  # noqa: E402

epochs = snakemake.params.epochs
metrics = [json.loads(open(path).read()) for path in snakemake.input.metrics]
rmse = np.array([[f["test_rmse_rad"] for f in m["folds"]] for m in metrics])
rmse = rmse.reshape(-1, len(epochs), rmse.shape[-1])  # expand order: joint, then epochs
fig6_rmse_vs_epochs(epochs, rmse, snakemake.output.figure, snakemake.params.dpi)
