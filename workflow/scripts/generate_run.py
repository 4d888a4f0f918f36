"""Walk one seeded run with the conventional method (results/{exp}/runs/{run}.npz)."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.config import DatagenConfig, WalkSetup, build  # noqa: E402
from paperrepro.experiments.datagen import generate_run  # noqa: E402

run = int(snakemake.wildcards.run)
record = generate_run(
    build(WalkSetup, snakemake.params.setup),
    build(DatagenConfig, {**snakemake.params.datagen, "runs": run + 1}, "datagen"),
    run,
    snakemake.input.urdf,
)
print(f"run {run}: {record.status}: {record.reason}", file=sys.stderr)
record.to_npz(snakemake.output.run)
