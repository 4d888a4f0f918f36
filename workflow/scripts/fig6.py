"""Figure 6: held-out MSE and RMSE against epochs (figures/fig6.png)."""

import json
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.report.figures import fig6_rmse_vs_epochs  # noqa: E402
from paperrepro.report.tables import rmse_by_milestone  # noqa: E402

epochs = snakemake.params.epochs
metrics = [json.loads(open(path).read()) for path in snakemake.input.metrics]
rmse = rmse_by_milestone(metrics, len(epochs))
fig6_rmse_vs_epochs(epochs, rmse, snakemake.output.figure, snakemake.params.dpi)
