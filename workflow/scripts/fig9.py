"""Figure 9: joint trajectories in simulation, commanded against measured, CM against PM."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.report.figures import fig9_joint_trajectories  # noqa: E402
from paperrepro.sim.records import WalkRecord  # noqa: E402

fig9_joint_trajectories(
    WalkRecord.from_npz(snakemake.input.cm),
    WalkRecord.from_npz(snakemake.input.pm),
    snakemake.params.control_rate_hz,
    snakemake.output.figure,
    snakemake.params.dpi,
)
