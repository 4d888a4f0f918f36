"""Walk a slice of the seeded runs with the conventional method, one after another in this
process (results/{exp}/runs/{run}.npz, each written atomically as soon as it is walked)."""

import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.config import DatagenConfig, WalkSetup, build  # noqa: E402
from paperrepro.experiments.datagen import generate_run  # noqa: E402
from paperrepro.kernels import in_effect  # noqa: E402

# The kernels PIQP, OpenBLAS and numpy run here (paperrepro.kernels pins them alike on
# every CPU with AVX2): results from two machines can differ only if these do.
print(f"kernels: {in_effect()}", file=sys.stderr, flush=True)

outputs = snakemake.output.runs
runs = [int(Path(path).stem) for path in outputs]  # runs/{run}.npz
setup = build(WalkSetup, snakemake.params.setup)
datagen = build(
    DatagenConfig,
    {**snakemake.params.datagen, "runs": max(runs) + 1, "runs_per_job": len(runs)},
    "datagen",
)
for run, path in zip(runs, outputs, strict=True):
    record = generate_run(setup, datagen, run, snakemake.input.urdf)
    print(f"run {run}: {record.status}: {record.reason}", file=sys.stderr, flush=True)
    record.to_npz(path)
