"""Join one joint's training chunks at one milestone into its metrics.json and loss.csv."""

import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")

from paperrepro.learning.trainer import gather_joint  # noqa: E402

gather_joint(
    Path(snakemake.output.metrics).parent,
    [Path(path).parent for path in snakemake.input.metrics],
    snakemake.input.final[0] if snakemake.input.final else None,
)
