"""Figure 3: joint trajectories of the dataset's evaluation walk (figures/fig3.png)."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.experiments.datagen import RunRecord  # noqa: E402
from paperrepro.report.figures import fig3_joint_trajectories  # noqa: E402

run = RunRecord.from_npz(snakemake.input.run)
steps = int(run.steps.sum())
targets = run.targets.reshape(-1, run.targets.shape[-1])[:steps]
fig3_joint_trajectories(
    targets,
    snakemake.params.control_rate_hz,
    snakemake.params.samples_per_cycle,
    run.start,
    run.goal,
    snakemake.output.figure,
    snakemake.params.dpi,
)
